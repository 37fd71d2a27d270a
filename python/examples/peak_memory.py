"""Peak memory of rendering a 512^3 uint8 array (128 MiB) from Python: borrowed, the
array is not copied.

    python python/examples/peak_memory.py [N]

Each case runs in a fresh interpreter and reports its peak resident set size
(``ru_maxrss``): numpy and mdwt alone, the array alone, the array rendered (borrowed),
and the array rendered with ``copy=True`` (the control: a copy shows).
"""

import subprocess
import sys
import textwrap

CASE = textwrap.dedent("""
    import resource, sys
    import numpy as np
    import mdwt
    n, case = int(sys.argv[1]), sys.argv[2]
    if case == "nothing":
        a = np.ones((8, 8, 8), np.uint8)
    else:
        # A sphere of 200 in a box of 1, made a slice at a time (no temporary of the
        # array's size): every page of the array is written.
        y, x = np.ogrid[:n, :n]
        c = (n - 1) / 2
        a = np.ones((n, n, n), np.uint8)
        for k in range(n):
            a[k][(x - c) ** 2 + (y - c) ** 2 + (k - c) ** 2 < (n / 3) ** 2] = 200
    if case != "array":
        r = mdwt.Renderer([a], width=128, spp=4, copy=(case == "copy"))
        r.render()
        assert r.channels[0]["borrowed"] == (case != "copy")
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
""")

MIB = 1024 * 1024


def peak(n: int, case: str) -> int:
    out = subprocess.run([sys.executable, "-c", CASE, str(n), case], check=True,
                         capture_output=True, text=True).stdout
    return int(out.split()[-1])


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 512
    size = n ** 3
    cases = {
        "numpy + mdwt, an 8^3 array rendered": "nothing",
        f"the {n}^3 uint8 array alone": "array",
        f"the {n}^3 array rendered (borrowed)": "borrow",
        f"the {n}^3 array rendered with copy=True": "copy",
    }
    peaks = {label: peak(n, case) for label, case in cases.items()}
    base = peaks[f"the {n}^3 uint8 array alone"]
    print(f"array: {n}^3 uint8 = {size / MIB:.1f} MiB; peak RSS per process:")
    for label, p in peaks.items():
        print(f"  {label:45s} {p / MIB:8.1f} MiB  ({(p - base) / MIB:+7.1f} MiB vs the array alone)")


if __name__ == "__main__":
    main()
