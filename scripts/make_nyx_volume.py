#!/usr/bin/env python3
"""Write a synthetic NYX-size volume for timing: 4 channels of 512^3 float32 (2 GiB).

The paper's NYX cosmology data is 4 channels of 512^3; this stands in for it. Each
channel is a sum of Gaussian blobs times a "sine web" (thin sheets and filaments
where a sum of three sines is near zero, like a cosmic web), with its own blobs,
frequencies and phases, normalised to [0, 1]. Deterministic (fixed seed), needs only
numpy, and writes slab by slab so it never holds more than one channel's slab.

Writes DIR/<name>_NxNxN_float32.raw for the channels density, temperature, vx and
metals, one transfer function per channel and DIR/volume.json, so that

    python3 scripts/make_nyx_volume.py /work/data/nyx
    mdwt render /work/data/nyx --width 1024 --height 1024 --spp 4 --light -0.4,-1,-0.3,2

renders it. --n 128 gives a small version with the same look.
"""
import argparse
import json
import os

import numpy as np

CHANNELS = [
    # name, web frequency (periods per box), web sharpness, blob seed, TF threshold, scale
    ("density", 5.0, 6.0, 11, 0.25, 0.2),
    ("temperature", 3.0, 3.0, 12, 0.35, 0.1),
    ("vx", 7.0, 8.0, 13, 0.30, 0.15),
    ("metals", 4.0, 10.0, 14, 0.20, 0.25),
]
COLORS = [
    [[0.0, 0.9, 0.5, 0.2], [1.0, 1.0, 0.9, 0.6]],
    [[0.0, 0.2, 0.4, 0.9], [1.0, 0.6, 0.8, 1.0]],
    [[0.0, 0.3, 0.8, 0.3], [1.0, 0.8, 1.0, 0.7]],
    [[0.0, 0.8, 0.2, 0.6], [1.0, 1.0, 0.6, 0.9]],
]


def blobs(seed, count=12):
    rng = np.random.default_rng(seed)
    c = rng.uniform(0.15, 0.85, size=(count, 3))
    s = rng.uniform(0.06, 0.18, size=count)
    w = rng.uniform(0.4, 1.0, size=count)
    return c, s, w


def slab(n, z0, z1, freq, sharp, seed):
    """Channel values on slices [z0, z1), shape (z1 - z0, n, n), unnormalised."""
    c = (np.arange(n, dtype=np.float32) + 0.5) / n
    zc = c[z0:z1]
    z, y, x = np.meshgrid(zc, c, c, indexing="ij")
    f = np.zeros(z.shape, dtype=np.float32)
    for (cx, cy, cz), s, w in zip(*blobs(seed)):
        r2 = (x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2
        f += np.float32(w) * np.exp(-r2 / np.float32(2 * s * s))
    rng = np.random.default_rng(seed + 100)
    ph = rng.uniform(0, 2 * np.pi, size=3).astype(np.float32)
    k = np.float32(2 * np.pi * freq)
    web = np.abs(np.sin(k * x + ph[0]) + np.sin(k * y + ph[1]) + np.sin(k * z + ph[2])) / 3
    web = (1.0 - web) ** np.float32(sharp)
    return f * web


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out", help="output directory (outside the repository)")
    ap.add_argument("--n", type=int, default=512)
    ap.add_argument("--slab", type=int, default=32, help="slices per write")
    a = ap.parse_args()
    n = a.n
    os.makedirs(a.out, exist_ok=True)
    entries = []
    for (name, freq, sharp, seed, thr, scale), color in zip(CHANNELS, COLORS):
        path = os.path.join(a.out, f"{name}_{n}x{n}x{n}_float32.raw")
        # Two passes: the maximum first, so the file holds values in [0, 1].
        peak = 0.0
        for z0 in range(0, n, a.slab):
            peak = max(peak, float(slab(n, z0, min(n, z0 + a.slab), freq, sharp, seed).max()))
        with open(path, "wb") as out:
            for z0 in range(0, n, a.slab):
                v = slab(n, z0, min(n, z0 + a.slab), freq, sharp, seed) / np.float32(peak)
                v.astype("<f4").tofile(out)
        tf = {
            "name": name,
            "domain": [0, 1],
            # per world unit; the box is n units wide: scaled so that the look does
            # not depend on n
            "opacity_scale": scale * 512 / n,
            "color": color,
            "opacity": [[0.0, 0.0], [thr, 0.0], [1.0, 1.0]],
        }
        with open(os.path.join(a.out, f"{name}.json"), "w") as f:
            json.dump(tf, f, indent=1)
        entries.append({"uri": os.path.basename(path), "transfer_function": f"{name}.json"})
        print(f"wrote {path} (peak {peak:.4f})")
    with open(os.path.join(a.out, "volume.json"), "w") as f:
        json.dump({"spacing": [1, 1, 1], "channels": entries}, f, indent=1)


if __name__ == "__main__":
    main()
