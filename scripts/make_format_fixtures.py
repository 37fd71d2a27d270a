#!/usr/bin/env python3
"""Writes the volume-format fixtures of tests/data/formats/ with each format's reference
implementation, so that mdwt's readers are tested on files they did not write:

- NIfTI-1/2 with nibabel, NRRD with pynrrd, VTK XML and legacy with VTK's own writers
  (the `vtk` wheel), TIFF stacks with tifffile.
- Tiny synthetic volumes (5 x 4 x 3 voxels) in every datatype, byte order, encoding and
  compression the readers support, plus the ICBM152 T1 brain (examples/brain) in every
  format, compressed where the format allows.
- expected.json: for every fixture, what a correct reader must return: dims, the type
  of each channel, its values (x fastest; NaN as null) or, for the brain, the raw file
  they must equal, and the world position of a few voxel centres, computed by the
  writing library itself (nibabel's affine, VTK's index-to-physical transform, ...).

Run from the repository root:

    python3 -m venv /tmp/fx && /tmp/fx/bin/pip install nibabel pynrrd vtk tifffile imagecodecs numpy
    /tmp/fx/bin/python scripts/make_format_fixtures.py

The versions used are recorded in expected.json.
"""

import gzip
import json
import math
import os
import pathlib
import shutil

import nibabel as nib
import nrrd
import numpy as np
import tifffile
import vtk
from vtk.util import numpy_support

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "tests" / "data" / "formats"
BRAIN = ROOT / "examples" / "brain" / "t1_99x117x95_uint8.raw"
DIMS = (5, 4, 3)  # X, Y, Z

expected = {"versions": {}, "fixtures": []}


def ramp():
    """v(i, j, k) = i + 5 j + 20 k on the 5 x 4 x 3 grid, indexed [i, j, k]."""
    i, j, k = np.meshgrid(*(np.arange(n) for n in DIMS), indexing="ij")
    return (i + 5 * j + 20 * k).astype(np.float64)


def typed(name):
    """The ramp in type `name`, spread over the type's range."""
    v = ramp()
    if name == "uint8":
        return v.astype(np.uint8)
    if name == "int8":
        return (v - 30).astype(np.int8)
    if name == "uint16":
        return (v * 1000).astype(np.uint16)
    if name == "int16":
        return ((v - 30) * 1000).astype(np.int16)
    if name == "uint32":
        return (v * 70_000_000).astype(np.uint32)
    if name == "int32":
        return ((v - 30) * 70_000_000).astype(np.int32)
    if name == "int64":
        return ((v - 30) * 2**40).astype(np.int64)
    if name == "uint64":
        return (v * 2**40).astype(np.uint64)
    if name == "float32":
        a = (v * 0.25 - 3.5).astype(np.float32)
        a[2, 1, 0] = np.nan
        a[4, 3, 2] = np.inf
        return a
    if name == "float64":
        a = v * 1e-3 + 1e10
        a[1, 2, 1] = np.nan
        return a
    raise ValueError(name)


# What mdwt keeps each stored type as.
KEPT = {"int64": "float64", "uint64": "float64"}


def values_list(a):
    """x-fastest values as JSON numbers (NaN as null, infinities as strings)."""
    out = []
    for x in np.asarray(a, dtype=np.float64).ravel(order="F"):
        if math.isnan(x):
            out.append(None)
        elif math.isinf(x):
            out.append("inf" if x > 0 else "-inf")
        else:
            out.append(float(x))
    return out


def channel(name, arr, kept):
    return {"name": name, "type": kept, "values": values_list(arr)}


def record(file, format_name, dims, channels, points, **extra):
    """points: [[i, j, k], [x, y, z]] pairs: voxel index and the world position of
    its centre according to the writing library."""
    entry = {
        "file": file,
        "format": format_name,
        "dims": list(dims),
        "channels": channels,
        "points": [[list(map(int, n)), list(map(float, w))] for n, w in points],
    }
    entry.update(extra)
    expected["fixtures"].append(entry)


PROBE = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (4, 3, 2)]

# A rotation about z by 30 degrees, anisotropic voxels, an origin.
ROT = np.array(
    [[math.cos(math.pi / 6), -math.sin(math.pi / 6), 0], [math.sin(math.pi / 6), math.cos(math.pi / 6), 0], [0, 0, 1]]
)
SPACING = np.array([0.5, 1.5, 2.0])
ORIGIN = np.array([-10.0, 4.0, 30.0])
AFFINE = np.eye(4)
AFFINE[:3, :3] = ROT @ np.diag(SPACING)
AFFINE[:3, 3] = ORIGIN


