#!/usr/bin/env python3
"""Writes the hand-made seed corpora of fuzz/corpus/<target>/: small valid inputs of
each kind, shrunk from the repository's examples (examples/brain, examples/scenes) to
the fixture files the fuzz targets provide (fuzz/src/lib.rs: a_2x2x2_uint8.raw,
b_2x2x2_float32.raw, c_3x2x1_uint16.raw, plain.raw, t.json, pv.json, tex.png,
buf.bin, d.raw.gz, the quad of triangle_scene below). Run it from anywhere; it replaces the seeds it writes and nothing else.

The volume-format targets (nifti, nrrd, vtk, vti, tiff) start from the reference
writers' fixtures of tests/data/formats/ (5 x 4 x 3 voxels, every type, byte order,
encoding and compression the readers take; see scripts/make_format_fixtures.py),
copied as they are, plus a few made here from them: NIfTI pairs, NRRDs whose detached
data are fixture files, a tiny VTK XML file.

Seeds are inputs, not tests: the fuzzer mutates them, so each is short and covers one
feature (a data: buffer, a texture, a sparse accessor, a spot light, ...)."""

import base64
import gzip
import json
import pathlib
import struct
import zlib

CORPUS = pathlib.Path(__file__).resolve().parent / "corpus"
FORMATS = CORPUS.parent.parent / "tests" / "data" / "formats"


def write(target, name, data):
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    (d / name).write_bytes(data)


def compact(doc):
    return json.dumps(doc, separators=(",", ":"))


def f32s(*v):
    return struct.pack(f"<{len(v)}f", *v)


def u16s(*v):
    return struct.pack(f"<{len(v)}H", *v)


def png_2x2():
    """A 2x2 RGBA PNG, written by hand (no imaging library needed)."""
    def chunk(kind, body):
        c = struct.pack(">I", len(body)) + kind + body
        return c + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)
    rows = b"".join(b"\0" + bytes(r) for r in (
        [255, 0, 0, 255, 0, 255, 0, 255], [0, 0, 255, 255, 255, 255, 255, 128]))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 2, 2, 8, 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))


def data_uri(b, mime="application/octet-stream"):
    return f"data:{mime};base64," + base64.b64encode(b).decode()


# --- raw: "<file name>[|X,Y,Z[|type]]\n<voxel bytes>" ------------------------------
write("raw", "uint8", b"a_2x2x2_uint8.raw\n" + bytes(range(8)))
write("raw", "float32", b"density_3x1x1_float32.raw\n" + f32s(0.0, 1.5, float("nan")))
write("raw", "double64", b"x_1x1x1_double64.raw\n" + struct.pack("<d", -2.5))
write("raw", "int16-override", b"plain.raw|2,2,1|int16\n" + struct.pack("<4h", -1, 0, 1, 300))
write("raw", "type-override", b"t_2x1x1_UINT16.RAW||uint8\n\x01\x02")
write("raw", "uint32", b"dark_matter_1x2x1_uint32.raw\n" + struct.pack("<2I", 7, 2**32 - 1))
write("raw", "int8-int32", b"m_1x1x2_int32.raw|1,1,1|int8\n\x80")

# --- tf: TF files and --tf names -----------------------------------------------------
brain = pathlib.Path(__file__).resolve().parent.parent / "examples" / "brain"
write("tf", "t1.json", (brain / "t1.json").read_text())
write("tf", "minimal.json", '{"color":[[0,1,1,1]],"opacity":[[0,0.5]]}')
write("tf", "shading.json", compact({
    "name": "s", "domain": [-1.0, 1e3], "opacity_scale": 3.5,
    "color": [[0, 0, 0, 0], [0.5, 1, 0, 0], [1, 1, 1, 1]],
    "opacity": [[0, 0], [0.5, 1], [0.5, 0.2], [1, 0.7]],
    "shading": {"diffuse": 0.5, "specular": 0.1, "shininess": 8}}))
write("tf", "paraview.json", compact([{
    "Name": "Cool to Warm", "ColorSpace": "Diverging",
    "RGBPoints": [-1, 0.23, 0.3, 0.75, 0, 0.86, 0.86, 0.86, 1, 0.7, 0.016, 0.15],
    "Points": [-1, 0, 0.5, 0, 0, 0.5, 0.3, 1, 0.5, 0.8, 0.6, 0.5, 1, 1, 0.5, 0]}]))
write("tf", "paraview-object.json", '{"RGBPoints":[0,0,0,1,10,1,0,0]}')
write("tf", "viridis", "viridis")
write("tf", "magma", "magma")

