"""Persistent Data in final renders (addon/persistent.py): frames after the first export only what
changed, and render the image a fresh export of that frame renders."""
import bpy
import numpy as np
import pytest

import helpers
from addon import final_render

W = H = 40


def _animated(persistent, what="transform", motion_blur=False):
    scene = helpers.open_sample("cornell_box")
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = W, H, 100
    r.use_persistent_data = persistent
    r.use_motion_blur = motion_blur
    p = scene.vxpg
    p.samples, p.seed, p.use_guiding = 8, 2, False
    p.filter_type, p.filter_width = 'BOX', 1.0
    scene.render.engine = 'VXPG'
    if what == "transform":
        ob = scene.objects["TallBox"]
        ob.location.z = 0.0
        ob.keyframe_insert("location", frame=1)
        ob.location.z = 0.2
        ob.keyframe_insert("location", frame=3)
    elif what == "material":
        mat = bpy.data.materials["Red"]
        node = next(n for n in mat.node_tree.nodes if n.bl_idname in ('ShaderNodeBsdfPrincipled', 'ShaderNodeBsdfDiffuse'))
        sock = node.inputs[0]
        sock.default_value = (0.6, 0.05, 0.05, 1.0)
        sock.keyframe_insert("default_value", frame=1)
        sock.default_value = (0.05, 0.05, 0.6, 1.0)
        sock.keyframe_insert("default_value", frame=3)
    elif what == "geometry":
        ob = scene.objects["ShortBox"]
        mod = ob.modifiers.new("Bend", 'SIMPLE_DEFORM')
        mod.deform_method, mod.deform_axis = 'TWIST', 'Z'
        mod.angle = 0.0
        mod.keyframe_insert("angle", frame=1)
        mod.angle = 0.8
        mod.keyframe_insert("angle", frame=3)
    return scene


def _render_frame(scene, frame):
    scene.frame_set(frame)
    del final_render.LAST_STATS[:]
    img = helpers.layer_pass(helpers.render_to_exr(scene), "Combined", chans="RGBA")
    return img, final_render.LAST_STATS[-1]


def _same_image(a, b):
    """Same paths through a dynamic (two-level) and a static BVH: equal up to float rounding of
    the instance transforms, which can rarely send a path elsewhere (a few pixels)."""
    close = np.isclose(a, b, rtol=1e-3, atol=1e-4).all(axis=-1)
    assert close.mean() > 0.99, f"{(~close).sum()} of {close.size} pixels differ"
    assert abs(a[..., :3].mean() / b[..., :3].mean() - 1) < 2e-3


@pytest.mark.parametrize("what,changed", [("transform", {"instance_rebuilds": 1}),
                                          ("material", {"materials": 1}),
                                          ("geometry", {"meshes": 1, "instance_rebuilds": 1})])
def test_later_frames_export_only_what_changed_and_match_a_fresh_render(what, changed):
    scene = _animated(True, what)
    _, st1 = _render_frame(scene, 1)
    assert st1["persistent"]["full"] and st1["persistent"]["exported"]["meshes"] == 7
    img2, st2 = _render_frame(scene, 2)
    assert not st2["persistent"]["full"]
    exported = st2["persistent"]["exported"]
    for key in ("meshes", "materials", "instance_rebuilds", "worlds", "full_syncs"):
        assert exported.get(key, 0) == changed.get(key, 0), (key, exported)
    fresh = _animated(False, what)
    ref2, st_ref = _render_frame(fresh, 2)
    assert "persistent" not in st_ref
    _same_image(img2, ref2)
    img1_again, _ = _render_frame(fresh, 1)
    assert not np.allclose(img1_again, ref2)  # the animation changes the image (the test can fail)


def test_unchanged_geometry_reuses_the_guide_geometry():
    scene = _animated(True, "material")
    scene.vxpg.use_guiding = True
    _render_frame(scene, 1)
    _, st2 = _render_frame(scene, 2)
    assert st2["persistent"]["guide_cache_hits"] >= 1
    scene2 = _animated(True, "transform")
    scene2.vxpg.use_guiding = True
    _render_frame(scene2, 1)
    _, st = _render_frame(scene2, 2)
    assert st["persistent"]["guide_cache_hits"] == 0  # moved geometry: the boxes are rebuilt


def test_motion_blur_with_persistent_data_matches_a_fresh_render():
    scene = _animated(True, "transform", motion_blur=True)
    _render_frame(scene, 1)
    img, st = _render_frame(scene, 2)
    assert not st["persistent"]["full"]
    ref, _ = _render_frame(_animated(False, "transform", motion_blur=True), 2)
    _same_image(img, ref)


def test_without_persistent_data_every_frame_is_a_fresh_export():
    scene = _animated(False)
    _, st1 = _render_frame(scene, 1)
    _, st2 = _render_frame(scene, 2)
    assert "persistent" not in st1 and "persistent" not in st2


def test_cli_frames_with_persistent_data(tmp_path):
    import json
    import os
    import subprocess
    import sys
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    cmd = [sys.executable, os.path.join(repo, "tools", "vxpg_render.py"), os.path.join(repo, "sample_blends", "door_ajar.blend"),
           "--out", str(tmp_path / "d.exr"), "--frames", "1-2", "--samples", "1", "--resolution", "32", "24", "--no-png",
           "--set", "render.use_persistent_data=1"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    frames = json.loads(res.stdout.strip().splitlines()[-1])["frames"]
    assert frames[0]["persistent"]["full"] and not frames[1]["persistent"]["full"]
    assert frames[1]["persistent"]["exported"].get("meshes", 0) == 0
    bad = subprocess.run(cmd[:-1] + ["render.no_such_setting=1", "--force"], capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode != 0 and "unknown setting 'no_such_setting'" in bad.stderr + bad.stdout