def points_of(img):
    return [(n, (img.affine @ np.array([*n, 1.0]))[:3]) for n in PROBE]


def write_nifti():
    d = OUT / "nifti"
    d.mkdir(parents=True, exist_ok=True)
    for t in ["uint8", "int8", "uint16", "int16", "uint32", "int32", "int64", "float32", "float64"]:
        a = typed(t)
        img = nib.Nifti1Image(a, AFFINE, dtype=a.dtype)
        img.header.set_xyzt_units("mm")
        f = d / f"n1_{t}.nii"
        nib.save(img, f)
        assert nib.load(f).get_data_dtype() == a.dtype
        record(f"nifti/{f.name}", "NIfTI-1", DIMS, [channel("", a, KEPT.get(t, t))], points_of(nib.load(f)), units="mm")
    # Big-endian, gzip, NIfTI-2.
    a = typed("int16")
    hdr = nib.Nifti1Header(endianness=">")
    img = nib.Nifti1Image(a, AFFINE, header=hdr, dtype=np.int16)
    f = d / "n1_int16_be.nii"
    nib.save(img, f)
    assert nib.load(f).get_data_dtype() == np.dtype(">i2")
    record(f"nifti/{f.name}", "NIfTI-1", DIMS, [channel("", a, "int16")], points_of(nib.load(f)))
    a = typed("float32")
    f = d / "n1_float32.nii.gz"
    nib.save(nib.Nifti1Image(a, AFFINE), f)
    record(f"nifti/{f.name}", "NIfTI-1", DIMS, [channel("", a, "float32")], points_of(nib.load(f)))
    for t in ["float32", "uint16"]:
        a = typed(t)
        f = d / f"n2_{t}.nii"
        nib.save(nib.Nifti2Image(a, AFFINE, dtype=a.dtype), f)
        assert nib.load(f).get_data_dtype() == a.dtype
        record(f"nifti/{f.name}", "NIfTI-2", DIMS, [channel("", a, t)], points_of(nib.load(f)))
    a = typed("float64")
    hdr = nib.Nifti2Header(endianness=">")
    f = d / "n2_float64_be.nii.gz"
    nib.save(nib.Nifti2Image(a, AFFINE, header=hdr, dtype=np.float64), f)
    assert nib.load(f).get_data_dtype() == np.dtype(">f8")
    record(f"nifti/{f.name}", "NIfTI-2", DIMS, [channel("", a, "float64")], points_of(nib.load(f)))
    # Scaling: stored int16, values stored * 0.5 + 10.
    raw = typed("int16")
    f = d / "n1_int16_scaled.nii"
    nib.save(nib.Nifti1Image(raw, AFFINE, dtype=np.int16), f)
    # nibabel picks its own scaling when it saves: set ours in the written header.
    hdr = nib.load(f).header.copy()
    hdr.set_slope_inter(0.5, 10.0)
    with open(f, "r+b") as fo:
        hdr.write_to(fo)
    back = nib.load(f)
    assert (back.dataobj.slope, back.dataobj.inter) == (0.5, 10.0)
    record(f"nifti/{f.name}", "NIfTI-1", DIMS, [channel("", back.get_fdata(), "float32")], points_of(back))
    # qform only; pixdim only.
    img = nib.Nifti1Image(typed("uint8"), None)
    img.set_qform(AFFINE, code=1)
    img.set_sform(None, code=0)
    f = d / "n1_qform.nii"
    nib.save(img, f)
    back = nib.load(f)
    assert int(back.header["sform_code"]) == 0 and int(back.header["qform_code"]) == 1
    record(f"nifti/{f.name}", "NIfTI-1", DIMS, [channel("", typed("uint8"), "uint8")], points_of(back))
    img = nib.Nifti1Image(typed("uint8"), None)
    img.header.set_zooms((0.5, 1.5, 2.0))
    img.set_qform(None, code=0)
    img.set_sform(None, code=0)
    f = d / "n1_pixdim.nii"
    nib.save(img, f)
    back = nib.load(f)
    assert int(back.header["sform_code"]) == 0 and int(back.header["qform_code"]) == 0
    pts = [(n, np.array(n) * np.array([0.5, 1.5, 2.0])) for n in PROBE]
    record(f"nifti/{f.name}", "NIfTI-1", DIMS, [channel("", typed("uint8"), "uint8")], pts)
    # 4-D: two volumes are two channels.
    a = np.stack([typed("uint8"), 200 - typed("uint8")], axis=3)
    f = d / "n1_4d_uint8.nii.gz"
    nib.save(nib.Nifti1Image(a, AFFINE), f)
    record(
        f"nifti/{f.name}",
        "NIfTI-1",
        DIMS,
        [channel("", a[..., 0], "uint8"), channel("", a[..., 1], "uint8")],
        points_of(nib.load(f)),
    )
    # RGB24: three uint8 channels.
    rgb = np.zeros(DIMS, dtype=[("R", "u1"), ("G", "u1"), ("B", "u1")])
    rgb["R"], rgb["G"], rgb["B"] = typed("uint8"), 100 + typed("uint8"), 255 - typed("uint8")
    f = d / "n1_rgb24.nii"
    nib.save(nib.Nifti1Image(rgb, AFFINE), f)
    record(
        f"nifti/{f.name}",
        "NIfTI-1",
        DIMS,
        [channel("", rgb[c], "uint8") for c in "RGB"],
        points_of(nib.load(f)),
    )
    expected["versions"]["nibabel"] = nib.__version__