# --- manifest: volume.json against the fixture directory ------------------------------
write("manifest", "brain-like.json", compact({
    "spacing": [2, 2, 2], "macrocell_size": 8,
    "channels": [{"uri": "a_2x2x2_uint8.raw", "transfer_function": "t.json"},
                 {"uri": "b_2x2x2_float32.raw", "transfer_function": "pv.json"},
                 {"uri": "a_2x2x2_uint8.raw"}]}))
write("manifest", "inline.json", compact({
    "dims": [2, 2, 2], "unit_distance": 0.5,
    "channels": [{"uri": "plain.raw", "type": "int16",
                  "transfer_function": {"color": [[0, 0, 1, 0]], "opacity": [[0, 0], [1, 0.5]]}}]}))
write("manifest", "uint16.json", '{"channels":[{"uri":"c_3x2x1_uint16.raw","type":"uint16"}]}')

# --- gltf and glb: scenes --------------------------------------------------------------
TF_INLINE = {"domain": [0, 7], "color": [[0, 1, 0.5, 0]], "opacity": [[0, 0], [1, 1]]}
VOLUME = {"MDWT_volume": {"spacing": [1, 1, 1], "unit_distance": 0.5, "macrocell_size": 2,
                          "channels": [{"uri": "a_2x2x2_uint8.raw", "transfer_function": "t.json"},
                                       {"uri": "b_2x2x2_float32.raw", "transfer_function": TF_INLINE},
                                       {"uri": "a_2x2x2_uint8.raw"}]}}
LIGHTS = {"KHR_lights_punctual": {"lights": [
    {"type": "directional", "color": [1, 0.97, 0.9], "intensity": 1.3},
    {"type": "point", "intensity": 20, "range": 10},
    {"type": "spot", "intensity": 5, "spot": {"innerConeAngle": 0.1, "outerConeAngle": 0.6}}]}}
Q = 0.7071067811865476


def triangle_scene(buffer, extra_material=None, sparse=False):
    """A quad of two triangles with normals and UVs, from one buffer."""
    pos = f32s(0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0)
    nrm = f32s(*([0, 0, 1] * 4))
    uv = f32s(0, 0, 1, 0, 1, 1, 0, 1)
    idx = u16s(0, 1, 2, 0, 2, 3)
    data = pos + nrm + uv + idx
    views = [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
             {"buffer": 0, "byteOffset": 48, "byteLength": 48},
             {"buffer": 0, "byteOffset": 96, "byteLength": 32},
             {"buffer": 0, "byteOffset": 128, "byteLength": 12, "target": 34963}]
    accessors = [
        {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
         "min": [0, 0, 0], "max": [1, 1, 0]},
        {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
        {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}]
    if sparse:
        # POSITION without a view, all from a sparse substitution.
        data += u16s(0, 1, 2, 3) + pos
        views += [{"buffer": 0, "byteOffset": 140, "byteLength": 8},
                  {"buffer": 0, "byteOffset": 148, "byteLength": 48}]
        accessors[0] = {"componentType": 5126, "count": 4, "type": "VEC3",
                        "min": [0, 0, 0], "max": [1, 1, 0],
                        "sparse": {"count": 4, "indices": {"bufferView": 4, "componentType": 5123},
                                   "values": {"bufferView": 5}}}
    material = {"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.3, 0.2, 1]},
                "emissiveFactor": [0.1, 0, 0]}
    if extra_material:
        material = extra_material
    doc = {"asset": {"version": "2.0"},
           "buffers": [dict(buffer(data), byteLength=len(data))],
           "bufferViews": views, "accessors": accessors,
           "materials": [material],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
                                       "indices": 3, "material": 0}]}],
           "nodes": [{"mesh": 0, "scale": [2, 2, 2]}], "scenes": [{"nodes": [0]}], "scene": 0}
    return doc, data


embedded = lambda data: {"uri": data_uri(data)}
external = lambda data: {"uri": "buf.bin"}

