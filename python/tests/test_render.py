"""mdwt.render and its arguments: shapes, dtypes, every voxel type, errors."""

import re

import numpy as np
import pytest

import mdwt

SUPPORTED = ["u1", "i1", "u2", "i2", "u4", "i4", "f4", "f8"]


def blob(shape=(12, 10, 8), dtype="f4", scale=100):
    """A smooth bump in the middle of the box, in the value range of `dtype`."""
    z, y, x = np.meshgrid(*[np.linspace(-1, 1, n) for n in shape], indexing="ij")
    v = np.exp(-3 * (x * x + y * y + z * z)) * scale
    return v.astype(dtype)


def test_the_readme_line_works():
    img = mdwt.render([np.ones((8, 8, 8), "f4")], spp=1)
    assert img.shape == (512, 512, 4) and img.dtype == np.float32


def test_shape_dtype_and_layout_of_the_picture():
    img = mdwt.render([blob()], width=40, height=24, spp=2)
    assert img.shape == (24, 40, 4) and img.dtype == np.float32
    assert img.flags.c_contiguous and img.flags.writeable
    # Premultiplied: colour never exceeds alpha times the brightest TF colour (1).
    assert np.all(img[..., :3] <= img[..., 3:4] + 1e-6)
    assert 0 < img[..., 3].max() <= 1
    # The bump is in the middle, not at the edges.
    assert img[12, 20, 3] > img[0, 0, 3]


def test_width_alone_keeps_a_square_without_a_camera_aspect():
    assert mdwt.render([blob()], width=30, spp=1).shape == (30, 30, 4)
    assert mdwt.render([blob()], height=20, spp=1).shape == (20, 20, 4)


@pytest.mark.parametrize("dtype", SUPPORTED)
def test_every_voxel_type_renders_borrowed(dtype):
    scale = {"u1": 250, "i1": 120, "u2": 60000, "i2": 30000}.get(dtype, 1000)
    a = blob(dtype=dtype, scale=scale)
    r = mdwt.Renderer([a], width=16, spp=1)
    (ch,) = r.channels
    assert ch["dtype"] == np.dtype(dtype).name
    assert ch["shape"] == a.shape
    assert ch["borrowed"] and ch["address"] == a.ctypes.data
    img = r.render()
    assert img[..., 3].max() > 0


@pytest.mark.parametrize("dtype", ["i8", "u8", "f2", "bool", "c8"])
def test_unsupported_dtypes_are_input_errors(dtype):
    with pytest.raises(mdwt.InputError, match="arrays\\[0\\]: dtype"):
        mdwt.render([np.zeros((4, 4, 4), dtype)], spp=1)


def test_several_channels_a_list_or_a_4d_array():
    a, b = blob(scale=100), blob(scale=100)[::-1].copy()
    stacked = np.stack([a, b])
    r_list = mdwt.Renderer([a, b], width=20, spp=2, seed=4)
    r_4d = mdwt.Renderer(stacked, width=20, spp=2, seed=4)
    assert [c["borrowed"] for c in r_4d.channels] == [True, True]
    assert r_4d.channels[1]["address"] == stacked[1].ctypes.data
    np.testing.assert_array_equal(r_list.render(), r_4d.render())
    # Channels get distinct default maps.
    tfs = r_list.transfer_functions()
    assert len(tfs) == 2 and tfs[0]["color"] != tfs[1]["color"]


def test_copies_only_where_needed_and_then_the_same_pixels():
    a = blob(dtype="u2", scale=60000)
    ref = mdwt.render([a], width=20, spp=2, seed=1)
    swapped = a.astype(">u2")            # another byte order
    strided = np.asfortranarray(a)       # not C-contiguous
    sliced = blob(shape=(12, 10, 16), dtype="u2", scale=60000)[:, :, ::2]
    for other in (swapped, strided):
        r = mdwt.Renderer([other], width=20, spp=2, seed=1)
        assert not r.channels[0]["borrowed"]
        np.testing.assert_array_equal(r.render(), ref)
    assert not mdwt.Renderer([sliced], width=8, spp=1).channels[0]["borrowed"]
    assert not mdwt.Renderer([a], width=8, spp=1, copy=True).channels[0]["borrowed"]
    # A nested list is an array-like too (copied, of course).
    r = mdwt.Renderer([a.astype("f4").tolist()], width=20, spp=2, seed=1)
    assert r.channels[0]["dtype"] == "float64" and not r.channels[0]["borrowed"]


def test_a_nested_list_of_int64_is_refused_with_advice():
    with pytest.raises(mdwt.InputError, match="astype"):
        mdwt.render([[[[1, 2], [3, 4]]]], spp=1)