def write_nrrd():
    d = OUT / "nrrd"
    d.mkdir(parents=True, exist_ok=True)
    dirs = ROT @ np.diag(SPACING)  # columns are the axis vectors
    space = {
        "space": "right-anterior-superior",
        "space directions": dirs.T,  # pynrrd: one row per axis
        "space origin": ORIGIN,
    }
    ras_points = [(n, ORIGIN + dirs @ np.array(n)) for n in PROBE]
    for t in ["uint8", "int8", "uint16", "int16", "uint32", "int32", "int64", "uint64", "float32", "float64"]:
        a = typed(t)
        f = d / f"{t}_raw.nrrd"
        nrrd.write(str(f), a, {"encoding": "raw", "endian": "little", **space})
        record(f"nrrd/{f.name}", "NRRD", DIMS, [channel("", a, KEPT.get(t, t))], ras_points)
    a = typed("int16")
    f = d / "int16_big_raw.nrrd"
    nrrd.write(str(f), a, {"encoding": "raw", "endian": "big", **space})
    record(f"nrrd/{f.name}", "NRRD", DIMS, [channel("", a, "int16")], ras_points)
    a = typed("float32")
    for enc in ["gzip", "ascii"]:
        f = d / f"float32_{enc}.nrrd"
        nrrd.write(str(f), a, {"encoding": enc, **space})
        record(f"nrrd/{f.name}", "NRRD", DIMS, [channel("", a, "float32")], ras_points)
    a = typed("uint8")
    f = d / "uint8_ascii.nrrd"
    nrrd.write(str(f), a, {"encoding": "ascii", **space})
    record(f"nrrd/{f.name}", "NRRD", DIMS, [channel("", a, "uint8")], ras_points)
    # Detached data: raw and gzip, the header in .nhdr.
    a = typed("uint16")
    for enc in ["raw", "gzip"]:
        f = d / f"detached_{enc}.nhdr"
        nrrd.write(str(f), a, {"encoding": enc, "endian": "little", **space}, detached_header=True)
        record(f"nrrd/{f.name}", "NRRD", DIMS, [channel("", a, "uint16")], ras_points)
    # LPS space, as Slicer and ITK write it: turned into RAS.
    f = d / "lps.nrrd"
    nrrd.write(
        str(f),
        typed("uint8"),
        {"encoding": "raw", "space": "left-posterior-superior", "space directions": dirs.T, "space origin": ORIGIN},
    )
    flip = np.array([-1.0, -1.0, 1.0])
    record(
        f"nrrd/{f.name}",
        "NRRD",
        DIMS,
        [channel("", typed("uint8"), "uint8")],
        [(n, flip * (ORIGIN + dirs @ np.array(n))) for n in PROBE],
    )
    # Spacings only: the local box at the origin, voxel centres at (n + 1/2) * spacing.
    f = d / "spacings.nrrd"
    nrrd.write(str(f), typed("uint8"), {"encoding": "raw", "spacings": SPACING})
    record(
        f"nrrd/{f.name}",
        "NRRD",
        DIMS,
        [channel("", typed("uint8"), "uint8")],
        [(n, (np.array(n) + 0.5) * SPACING) for n in PROBE],
    )
    # 4-D with a leading vector axis: three interleaved channels.
    v = np.stack([typed("float32"), typed("float32") * 2, -typed("float32")], axis=0)
    f = d / "vector_gzip.nrrd"
    nrrd.write(
        str(f),
        v,
        {
            "encoding": "gzip",
            "kinds": ["vector", "domain", "domain", "domain"],
            "space": "right-anterior-superior",
            "space directions": np.vstack([np.full(3, np.nan), dirs.T]),
            "space origin": ORIGIN,
        },
    )
    record(f"nrrd/{f.name}", "NRRD", DIMS, [channel("", v[c], "float32") for c in range(3)], ras_points)
    expected["versions"]["pynrrd"] = nrrd.__version__


