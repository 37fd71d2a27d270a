"""A NIfTI brain loaded with nibabel and a synthetic 4-channel array, rendered side by
side with mdwt.

    pip install ./python nibabel
    python python/examples/brain.py [out.png]

In a notebook, the last line's `mdwt.show(...)` shows the picture inline instead.
The arrays are lent to the renderer without a copy: `Renderer.channels` says so.
"""

import pathlib
import sys

import nibabel
import numpy as np

import mdwt

REPO = pathlib.Path(__file__).resolve().parents[2]
out = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path("brain_and_synthetic.png")

# The T1 channel of the ICBM152 template (99 x 117 x 95 voxels of 2 mm, uint8).
# nibabel indexes its data [x, y, z] in Fortran order; its transpose is the [z, y, x]
# C-order view mdwt reads, without a copy.
nii = nibabel.load(REPO / "tests" / "data" / "formats" / "brain" / "t1.nii.gz")
t1 = np.asanyarray(nii.dataobj).T
spacing = tuple(float(s) for s in nii.header.get_zooms()[:3])
brain = mdwt.Renderer(
    [t1],
    spacing=spacing,
    tfs=[{"domain": [0, 243], "opacity_scale": 0.04,
          "color": [[0.0, 0.35, 0.45, 0.7], [0.6, 0.9, 0.8, 0.7], [1.0, 1.0, 0.95, 0.9]],
          "opacity": [[0.0, 0.0], [0.3, 0.0], [1.0, 1.0]]}],
    camera=((-260, 300, 230), (99, 117, 95), (0, 0, 1), 30),
    lights=[((1, -1, -1), 1.5)],
    width=320, height=320, spp=32, seed=1,
)
print(f"brain: {t1.shape} {t1.dtype}, borrowed: {brain.channels[0]['borrowed']}")
brain_img = brain.render()

# Four overlapping fields on one 96^3 grid, indexed [channel, z, y, x]: a shell, a
# torus, a slab with a gradient and a cloud of blobs, each with its own colour map.
n = 96
z, y, x = np.meshgrid(*[np.linspace(-1, 1, n, dtype=np.float32)] * 3, indexing="ij")
r = np.sqrt(x * x + y * y + z * z)
rng = np.random.default_rng(3)
centres = rng.uniform(-0.6, 0.6, (12, 3)).astype(np.float32)
blobs = sum(np.exp(-((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2) / 0.01) for cx, cy, cz in centres)


def ramp(low, high, opacity_scale):
    """A transfer function in the native JSON form: colour from `low` to `high`, opacity
    rising from a fifth of the channel's range."""
    return {"opacity_scale": opacity_scale,
            "color": [[0.0, *low], [1.0, *high]],
            "opacity": [[0.0, 0.0], [0.2, 0.0], [1.0, 1.0]]}


fields = np.stack([
    np.exp(-((r - 0.8) ** 2) / 0.004),                                     # shell
    np.exp(-((np.sqrt(x * x + y * y) - 0.5) ** 2 + z * z) / 0.01),         # torus
    np.where((np.abs(z) < 0.05) & (r < 0.9), (x + 1) / 2, 0),              # slab
    blobs,                                                                 # cloud
]).astype(np.float32)
synthetic = mdwt.Renderer(
    fields,
    tfs=[ramp((0.3, 0.5, 1.0), (0.8, 0.9, 1.0), 0.12),
         ramp((0.9, 0.3, 0.1), (1.0, 0.8, 0.3), 1.0),
         ramp((0.1, 0.3, 0.2), (0.6, 1.0, 0.5), 0.4),
         ramp((0.8, 0.2, 0.8), (1.0, 0.7, 1.0), 1.0)],
    camera=((150, -110, 170), (48, 48, 48), (0, 0, 1), 35),
    unit_distance=4,
    width=320, height=320, spp=32, seed=1,
)
print(f"synthetic: {fields.shape} {fields.dtype}, borrowed: "
      f"{[c['borrowed'] for c in synthetic.channels]}")
synthetic_img = synthetic.render()

picture = mdwt.show(brain_img, synthetic_img)   # a notebook shows this inline
picture.save(str(out))
print(f"wrote {out} ({picture.shape[1]}x{picture.shape[0]})")