def test_settings_mirror_the_flags():
    a = blob()
    base = dict(width=24, spp=2, seed=2)
    img = mdwt.render([a], **base)
    assert not np.array_equal(img, mdwt.render([a], **{**base, "seed": 3}))
    lit = mdwt.render([a], **base, lights=[((0, -1, 0), 2.0)], ambient=0.2, shadows=False)
    assert not np.array_equal(img, lit)
    with_bg = mdwt.render([a], **base, background=(0.0, 0.0, 1.0))
    assert with_bg[0, 0, 2] == pytest.approx(1.0)
    for method in mdwt.methods():
        out = mdwt.render([a], width=12, spp=1, method=method)
        assert out.shape == (12, 12, 4)
    dict_tf = {"domain": [0, 100], "color": [[0, 1, 0, 0], [1, 1, 1, 0]],
               "opacity": [[0, 0], [1, 0.9]]}
    red = mdwt.render([a], **base, tfs=[dict_tf])
    assert red[..., 0].sum() > 0 and red[..., 2].sum() == 0
    assert np.array_equal(red, mdwt.render([a], **base, tfs=dict_tf))
    cam = mdwt.render([a], **base, camera=((4, 5, 40), (4, 5, 6), (0, 1, 0), 20))
    assert not np.array_equal(cam, img)
    layers = mdwt.Renderer([a], **base, aovs=["depth", "samples"])
    layers.render()
    assert set(layers.layers()) == {"depth", "samples"}
    assert layers.layers()["depth"].shape == (24, 24)


def test_paths_of_every_kind(tmp_path):
    a = blob(dtype="u1", scale=250)
    raw = tmp_path / "blob_8x10x12_uint8.raw"
    a.tofile(raw)
    from_file = mdwt.render(str(raw), width=16, spp=2)
    from_path = mdwt.render(raw, width=16, spp=2)
    from_list = mdwt.render([raw], width=16, spp=2)
    from_array = mdwt.render([a], width=16, spp=2)
    for other in (from_path, from_list, from_array):
        np.testing.assert_array_equal(from_file, other)
    plain = tmp_path / "plain.raw"
    a.tofile(plain)
    np.testing.assert_array_equal(
        mdwt.render(plain, dims=(8, 10, 12), dtype=np.uint8, width=16, spp=2), from_file)


def test_errors_are_exceptions_naming_the_option():
    a = [blob()]
    with pytest.raises(FileNotFoundError) as e:
        mdwt.render("no/such/volume.nii.gz")
    assert isinstance(e.value, mdwt.NotFoundError) and isinstance(e.value, mdwt.Error)
    assert e.value.errno == 2 and e.value.filename == "no/such/volume.nii.gz"
    cases = {
        "method: unknown method `fast`": dict(method="fast"),
        "spacing: [1, 0, 1] must be positive": dict(spacing=(1, 0, 1)),
        "unit_distance: -2 must be a positive": dict(unit_distance=-2),
        "ambient: -1 must be finite": dict(ambient=-1),
        "camera: camera eye and target": dict(camera=((1, 1, 1), (1, 1, 1), (0, 1, 0), 30)),
        "camera: (eye, target, up, fovy_degrees)": dict(camera=(1, 2, 3)),
        "tfs[1]: more tfs than the 1 channels": dict(tfs=["viridis", "magma"]),
        "no-such-map: no such transfer-function file": dict(tfs=["no-such-map"]),
        "shadow_estimator: unknown estimator": dict(shadow_estimator="exact"),
        "exposure: exposure must be": dict(exposure="bright"),
        "dims and dtype apply to raw files": dict(dims=(1, 2, 3)),
        "lights[0] direction: 3 numbers": dict(lights=[(1, 2)]),
        "lights: each light": dict(lights=[(1, 2, 3, 4)]),
        "spp: a positive whole number": dict(spp=0),
        "width: 20000 is more than 16384": dict(width=20000),
        "aovs: unknown layer": dict(aovs=["normals"]),
    }
    for message, kwargs in cases.items():
        with pytest.raises(mdwt.InputError, match=re.escape(message)):
            mdwt.render(a, **kwargs)
    with pytest.raises(ValueError, match="tfs\\[0\\]"):
        mdwt.render(a, tfs=[{"color": [[0, 2, 0, 0]], "opacity": [[0, 1]]}])
    with pytest.raises(mdwt.RenderError, match="too large"):
        mdwt.render(a, width=16384, height=16384)
    with pytest.raises(mdwt.InputError, match="3-D array"):
        mdwt.render([np.zeros((4, 4))])
    with pytest.raises(mdwt.InputError, match="share dimensions"):
        mdwt.render([np.zeros((4, 4, 4), "f4"), np.zeros((4, 4, 5), "f4")])
    with pytest.raises(mdwt.InputError, match="either paths or arrays"):
        mdwt.render(["a.raw", np.zeros((2, 2, 2))])
    with pytest.raises(mdwt.InputError, match="source"):
        mdwt.render(42)
    with pytest.raises(TypeError, match="sppp"):
        mdwt.render(a, sppp=3)


def test_nothing_panics_into_python():
    # A panic inside the extension arrives as mdwt.InternalError, an ordinary
    # Exception, not as PyO3's PanicException (a BaseException).
    with pytest.raises(mdwt.InternalError, match="a bug in mdwt"):
        mdwt._mdwt._check_panics_are_caught()


def test_notebook_image():
    img = mdwt.render([blob()], width=20, spp=1)
    shown = mdwt.Image(img)
    png = shown._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert int.from_bytes(png[16:20], "big") == 20 and int.from_bytes(png[20:24], "big") == 20
    assert np.asarray(shown).shape == (20, 20, 4)
    side = mdwt.show(img, mdwt.render([blob()], width=10, spp=1), gap=2)
    assert side.shape == (20, 32, 4)
    assert mdwt.to_png(img, alpha=False)[25] == 2   # colour type RGB
    assert mdwt.to_png(img)[25] == 6                # RGBA, straight alpha