def vtk_image(arrays, cell_arrays=(), spacing=SPACING, origin=ORIGIN, direction=ROT, dims=DIMS):
    img = vtk.vtkImageData()
    img.SetDimensions(*dims)
    img.SetSpacing(*spacing)
    img.SetOrigin(*origin)
    if direction is not None:
        img.SetDirectionMatrix(*direction.ravel())
    for name, a in arrays:
        comps = 1 if a.ndim == 3 else a.shape[3]
        flat = a.reshape(-1, comps, order="F") if a.ndim == 3 else np.stack([a[..., c].ravel(order="F") for c in range(comps)], axis=1)
        va = numpy_support.numpy_to_vtk(np.ascontiguousarray(flat), deep=1)
        va.SetName(name)
        img.GetPointData().AddArray(va)
    for name, a in cell_arrays:
        va = numpy_support.numpy_to_vtk(np.ascontiguousarray(a.ravel(order="F")), deep=1)
        va.SetName(name)
        img.GetCellData().AddArray(va)
    return img


def vtk_points(img, cell=False):
    out = []
    for n in PROBE:
        idx = [n[a] + (0.5 if cell else 0.0) for a in range(3)]
        p = [0.0, 0.0, 0.0]
        img.TransformContinuousIndexToPhysicalPoint(idx, p)
        out.append((n, p))
    return out


def write_vti(img, f, mode, compressor=None, header="UInt64", big=False):
    w = vtk.vtkXMLImageDataWriter()
    w.SetFileName(str(f))
    w.SetInputData(img)
    {"ascii": w.SetDataModeToAscii, "binary": w.SetDataModeToBinary, "appended": w.SetDataModeToAppended, "appended64": w.SetDataModeToAppended}[mode]()
    w.SetEncodeAppendedData(mode == "appended64")
    if compressor is None:
        w.SetCompressorTypeToNone()
    elif compressor == "zlib":
        w.SetCompressorTypeToZLib()
    elif compressor == "lz4":
        w.SetCompressorTypeToLZ4()
    # Small blocks, so that multi-block arrays are exercised on tiny data.
    w.SetBlockSize(64)
    if header == "UInt32":
        w.SetHeaderTypeToUInt32()
    else:
        w.SetHeaderTypeToUInt64()
    if big:
        w.SetByteOrderToBigEndian()
    else:
        w.SetByteOrderToLittleEndian()
    assert w.Write() == 1, f