# The example scenes, shrunk: volumes, camera, lights and settings, no buffers.
write("gltf", "overlap.gltf", compact({
    "asset": {"version": "2.0"}, "extensionsUsed": ["MDWT_volume", "KHR_lights_punctual"],
    "extensions": LIGHTS, "extras": {"mdwt": {"background": [0.05, 0.05, 0.08], "ambient": 0.25,
                                              "exposure": 0, "unit_distance": 2}},
    "cameras": [{"type": "perspective", "perspective": {"yfov": 0.6, "znear": 1, "aspectRatio": 1.5}}],
    "nodes": [{"name": "v", "rotation": [-Q, 0, 0, Q], "translation": [-1, 0, 2], "extensions": VOLUME},
              {"name": "w", "scale": [2, 2, -2], "children": [2],
               "extensions": {"MDWT_volume": {"channels": [{"uri": "c_3x2x1_uint16.raw"}]}}},
              {"matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 5, 0, 0, 1],
               "extensions": {"KHR_lights_punctual": {"light": 2}}},
              {"rotation": [-0.48, -0.23, -0.13, 0.84], "extensions": {"KHR_lights_punctual": {"light": 0}}},
              {"translation": [0, 3, 0], "extensions": {"KHR_lights_punctual": {"light": 1}}},
              {"camera": 0, "translation": [2, 2, 8]}],
    "scenes": [{"nodes": [0, 1, 3, 4, 5], "extras": {"mdwt": {"exposure": "auto"}}}], "scene": 0}))
doc, _ = triangle_scene(embedded)
write("gltf", "mesh-data-uri.gltf", compact(doc))
doc, _ = triangle_scene(external)
doc["cameras"] = [{"type": "orthographic", "orthographic": {"xmag": 2, "ymag": 1, "znear": 0, "zfar": 9}}]
doc["nodes"].append({"camera": 0, "translation": [0, 0, 5]})
doc["scenes"][0]["nodes"].append(1)
write("gltf", "mesh-file-ortho.gltf", compact(doc))
textured = {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "extensions": {
    "KHR_texture_transform": {"offset": [0.5, 0], "rotation": 0.3, "scale": [2, 2], "texCoord": 0}}}},
    "emissiveFactor": [1, 1, 1], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 2}}}
doc, _ = triangle_scene(embedded, textured)
doc["extensionsUsed"] = ["KHR_texture_transform", "KHR_materials_emissive_strength"]
doc["textures"] = [{"source": 0, "sampler": 0}]
doc["samplers"] = [{"wrapS": 33648, "wrapT": 33071}]
doc["images"] = [{"uri": data_uri(png_2x2(), "image/png")}]
write("gltf", "texture-data-uri.gltf", compact(doc))
doc["images"] = [{"uri": "tex.png", "name": "file"}]
write("gltf", "texture-file.gltf", compact(doc))
doc, _ = triangle_scene(embedded, sparse=True)
del doc["scene"]
write("gltf", "sparse-no-default-scene.gltf", compact(doc))
write("gltf", "roots-only.gltf", compact({
    "asset": {"version": "2.0"}, "extensionsRequired": ["MDWT_volume"], "extensionsUsed": ["MDWT_volume"],
    "nodes": [{"children": [1], "translation": [1, 0, 0]},
              {"extensions": {"MDWT_volume": {"dims": [2, 2, 2],
                                              "channels": [{"uri": "plain.raw", "type": "int16",
                                                            "transfer_function": "pv.json"}]}}}]}))


def glb(doc, bin_data=None, extra_chunk=False):
    j = json.dumps(doc, separators=(",", ":")).encode()
    j += b" " * (-len(j) % 4)
    out = struct.pack("<I", len(j)) + b"JSON" + j
    if bin_data is not None:
        b = bin_data + b"\0" * (-len(bin_data) % 4)
        out += struct.pack("<I", len(b)) + b"BIN\0" + b
    if extra_chunk:
        out += struct.pack("<I", 4) + b"XTRA" + b"\0\0\0\0"
    return b"glTF" + struct.pack("<II", 2, 12 + len(out)) + out


doc, data = triangle_scene(lambda d: {})
write("glb", "mesh.glb", glb(doc, data))
doc, data = triangle_scene(lambda d: {}, textured)
img = png_2x2()
doc["bufferViews"].append({"buffer": 0, "byteOffset": len(data), "byteLength": len(img)})
data += img
doc["buffers"][0]["byteLength"] = len(data)
doc["textures"] = [{"source": 0}]
doc["images"] = [{"bufferView": 4, "mimeType": "image/png"}]
write("glb", "texture-view.glb", glb(doc, data, extra_chunk=True))
doc, data = triangle_scene(lambda d: {}, sparse=True)
doc["nodes"][0]["extensions"] = VOLUME
doc["extensionsUsed"] = ["MDWT_volume"]
write("glb", "sparse-volume.glb", glb(doc, data))
write("glb", "json-only.glb", glb(json.loads((CORPUS / "gltf" / "roots-only.gltf").read_text())))

