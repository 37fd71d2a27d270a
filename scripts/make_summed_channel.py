#!/usr/bin/env python3
"""One channel holding the summed extinction of a multi-channel volume directory.

    make_summed_channel.py VOLUME_DIR OUT_DIR

Reads VOLUME_DIR/volume.json (float32 raw channels named <name>_<X>x<Y>x<Z>_float32.raw,
native JSON transfer functions) and writes OUT_DIR/volume.json with one channel whose
voxels are sum_n opacity_scale_n * alpha_n(f_n) (SPEC section 2, unit distance 1) and
whose TF maps that sum back to itself: a linear opacity ramp over [0, S] with opacity
scale S, S the sum of the channels' opacity scales.

It is the benchmark partner of the 4-channel volume in scripts/bench_baseline.sh: the
same medium as one density. It is not exactly the same medium: mdwt interpolates each
channel's values and then applies its TF, while here the TFs are applied at the voxels
and their sum is interpolated. Its majorants are tighter (a cell's maximum of the sum,
not the sum of the channels' maxima), which is what one density instead of several
saves. Needs numpy; works slab by slab (a few hundred MiB of memory).
"""
import json
import os
import re
import sys

import numpy as np


def finite_range(data):
    """The finite min and max of a channel, slab by slab (SPEC section 2's default domain)."""
    lo, hi = np.inf, -np.inf
    for z in range(data.shape[0]):
        v = data[z][np.isfinite(data[z])]
        if v.size:
            lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
    return (lo, hi) if lo <= hi else (0.0, 1.0)


def alpha(tf, domain, f):
    """opacity_scale * alpha(f) as SPEC section 2 defines it; 0 where f is not finite."""
    d0, d1 = domain
    if d1 > d0:
        x = np.clip((f - d0) / (d1 - d0), 0.0, 1.0)
    else:
        # A constant channel's default domain: f <= d0 maps to 0, anything above to 1.
        x = (f > d0).astype(np.float64)
    pts = np.asarray(tf["opacity"], dtype=np.float64)
    a = tf.get("opacity_scale", 1.0) * np.interp(np.nan_to_num(x), pts[:, 0], pts[:, 1])
    return np.where(np.isfinite(f), a, 0.0)


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: make_summed_channel.py VOLUME_DIR OUT_DIR")
    src, out = sys.argv[1:]
    manifest = json.load(open(os.path.join(src, "volume.json")))
    channels = []
    for c in manifest["channels"]:
        m = re.search(r"_(\d+)x(\d+)x(\d+)_float32\.raw$", c["uri"])
        if not m:
            sys.exit(f"error: {c['uri']}: not a float32 raw file named with its dimensions")
        dims = tuple(int(v) for v in m.groups())
        tf = json.load(open(os.path.join(src, c["transfer_function"])))
        data = np.memmap(os.path.join(src, c["uri"]), dtype="<f4", mode="r")
        data = data.reshape(dims[::-1])
        domain = tf["domain"] if "domain" in tf else finite_range(data)
        channels.append((dims, tf, domain, data))
    dims = channels[0][0]
    if any(d != dims for d, _, _, _ in channels):
        sys.exit("error: the channels' dimensions differ")
    total_scale = sum(tf.get("opacity_scale", 1.0) for _, tf, _, _ in channels)
    os.makedirs(out, exist_ok=True)
    name = f"sum_{dims[0]}x{dims[1]}x{dims[2]}_float32.raw"
    with open(os.path.join(out, name), "wb") as f:
        for z in range(dims[2]):
            s = sum(alpha(tf, dom, data[z].astype(np.float64)) for _, tf, dom, data in channels)
            f.write(s.astype("<f4").tobytes())
    tf = {
        "name": "summed extinction",
        "domain": [0.0, total_scale or 1.0],
        "opacity_scale": total_scale,
        "color": channels[0][1]["color"],
        "opacity": [[0.0, 0.0], [1.0, 1.0]],
    }
    json.dump(tf, open(os.path.join(out, "sum.json"), "w"), indent=1)
    volume = {
        "spacing": manifest.get("spacing", [1, 1, 1]),
        "channels": [{"uri": name, "transfer_function": "sum.json"}],
    }
    json.dump(volume, open(os.path.join(out, "volume.json"), "w"), indent=1)


if __name__ == "__main__":
    main()