def write_vtk():
    d = OUT / "vtk"
    d.mkdir(parents=True, exist_ok=True)
    types = ["uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64", "int64"]
    vec = np.stack([typed("float32"), typed("float32") + 1, typed("float32") * 3], axis=3)
    arrays = [(t, typed(t)) for t in types] + [("velocity", vec)]
    img = vtk_image(arrays)
    chans = [channel(t, typed(t), KEPT.get(t, t)) for t in types] + [
        channel("velocity", vec[..., c], "float32") for c in range(3)
    ]
    pts = vtk_points(img)
    cases = [
        ("ascii", None, "UInt64", False),
        ("binary", None, "UInt32", False),
        ("binary", "zlib", "UInt64", False),
        ("appended", None, "UInt32", False),
        ("appended", "zlib", "UInt32", False),
        ("appended", "lz4", "UInt64", False),
        ("appended64", None, "UInt64", False),
        ("appended64", "lz4", "UInt32", False),
        ("appended", None, "UInt64", True),
        ("binary", "zlib", "UInt32", True),
    ]
    for mode, comp, header, big in cases:
        f = d / f"{mode}_{comp or 'none'}_{header.lower()}{'_be' if big else ''}.vti"
        write_vti(img, f, mode, comp, header, big)
        record(f"vtk/{f.name}", "VTK XML image data", DIMS, chans, pts)
    # Cell data beside point data: two grids in one file.
    cells = tuple(n - 1 for n in DIMS)
    cv = np.arange(np.prod(cells), dtype=np.float32).reshape(cells, order="F") * 0.5
    img2 = vtk_image([("density", typed("float32"))], [("pressure", cv)])
    f = d / "point_and_cell.vti"
    write_vti(img2, f, "appended", "zlib")
    record(
        f"vtk/{f.name}",
        "VTK XML image data",
        DIMS,
        [channel("density", typed("float32"), "float32")],
        vtk_points(img2),
        cell={"dims": list(cells), "channels": [channel("pressure", cv, "float32")], "points": [[list(n), list(map(float, p))] for n, p in vtk_points(img2, cell=True)][:4]},
    )
    # Legacy STRUCTURED_POINTS, binary (big-endian) and ascii. Legacy files have no
    # direction: axes aligned.
    limg = vtk_image(
        [("scalars", typed("int16")), ("vectors", vec)], direction=None
    )
    limg.GetPointData().SetActiveScalars("scalars")
    limg.GetPointData().SetActiveVectors("vectors")
    lchans = [channel("scalars", typed("int16"), "int16")] + [channel("vectors", vec[..., c], "float32") for c in range(3)]
    for ftype in ["binary", "ascii"]:
        f = d / f"legacy_{ftype}.vtk"
        w = vtk.vtkStructuredPointsWriter()
        w.SetFileName(str(f))
        w.SetInputData(limg)
        w.SetFileType(vtk.VTK_BINARY if ftype == "binary" else vtk.VTK_ASCII)
        assert w.Write() == 1
        record(f"vtk/{f.name}", "VTK legacy structured points", DIMS, lchans, vtk_points(limg))
    expected["versions"]["vtk"] = vtk.vtkVersion.GetVTKVersion()


def write_tiff():
    d = OUT / "tiff"
    d.mkdir(parents=True, exist_ok=True)

    def stack(a):
        # Page k, row r, column c = voxel (c, r, k).
        return np.ascontiguousarray(np.transpose(a, (2, 1, 0)))

    local = lambda s: [(n, (np.array(n) + 0.5) * np.array(s)) for n in PROBE]
    for t in ["uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64"]:
        a = typed(t)
        f = d / f"{t}.tif"
        tifffile.imwrite(f, stack(a), photometric="minisblack")
        record(f"tiff/{f.name}", "TIFF stack", DIMS, [channel("", a, t)], local([1, 1, 1]), spacing_in_file=False)
    # ImageJ hyperstack with spacing, deflate-compressed; LZW.
    a = typed("uint16")
    f = d / "imagej_uint16_deflate.tif"
    tifffile.imwrite(
        f,
        stack(a),
        imagej=True,
        resolution=(1 / 0.5, 1 / 1.5),
        metadata={"spacing": 2.0, "unit": "micron", "axes": "ZYX"},
        compression="zlib",
    )
    record(f"tiff/{f.name}", "TIFF stack", DIMS, [channel("", a, "uint16")], local([0.5, 1.5, 2.0]), units="micron")
    a = typed("float32")
    f = d / "float32_lzw.tif"
    tifffile.imwrite(f, stack(a), photometric="minisblack", compression="lzw")
    record(f"tiff/{f.name}", "TIFF stack", DIMS, [channel("", a, "float32")], local([1, 1, 1]), spacing_in_file=False)
    # RGB pixels: three channels.
    rgb = np.stack([typed("uint8"), 100 + typed("uint8"), 255 - typed("uint8")], axis=3)
    f = d / "rgb.tif"
    tifffile.imwrite(f, np.ascontiguousarray(np.transpose(rgb, (2, 1, 0, 3))), photometric="rgb")
    record(
        f"tiff/{f.name}",
        "TIFF stack",
        DIMS,
        [channel("", rgb[..., c], "uint8") for c in range(3)],
        local([1, 1, 1]),
        spacing_in_file=False,
    )
    expected["versions"]["tifffile"] = tifffile.__version__


