#!/usr/bin/env python3
"""Reference numbers for mdwt's LDR-FLIP implementation (crates/bench/src/metrics.rs).

Writes a few deterministic 8-bit image pairs as PNG files, runs NVIDIA's
`flip-evaluator` package on them (LDR-FLIP, default viewing conditions: 0.7 m
from a 0.7 m wide, 3840 pixel wide monitor, about 67.02 pixels per degree) and
prints the mean FLIP error of each pair.

The Rust test `metrics::tests::matches_flip_evaluator` builds the same pairs
with the same integer formulas (no files needed) and compares its mean FLIP
with the numbers this script prints, so keep the two generators in sync.

Usage:
    pip install flip-evaluator numpy pillow
    python3 scripts/check_flip.py [--out DIR] [--maps]

Every generator uses only integer arithmetic or exactly rounded float
operations (+, -, *, /), so numpy and Rust produce bit-identical 8-bit images.
"""

import argparse
import os
import sys
import tempfile

import numpy as np
from PIL import Image

try:
    import flip_evaluator as flip
except ImportError:  # pragma: no cover - helpful message only
    sys.exit("flip-evaluator is not installed: pip install flip-evaluator numpy pillow")

# Image size: deliberately not square, so a transposed filter pass shows up.
W, H = 96, 64


def hash32(x):
    """Chris Wellons' `lowbias32` integer hash on uint32 arrays (wrapping)."""
    x = np.asarray(x, dtype=np.uint32)
    with np.errstate(over="ignore"):
        x = x ^ (x >> np.uint32(16))
        x = x * np.uint32(0x7FEB352D)
        x = x ^ (x >> np.uint32(15))
        x = x * np.uint32(0x846CA68B)
        x = x ^ (x >> np.uint32(16))
    return x


def quant(v):
    """[0, 1] float to 8 bits: clamp, scale by 255, round half up."""
    return np.floor(np.clip(v, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def grid():
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    return x, y


def gradient():
    x, y = grid()
    u = x / (W - 1)
    v = y / (H - 1)
    return quant(np.stack([u, v, 0.5 * (1.0 - u) + 0.25 * v], axis=-1))


def noise(seed, amplitude):
    """Per-pixel, per-channel integer noise in [-amplitude, amplitude]."""
    idx = np.arange(H * W * 3, dtype=np.uint32).reshape(H, W, 3)
    h = hash32(idx + np.uint32((seed * 0x9E3779B9) & 0xFFFFFFFF))
    return (h % np.uint32(2 * amplitude + 1)).astype(np.int32) - amplitude


def add_noise(img, seed, amplitude):
    return np.clip(img.astype(np.int32) + noise(seed, amplitude), 0, 255).astype(np.uint8)


def checkerboard(dx, dy):
    y, x = np.mgrid[0:H, 0:W]
    on = (((x + dx) // 8) + ((y + dy) // 8)) % 2 == 1
    a = np.array([230, 200, 60], dtype=np.uint8)
    b = np.array([30, 60, 160], dtype=np.uint8)
    return np.where(on[..., None], a, b).astype(np.uint8)


def blob():
    """A shaded sphere-like blob over a dark vertical gradient (polynomial shading)."""
    x, y = grid()
    cx, cy, r = 0.55 * W, 0.5 * H, 0.35 * H
    d2 = ((x - cx) ** 2 + (y - cy) ** 2) / (r * r)
    inside = np.clip(1.0 - d2, 0.0, 1.0)
    shade = inside * inside
    hx, hy = cx - 0.3 * r, cy - 0.35 * r
    s2 = ((x - hx) ** 2 + (y - hy) ** 2) / (0.3 * r * 0.3 * r)
    spec = np.clip(1.0 - s2, 0.0, 1.0)
    spec = spec * spec * spec
    t = y / (H - 1)
    bg = np.stack([0.05 + 0.05 * t, 0.07 + 0.08 * t, 0.15 + 0.2 * t], axis=-1)
    col = np.array([0.95, 0.55, 0.2])
    img = bg * (1.0 - inside[..., None]) + col * shade[..., None] + spec[..., None] * 0.6
    return quant(img)


def box_blur(img, radius):
    """Clamp-to-edge box blur in integers: (sum + n/2) // n with n = (2r+1)^2."""
    src = img.astype(np.int64)
    acc = np.zeros_like(src)
    for oy in range(-radius, radius + 1):
        ys = np.clip(np.arange(H) + oy, 0, H - 1)
        for ox in range(-radius, radius + 1):
            xs = np.clip(np.arange(W) + ox, 0, W - 1)
            acc += src[ys][:, xs]
    n = (2 * radius + 1) ** 2
    return ((acc + n // 2) // n).astype(np.uint8)


def tint(img):
    """A small colour shift: red up by 12 levels, blue down by 12 (clamped)."""
    out = img.astype(np.int32) + np.array([12, 0, -12], dtype=np.int32)
    return np.clip(out, 0, 255).astype(np.uint8)


def checksum(img):
    """FNV-1a (32 bit) over the RGB bytes, row-major; the Rust test checks the same."""
    h = 0x811C9DC5
    for b in img.astype(np.uint8).tobytes():
        h = ((h ^ b) * 0x01000193) & 0xFFFFFFFF
    return h


def pairs():
    g = gradient()
    bl = blob()
    return [
        ("gradient_noise", g, add_noise(g, 1, 20)),
        ("checker_shift", checkerboard(0, 0), checkerboard(2, 1)),
        ("blob_blur", bl, box_blur(bl, 2)),
        ("blob_noise", bl, add_noise(bl, 2, 40)),
        ("gradient_tint", g, tint(g)),
    ]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="directory for the PNG pairs (default: a temporary one)")
    ap.add_argument("--maps", action="store_true", help="also write grey FLIP error maps")
    args = ap.parse_args()
    out = args.out or tempfile.mkdtemp(prefix="mdwt_flip_")
    os.makedirs(out, exist_ok=True)

    version = "unknown"
    try:
        from importlib.metadata import version as pkg_version

        version = pkg_version("flip-evaluator")
    except Exception:
        pass
    print(f"flip-evaluator {version}; images in {out}")

    for name, ref, test in pairs():
        rp = os.path.join(out, f"{name}_ref.png")
        tp = os.path.join(out, f"{name}_test.png")
        Image.fromarray(ref, "RGB").save(rp)
        Image.fromarray(test, "RGB").save(tp)
        error_map, mean, params = flip.evaluate(rp, tp, "LDR", applyMagma=False)
        # Cross-check: the same evaluation from float arrays (v / 255).
        _, mean_arr, _ = flip.evaluate(
            ref.astype(np.float32) / 255.0, test.astype(np.float32) / 255.0, "LDR", applyMagma=False
        )
        assert abs(mean - mean_arr) < 1e-6, (mean, mean_arr)
        if args.maps:
            grey = quant(np.asarray(error_map)[..., 0].astype(np.float64))
            Image.fromarray(grey, "L").save(os.path.join(out, f"{name}_flip.png"))
        print(
            f"{name:16s} mean FLIP = {mean:.8f}  (ppd {params['ppd']:.4f})"
            f"  checksums ref 0x{checksum(ref):08x} test 0x{checksum(test):08x}"
        )


if __name__ == "__main__":
    main()
