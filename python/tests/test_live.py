"""The live Renderer: progressive passes, changes in place, the GIL released while
rendering, Ctrl-C and abort()."""

import os
import signal
import threading
import time

import numpy as np
import pytest

import mdwt
from conftest import BRAIN_NII
from test_render import blob


def test_passes_accumulate_and_changes_restart():
    r = mdwt.Renderer([blob()], width=32, height=24, spp=4, seed=1)
    assert (r.width, r.height, r.spp, r.samples_done, r.method) == (32, 24, 4, 0, "1dda")
    assert r.render_pass(1) is True and r.samples_done == 1
    r.render_pass(2)
    assert r.samples_done == 3
    full = r.render()
    assert r.samples_done == 4 and full.shape == (24, 32, 4)
    # Any split into passes gives the same picture.
    assert np.array_equal(full, mdwt.render([blob()], width=32, height=24, spp=4, seed=1))
    assert r.stats["spp"] == 4 and r.stats["density_samples"] > 0
    # One macrocell size per instance: chosen (no `macrocell=`), or as given.
    assert r.stats["macrocell_sizes"][0] in (2, 4, 8, 16, 32)
    given = mdwt.Renderer([blob()], width=8, height=8, spp=1, macrocell=6)
    assert given.stats["macrocell_sizes"] == [6]
    eye, target, up, fovy = r.camera
    r.set_camera((eye[0] + 5, eye[1], eye[2]), target, up, fovy)
    assert r.samples_done == 0
    moved = r.render()
    assert not np.array_equal(moved, full)
    r.resize(16, 8)
    assert r.image().shape == (8, 16, 4) and r.samples_done == 0
    r.set_method("ndda")
    assert r.method == "ndda"
    with pytest.raises(mdwt.InputError, match="method"):
        r.set_method("nope")
    with pytest.raises(mdwt.RenderError, match="camera"):
        r.set_camera((0, 0, 0), (0, 0, 0), (0, 1, 0), 30)


def test_live_changes_give_what_a_fresh_render_gives():
    a = blob()
    kwargs = dict(width=24, spp=3, seed=7)
    r = mdwt.Renderer([a], **kwargs)
    r.render()
    tf = {"domain": [0, 100], "color": [[0, 0, 1, 0], [1, 1, 1, 1]], "opacity": [[0, 0], [1, 1]]}
    r.set_transfer_function(0, tf)
    assert r.transfer_functions()[0]["color"] == tf["color"]
    assert np.array_equal(r.render(), mdwt.render([a], tfs=[tf], **kwargs))
    r.set_transfer_functions(["magma"])
    assert np.array_equal(r.render(), mdwt.render([a], tfs=["magma"], **kwargs))
    r.set_lights([((0, 0, -1), 3.0)])
    assert np.array_equal(r.render(), mdwt.render([a], tfs=["magma"], lights=[((0, 0, -1), 3.0)],
                                                  **kwargs))
    r.set_shadows(False)
    r.set_ambient(0.5)
    r.set_background((0.2, 0.2, 0.2))
    r.set_exposure(1.0)
    r.set_gradient_shading(True)
    r.set_shadow_estimator("ratio")
    assert np.array_equal(
        r.render(),
        mdwt.render([a], tfs=["magma"], lights=[((0, 0, -1), 3.0)], shadows=False, ambient=0.5,
                    background=(0.2, 0.2, 0.2), exposure=1.0, gradient_shading=True,
                    shadow_estimator="ratio", **kwargs))
    r.set_lights([])
    r.reset()
    assert r.samples_done == 0
    with pytest.raises(mdwt.RenderError, match="no channel 3"):
        r.set_transfer_function(3, "viridis")
    with pytest.raises(mdwt.RenderError, match="no instance 2"):
        r.set_transfer_function(0, "viridis", instance=2)


def test_the_gil_is_released_while_rendering():
    r = mdwt.Renderer(BRAIN_NII, width=256, spp=10_000, threads=1)
    ticks = 0
    # Enough samples to take a good fraction of a second on a fast, idle machine.
    worker = threading.Thread(target=r.render_pass, args=(32,))
    start = time.monotonic()
    worker.start()
    # Pure-Python work on this thread: it only runs while the render thread has let go
    # of the GIL.
    while worker.is_alive():
        ticks += 1
    elapsed = time.monotonic() - start
    worker.join()
    assert r.samples_done == 32
    assert elapsed > 0.05, "the render was too short to tell"
    # Holding the GIL would leave this thread one switch interval (5 ms) in every few;
    # released, it spins the whole time.
    assert ticks > 20_000 * elapsed, (ticks, elapsed)


def test_other_threads_read_the_picture_between_passes():
    # render() takes passes of about 0.1 s: enough samples for several on any machine,
    # each of which must let a waiting reader in (the renderer's lock is not fair).
    spp = 400
    r = mdwt.Renderer(BRAIN_NII, width=128, spp=spp, threads=1)
    seen = []
    worker = threading.Thread(target=r.render)
    worker.start()
    while worker.is_alive():
        seen.append(r.samples_done)
        time.sleep(0.01)
    worker.join()
    assert r.samples_done == spp
    assert len({s for s in seen if 0 < s < spp}) >= 2, seen


def test_ctrl_c_interrupts_a_long_render_quickly():
    r = mdwt.Renderer(BRAIN_NII, width=256, spp=1_000_000, threads=1)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        r.render()
    waited = time.monotonic() - start
    timer.join()
    assert waited < 5, f"the interrupt took {waited:.1f} s to land"
    done = r.samples_done
    assert done < 1_000_000
    # The renderer is still usable, with the work done so far kept.
    assert r.render_pass(1)
    assert r.samples_done == done + 1


def test_abort_from_another_thread_stops_the_pass():
    r = mdwt.Renderer(BRAIN_NII, width=256, spp=16, threads=1)
    timer = threading.Timer(0.2, r.abort)
    start = time.monotonic()
    timer.start()
    complete = r.render_pass(100_000)
    timer.join()
    assert complete is False and time.monotonic() - start < 10
    # The accumulation is consistent: the next pass completes.
    assert r.render_pass(1) is True