def write_brain():
    """The ICBM152 T1 channel (99 x 117 x 95 uint8, 2 mm, RAS+; voxel centre (i, j, k)
    at (-97.5 + 2i, -133.5 + 2j, -71.5 + 2k) mm) in every format."""
    d = OUT / "brain"
    d.mkdir(parents=True, exist_ok=True)
    dims = (99, 117, 95)
    flat = np.fromfile(BRAIN, dtype="<u1")
    a = flat.reshape(dims[::-1]).transpose(2, 1, 0)  # [x, y, z]
    origin = np.array([-97.5, -133.5, -71.5])
    aff = np.diag([2.0, 2.0, 2.0, 1.0])
    aff[:3, 3] = origin
    world = [(n, origin + 2.0 * np.array(n)) for n in [(0, 0, 0), (98, 116, 94), (50, 60, 40)]]
    raw = "../../../../examples/brain/t1_99x117x95_uint8.raw"

    img = nib.Nifti1Image(a, aff)
    img.header.set_xyzt_units("mm")
    nib.save(img, d / "t1.nii.gz")
    record("brain/t1.nii.gz", "NIfTI-1", dims, [{"name": "", "type": "uint8", "raw": raw}], world)

    nrrd.write(
        str(d / "t1.nrrd"),
        a,
        {
            "encoding": "gzip",
            "space": "right-anterior-superior",
            "space directions": np.diag([2.0, 2.0, 2.0]),
            "space origin": origin,
        },
        compression_level=9,
    )
    record("brain/t1.nrrd", "NRRD", dims, [{"name": "", "type": "uint8", "raw": raw}], world)

    img = vtk_image([("t1", a)], spacing=(2.0, 2.0, 2.0), origin=origin, direction=np.eye(3), dims=dims)
    w = vtk.vtkXMLImageDataWriter()
    w.SetFileName(str(d / "t1.vti"))
    w.SetInputData(img)
    w.SetDataModeToAppended()
    w.SetEncodeAppendedData(False)
    w.SetCompressorTypeToZLib()
    w.SetCompressionLevel(9)
    assert w.Write() == 1
    record("brain/t1.vti", "VTK XML image data", dims, [{"name": "t1", "type": "uint8", "raw": raw}], world)

    tifffile.imwrite(
        d / "t1.tif",
        np.ascontiguousarray(a.transpose(2, 1, 0)),
        imagej=True,
        resolution=(0.5, 0.5),
        metadata={"spacing": 2.0, "unit": "mm", "axes": "ZYX"},
        compression="zlib",
        compressionargs={"level": 9},
    )
    record(
        "brain/t1.tif",
        "TIFF stack",
        dims,
        [{"name": "", "type": "uint8", "raw": raw}],
        [(n, (np.array(n) + 0.5) * 2.0) for n in [(0, 0, 0), (98, 116, 94)]],
        units="mm",
    )

    # Legacy VTK cannot compress: a 24-slice slab (z = 36..59) keeps it small.
    z0, z1 = 36, 60
    slab = a[:, :, z0:z1]
    img = vtk_image([("t1", slab)], spacing=(2.0, 2.0, 2.0), origin=origin + [0, 0, 2.0 * z0], direction=None, dims=slab.shape)
    img.GetPointData().SetActiveScalars("t1")
    w = vtk.vtkStructuredPointsWriter()
    w.SetFileName(str(d / "t1_slab.vtk"))
    w.SetInputData(img)
    w.SetFileType(vtk.VTK_BINARY)
    assert w.Write() == 1
    record(
        "brain/t1_slab.vtk",
        "VTK legacy structured points",
        slab.shape,
        [{"name": "t1", "type": "uint8", "raw": raw, "z_range": [z0, z1]}],
        [((0, 0, 0), origin + [0, 0, 2.0 * z0]), ((98, 116, 23), origin + 2.0 * np.array([98, 116, 23 + z0]))],
    )


def main():
    if OUT.exists():
        shutil.rmtree(OUT)
    OUT.mkdir(parents=True)
    write_nifti()
    write_nrrd()
    write_vtk()
    write_tiff()
    write_brain()
    expected["versions"]["numpy"] = np.__version__
    (OUT / "expected.json").write_text(json.dumps(expected, indent=1) + "\n")
    total = sum(f.stat().st_size for f in OUT.rglob("*") if f.is_file())
    print(f"{len(expected['fixtures'])} fixtures, {total} bytes in {OUT}")


if __name__ == "__main__":
    main()