# --- cli_values: flag values -------------------------------------------------------------
for name, text in [("vec3", "1,2.5,-3"), ("light", "-1,-1,-1,2"), ("light3", " 0, 1 ,0"),
                   ("camera", "0,0,5,0,0,0,0,1,0,40"), ("dims", "99,117,95"),
                   ("exposure", "-1.5"), ("auto", "AUTO"), ("type", "double64"), ("exp", "1e-3")]:
    write("cli_values", name, text)


# --- volume formats: the reference writers' fixtures, and a few made from them ------------
for target, folder, pattern in [("nifti", "nifti", "*"), ("nrrd", "nrrd", "*.nrrd"),
                                ("vtk", "vtk", "*.vtk"), ("vti", "vtk", "*.vti"),
                                ("tiff", "tiff", "*.tif")]:
    for f in sorted((FORMATS / folder).glob(pattern)):
        # libFuzzer's -max_len (scripts/fuzz.sh) is 8192.
        assert f.stat().st_size <= 8192, f
        write(target, f.name, f.read_bytes())

# A NIfTI pair: the target writes the bytes after the header as the `.img` beside it.
def nifti_pair(name, v2):
    b = bytearray((FORMATS / "nifti" / name).read_bytes())
    if v2:
        b[4:8] = b"ni2\0"
        old = struct.unpack_from("<q", b, 168)[0]
        struct.pack_into("<q", b, 168, old - 540)
    else:
        b[344:348] = b"ni1\0"
        old = struct.unpack_from("<f", b, 108)[0]
        struct.pack_into("<f", b, 108, old - 348)
    return bytes(b)
write("nifti", "pair_n1_uint8.hdr", nifti_pair("n1_uint8.nii", False))
write("nifti", "pair_n2_uint16.hdr", nifti_pair("n2_uint16.nii", True))
# gzip of a NIfTI-2, big-endian float64 is among the fixtures; one of NIfTI-1 int16 too.
write("nifti", "n1_int16_be.nii.gz", gzip.compress((FORMATS / "nifti" / "n1_int16_be.nii").read_bytes(), mtime=0))

# NRRDs with detached data: fixture files (raw, gzip) and the input itself.
NHDR = "NRRD0004\ntype: {t}\ndimension: 3\nsizes: {s}\nendian: little\nencoding: {e}\n{extra}"
write("nrrd", "detached_raw.nhdr", NHDR.format(t="uint16", s="3 2 1", e="raw",
      extra="spacings: 0.5 1 2\ndata file: c_3x2x1_uint16.raw\n"))
write("nrrd", "detached_gzip.nhdr", NHDR.format(t="uint8", s="2 2 2", e="gzip",
      extra="space: left-posterior-superior\nspace directions: (1,0,0) (0,2,0) (0,0,3)\n"
            "space origin: (1,2,3)\ndata file: d.raw.gz\n"))
write("nrrd", "self_byte_skip.nhdr", NHDR.format(t="int16", s="2 2 1", e="raw",
      extra="data file: fuzz.nrrd\nbyte skip: -1\n\n").encode() + struct.pack("<4h", -5, 0, 5, 300))
write("nrrd", "line_skip_hex.nrrd", NHDR.format(t="uint8", s="2 2 1", e="hex",
      extra="line skip: 1\n\nskipped line\n00 ff 10 7f\n"))
write("nrrd", "vector_kinds.nrrd",
      "NRRD0004\ntype: float\ndimension: 4\nsizes: 2 2 1 1\nkinds: vector domain domain domain\n"
      "encoding: ascii\n\n0 1 2 3.5\n")

# A tiny VTK XML file: one ascii point array and one base64 cell array.
write("vti", "tiny_ascii_binary.vti",
      '<?xml version="1.0"?>\n<VTKFile type="ImageData" version="1.0" byte_order="LittleEndian" '
      'header_type="UInt32">\n<ImageData WholeExtent="0 1 0 1 0 1" Origin="0 0 0" Spacing="1 2 3">\n'
      '<Piece Extent="0 1 0 1 0 1">\n<PointData Scalars="p">\n'
      '<DataArray type="Float32" Name="p" format="ascii">0 1 2 3 4 5 6 7</DataArray>\n'
      '</PointData>\n<CellData>\n<DataArray type="UInt8" Name="c" format="binary">'
      + base64.b64encode(struct.pack("<I", 1) + b"\x2a").decode()
      + '</DataArray>\n</CellData>\n</Piece>\n</ImageData>\n</VTKFile>\n')
