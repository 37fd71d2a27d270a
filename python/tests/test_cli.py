"""The same inputs, options and seed give the same pixels as `mdwt render -o x.exr`,
bit for bit: both load through mdwt-setup and render with the same Renderer."""

import numpy as np
import pytest

import mdwt
from conftest import BRAIN_DIR, BRAIN_NII, BRAIN_RAW, REPO

SCENE = REPO / "examples" / "scenes" / "brain-on-plane.gltf"

CAMERA = ((-260, 300, 230), (99, 117, 95), (0, 0, 1), 30)
CAMERA_FLAG = "-260,300,230,99,117,95,0,0,1,30"

CASES = {
    "nifti, defaults": ([BRAIN_NII], ["--width", 48, "--spp", 3, "--seed", 5],
                        dict(width=48, spp=3, seed=5)),
    "nifti, tf, light, camera, size": (
        [BRAIN_NII],
        ["--width", 40, "--height", 30, "--spp", 2, "--seed", 9, "--tf", "magma",
         "--light", "1,-1,-1,2", "--camera", CAMERA_FLAG, "--ambient", 0.2],
        dict(width=40, height=30, spp=2, seed=9, tfs=["magma"], lights=[((1, -1, -1), 2)],
             camera=CAMERA, ambient=0.2)),
    "manifest with its own TFs, ndda, background": (
        [BRAIN_DIR],
        ["--width", 36, "--spp", 2, "--method", "ndda", "--background", "0.1,0.2,0.3"],
        dict(width=36, spp=2, method="ndda", background=(0.1, 0.2, 0.3))),
    "glTF scene with surfaces, its lights auto-exposed": (
        [SCENE], ["--width", 40, "--spp", 2, "--seed", 3], dict(width=40, spp=2, seed=3)),
    "raw file, spacing, marcher, unit distance": (
        [BRAIN_RAW],
        ["--width", 32, "--spp", 1, "--spacing", "2,2,2", "--method", "rm-mix",
         "--unit-distance", 4, "--macrocell", 4],
        dict(width=32, spp=1, spacing=(2, 2, 2), method="rm-mix", unit_distance=4,
             macrocell=4)),
}


@pytest.mark.parametrize("case", CASES)
def test_same_seed_same_pixels_as_the_command(case, cli, tmp_path):
    paths, flags, kwargs = CASES[case]
    out = tmp_path / "cli.exr"
    cli("render", *paths, *flags, "-o", out, "--quiet")
    expected = mdwt.read_exr(out)
    got = mdwt.render([str(p) for p in paths] if len(paths) > 1 else paths[0], **kwargs)
    assert got.shape == expected.shape
    assert got.tobytes() == expected.tobytes(), f"{case}: max |diff| {np.abs(got - expected).max()}"


def test_an_array_renders_as_the_raw_file_it_was_read_from(cli, tmp_path):
    # The brain's voxels as numpy holds them ([z, y, x], C order): borrowed, and the
    # same pixels as `--raw` with the same spacing.
    t1 = np.fromfile(BRAIN_RAW, np.uint8).reshape(95, 117, 99)
    out = tmp_path / "cli.exr"
    cli("render", "--raw", BRAIN_RAW, "--spacing", "2,2,2", "--width", 40, "--spp", 2,
        "--seed", 11, "--tf", "grayscale", "--camera", CAMERA_FLAG, "-o", out, "--quiet")
    r = mdwt.Renderer([t1], spacing=(2, 2, 2), width=40, spp=2, seed=11, tfs=["grayscale"],
                      camera=CAMERA)
    assert r.channels[0]["borrowed"]
    assert r.render().tobytes() == mdwt.read_exr(out).tobytes()


def test_save_writes_what_the_command_writes(cli, tmp_path):
    cli("render", BRAIN_NII, "--width", 24, "--spp", 1, "-o", tmp_path / "cli.exr", "--quiet")
    img = mdwt.render(BRAIN_NII, width=24, spp=1)
    mdwt.save(img, tmp_path / "py.exr")
    assert (mdwt.read_exr(tmp_path / "py.exr").tobytes()
            == mdwt.read_exr(tmp_path / "cli.exr").tobytes())
    cli("render", BRAIN_NII, "--width", 24, "--spp", 1, "-o", tmp_path / "cli.png", "--quiet")
    mdwt.save(img, tmp_path / "py.png")
    assert (tmp_path / "py.png").read_bytes() == (tmp_path / "cli.png").read_bytes()
