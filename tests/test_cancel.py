"""Esc during the long phases that are not sample passes: the BVH build, the guide's set-up and
the world bake stop within 1 s (each measured against the same phase left to run, so the test
can fail), raise Cancelled, and leave nothing behind (the scene rebuilds, temp dirs go)."""
import glob
import os
import sys
import tempfile
import threading
import time

import bpy
import numpy as np
import pytest

import vxpg_core
from addon import final_render
from addon.export import ExportReport, world, world_bake
from helpers import exported_sample, sky_scene


def cancel_after(flag, seconds):
    t = threading.Timer(seconds, flag.set)
    t.start()
    return t


def timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def soup(n, seed=0):
    """A mesh of n random triangles in the unit cube: slow to build a BVH for."""
    rng = np.random.default_rng(seed)
    c = rng.random((n, 1, 3), dtype=np.float32)
    P = (c + 0.02 * rng.standard_normal((n, 3, 3)).astype(np.float32)).reshape(-1, 3)
    return np.ascontiguousarray(P), np.arange(3 * n, dtype=np.uint32).reshape(n, 3)


def soup_scene(n):
    scn = vxpg_core.Scene()
    mid = scn.add_mesh(*soup(n))
    scn.add_instance(mid, np.eye(4, dtype=np.float32), [0])
    return scn


def bake_dirs():
    return set(glob.glob(os.path.join(tempfile.gettempdir(), "vxpg_world_bake_*")))


def test_esc_stops_the_bvh_build_within_a_second():
    n = 4_000_000
    full = timed(lambda: soup_scene(n).commit())
    assert full > 1.5, f"the uncancelled build took only {full:.2f} s: the test could not see a late stop"
    scn = soup_scene(n)
    flag = vxpg_core.CancelFlag()
    cancel_after(flag, 0.2)
    t0 = time.perf_counter()
    with pytest.raises(vxpg_core.Cancelled, match="building the BVH"):
        scn.commit(cancel=flag)
    assert time.perf_counter() - t0 < 0.2 + 1.0
    scn.commit()  # nothing half-built is kept: the next commit builds it all again
    assert scn.num_triangles == n and scn.embree_bytes > n * 32


def test_esc_stops_the_guide_set_up_within_a_second():
    scn, settings = exported_sample("door_ajar", 3840, 2160, use_guiding=True)
    full = timed(lambda: vxpg_core.Renderer(scn, settings, 0))
    assert full > 1.5, f"the guide's set-up took only {full:.2f} s"
    flag = vxpg_core.CancelFlag()
    cancel_after(flag, 0.2)
    t0 = time.perf_counter()
    with pytest.raises(vxpg_core.Cancelled, match="preparing the guide"):
        vxpg_core.Renderer(scn, settings, 0, cancel=flag)
    assert time.perf_counter() - t0 < 0.2 + 1.0


@pytest.fixture
def sky(empty_scene, monkeypatch):
    monkeypatch.setattr(world_bake, "_CACHE", {})
    sky_scene(empty_scene, "sky")
    empty_scene.world.node_tree.nodes["Sky Texture"].sun_elevation = 0.3 + 0.4 * np.random.random()
    return empty_scene


def child(monkeypatch, code):
    """The bake process replaced by this Python code."""
    monkeypatch.setattr(world_bake, "_interpreter", lambda: [sys.executable, "-c", code, "--"])


@pytest.mark.parametrize("case", ["fails", "times_out", "missing", "writes_nothing"])
def test_world_bake_failures_fall_back_with_a_warning(sky, monkeypatch, case):
    if case == "fails":
        child(monkeypatch, "import sys; print('boom'); sys.exit(3)")
    elif case == "times_out":
        child(monkeypatch, "import time; time.sleep(60)")
        monkeypatch.setattr(world_bake, "BAKE_TIMEOUT", 0.5)
    elif case == "missing":
        monkeypatch.setattr(world_bake, "_interpreter", lambda: ["/nonexistent/blender", "--"])
    else:
        child(monkeypatch, "pass")
    before = bake_dirs()
    report, scn = ExportReport(), vxpg_core.Scene()
    t0 = time.perf_counter()
    world.export_world(scn, sky, report, bake=True)
    assert time.perf_counter() - t0 < 10
    expect = {"fails": "failed (3): boom", "times_out": "took over 0.5 s", "missing": "No such file",
              "writes_nothing": "wrote no image"}[case]
    assert any("baking" in w and "failed" in w and expect in w for w in report.warnings), report.warnings
    assert bake_dirs() == before, "the bake's temp dir was left behind"


def test_esc_stops_the_world_bake_and_the_render(sky, monkeypatch):
    """Through the add-on: Esc (request_cancel) while the bake process runs ends the render as
    cancelled within 1 s, kills the process and removes its temp dir."""
    child(monkeypatch, "import time; time.sleep(60)")
    sky.vxpg.samples = 4
    before = bake_dirs()
    timer = threading.Timer(0.5, final_render.request_cancel)
    del final_render.LAST_STATS[:]
    t0 = time.perf_counter()
    timer.start()
    bpy.ops.render.render()
    took = time.perf_counter() - t0
    st = final_render.LAST_STATS[-1]
    assert st["cancelled"] and "baking the world" in st["cancelled_in"], st
    assert st["export_seconds"] is None and st["first_sample_seconds"] is None  # the keys the CLI reads
    assert took < 0.5 + 1.0, took
    assert bake_dirs() == before


def test_esc_during_a_guide_rebuild_stops_within_a_second():
    """The paper estimator rebuilds its superpixel tables before pass 2: 0.7 s at 3840x2160 here
    (the PATH estimator's region tables take 10 ms), more on a loaded machine. Esc (the render's
    CancelFlag, which the add-on's watcher sets for the whole render) 0.2 s into that pass stops
    the rebuild and the pass within 1 s; a pass takes seconds, so a late stop would show."""
    scn, settings = exported_sample("door_ajar", 3840, 2160, bounces=1, use_guiding=True, guiding_estimator='PAPER')
    flag = vxpg_core.CancelFlag()
    r = vxpg_core.Renderer(scn, settings, 0, cancel=flag)
    one_pass = timed(lambda: r.render(1, 0.0, 0, None))
    assert one_pass > 1.5, "a pass is too short for the test to see a late stop"
    cancel_after(flag, 0.2)
    t0 = time.perf_counter()
    st = r.render(2, 0.0, 0, None)
    took = time.perf_counter() - t0
    assert st["cancelled"] and r.samples_done == 1, (st, r.samples_done)
    assert took < 0.2 + 1.0, took
