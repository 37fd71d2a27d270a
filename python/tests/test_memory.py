"""Arrays are borrowed, not copied: the peak memory of a process that renders an array
grows by far less than the array (and by at least the array with copy=True)."""

import subprocess
import sys
import textwrap

import numpy as np

import mdwt

PROBE = textwrap.dedent("""
    import resource, sys
    import numpy as np, mdwt
    n, copy = int(sys.argv[1]), sys.argv[2] == "copy"
    a = np.zeros((n, n, n), np.uint8)
    a[n // 4 : 3 * n // 4, n // 4 : 3 * n // 4, n // 4 : 3 * n // 4] = 200   # every page touched below
    a += 1

    def peak_kib():
        # Linux: VmHWM, reset below so that a transient peak before the renderer (the
        # interpreter's start, numpy's) cannot hide the copy; elsewhere ru_maxrss.
        try:
            with open("/proc/self/status") as f:
                return next(int(l.split()[1]) for l in f if l.startswith("VmHWM:"))
        except (OSError, StopIteration):
            return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")   # resets the peak to the current resident size
    except OSError:
        pass
    before = peak_kib()
    r = mdwt.Renderer([a], width=32, spp=1, copy=copy, threads=1)
    r.render()
    after = peak_kib()
    print((after - before) * 1024, a.nbytes, r.channels[0]["borrowed"])
""")


def peak_growth(n, copy):
    done = subprocess.run([sys.executable, "-c", PROBE, str(n), "copy" if copy else "borrow"],
                          capture_output=True, text=True, timeout=300, check=True)
    growth, size, borrowed = done.stdout.split()
    return int(growth), int(size), borrowed == "True"


def test_a_borrowed_array_is_not_copied():
    growth, size, borrowed = peak_growth(320, copy=False)   # 31 MiB of uint8
    assert borrowed
    assert growth < size / 4, f"peak grew by {growth} bytes for a {size}-byte array"
    copied_growth, _, borrowed = peak_growth(320, copy=True)
    assert not borrowed
    assert copied_growth > size * 0.9, "the control (copy=True) must show the copy"


def test_the_voxels_read_are_the_arrays_own():
    a = np.zeros((6, 6, 6), np.float32)
    a[2:4, 2:4, 2:4] = 50
    r = mdwt.Renderer([a], width=16, spp=1)
    assert r.channels[0]["address"] == a.ctypes.data
    # The renderer keeps the memory alive after the caller lets go of the array.
    del a
    assert r.render()[..., 3].max() > 0
