"""Whole-pipeline behaviour: determinism, animation (with and without persistent data), render
visibility, the command-line renderer and large instance counts."""
import glob
import json
import os
import subprocess
import sys

import bpy
import numpy as np
import pytest

from addon import final_render
from helpers import (ROOT, SAMPLE_BLENDS, layer_pass, msb, open_sample, read_exr, render_combined, render_to_exr,
                     vxpg_render)

CLI = os.path.join(ROOT, "tools", "vxpg_render.py")
VENV313_PY = os.path.join(ROOT, "build", "venv313", "bin", "python")
# The CLI interpreter the README documents: Blender 5.3's venv (falls back to this interpreter if it is missing).
CLI_PY = VENV313_PY if os.path.exists(VENV313_PY) else sys.executable



def tiny(scene, size=32):
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    return scene


def cornell(size=32, max_bounces=3):
    scene = tiny(open_sample("cornell_box"), size)
    scene.vxpg.max_bounces = max_bounces
    scene.vxpg.threads = 0
    return scene


def cli_env(tmp_path):
    env = dict(os.environ)
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "blender_user")
    return env


def run_cli(args, tmp_path, python=CLI_PY, timeout=120):
    return subprocess.run([python, CLI, *args], capture_output=True, text=True, timeout=timeout,
                          cwd=ROOT, env=cli_env(tmp_path))


def last_json_line(stdout):
    lines = [ln for ln in stdout.strip().splitlines() if ln.strip()]
    assert lines, "the CLI printed nothing on stdout"
    return json.loads(lines[-1])


# --- determinism ---------------------------------------------------------------------------------

def test_same_seed_is_deterministic_across_thread_counts():
    scene = cornell()
    scene.vxpg.threads = 1
    a = render_combined(scene, samples=4, seed=3)
    scene.vxpg.threads = 2
    b = render_combined(scene, samples=4, seed=3)
    scene.vxpg.threads = 0
    c = render_combined(scene, samples=4, seed=3)
    assert np.isfinite(a).all() and a.mean() > 1e-3
    np.testing.assert_array_equal(a, b, err_msg="threads=1 vs threads=2 differ with the same seed")
    np.testing.assert_array_equal(a, c, err_msg="threads=1 vs threads=0 (all cores) differ with the same seed")
    d = render_combined(scene, samples=4, seed=4)
    assert np.abs(a - d).max() > 1e-3, "a different seed gave the same image"


def test_animated_seed_changes_noise_per_frame():
    scene = cornell(size=24)
    scene.vxpg.use_animated_seed = True
    scene.frame_set(1)
    a = render_combined(scene, samples=2, seed=0)
    scene.frame_set(2)
    b = render_combined(scene, samples=2, seed=0)
    scene.vxpg.use_animated_seed = False
    c = render_combined(scene, samples=2, seed=0)
    scene.frame_set(1)
    d = render_combined(scene, samples=2, seed=0)
    assert np.abs(a - b).max() > 1e-3, "animated seed: frames 1 and 2 have identical noise"
    np.testing.assert_array_equal(c, d, err_msg="static seed: a static scene changed between frames")


# --- animation -----------------------------------------------------------------------------------

def animated_scene():
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = tiny(bpy.context.scene, 32)
    scene.render.engine = 'VXPG'
    scene.vxpg.samples = 2
    scene.vxpg.max_bounces = 2
    white = msb.material("White")
    red = msb.material("Red", color=(0.8, 0.1, 0.1))
    msb.quad("Floor", (-6, -6, 0), (6, -6, 0), (6, 6, 0), (-6, 6, 0), white)
    mover = msb.box("Mover", (-0.5, -0.5, 0), (0.5, 0.5, 1), red)
    mover.location = (-1.5, 0, 0)
    mover.keyframe_insert("location", frame=1)
    mover.location = (1.5, 0, 0)
    mover.keyframe_insert("location", frame=2)
    msb.camera((0, -7, 3), (0, 0, 0.5))
    msb.light("Lamp", 'POINT', (0, -3, 4), energy=500.0)
    scene.frame_start, scene.frame_end = 1, 2
    return scene


@pytest.mark.parametrize("persistent", [False, True])
def test_animation_frames_differ(tmp_path, persistent):
    scene = animated_scene()
    scene.render.use_persistent_data = persistent
    vxpg_render.set_exr(scene)
    scene.render.use_file_extension = True
    scene.render.filepath = str(tmp_path / "anim_####")
    del final_render.LAST_STATS[:]
    bpy.ops.render.render(animation=True)
    files = sorted(glob.glob(str(tmp_path / "anim_*.exr")))
    assert [os.path.basename(f) for f in files] == ["anim_0001.exr", "anim_0002.exr"], files
    assert len(final_render.LAST_STATS) == 2
    f1, f2 = (layer_pass(read_exr(f), "Combined") for f in files)
    assert np.isfinite(f1).all() and np.isfinite(f2).all()
    diff = np.abs(f1 - f2).max(axis=-1)
    assert (diff > 0.05).mean() > 0.02, "the keyframed box did not move between frames 1 and 2"
    # Rendering frame 2 on its own gives the same picture as frame 2 of the animation
    # (no state leaks from frame 1, persistent data or not).
    scene.frame_set(2)
    alone = layer_pass(render_to_exr(scene, str(tmp_path / "alone.exr")), "Combined")
    np.testing.assert_array_equal(alone, f2)


def test_cli_frames_range(tmp_path):
    animated_scene()
    blend = str(tmp_path / "anim.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    r = run_cli([blend, "--out", str(tmp_path / "a.exr"), "--frames", "1-2", "--no-png"], tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    info = last_json_line(r.stdout)
    assert [f["frame"] for f in info["frames"]] == [1, 2], info
    e1, e2 = (str(tmp_path / f"a_{n:04d}.exr") for n in (1, 2))
    assert os.path.isfile(e1) and os.path.isfile(e2)
    c1, c2 = (layer_pass(read_exr(p), "Combined") for p in (e1, e2))
    assert np.abs(c1 - c2).max() > 0.05, "CLI frames 1 and 2 are identical"


# --- visibility ----------------------------------------------------------------------------------

def test_hidden_objects_do_not_render(empty_scene):
    scene = tiny(empty_scene, 32)
    scene.vxpg.samples = 2
    scene.vxpg.max_bounces = 2
    vl = scene.view_layers[0]
    vl.use_pass_object_index = True
    floor = msb.quad("Floor", (-6, -6, 0), (6, -6, 0), (6, 6, 0), (-6, 6, 0), msb.material("White"))
    floor.pass_index = 1
    msb.camera((0, -7, 3), (0, 0, 0.5))
    msb.light("Lamp", 'POINT', (0, -3, 4), energy=300.0)
    ref = render_to_exr(scene)
    del final_render.LAST_STATS[:]

    # a bright emitter right in front of the camera, hidden from render
    glow = msb.box("Glow", (-1, -1, 0), (1, 1, 2), msb.material("Glow", "principled", color=(1, 1, 1),
                                                                 **{"Emission Color": (1, 1, 1, 1),
                                                                    "Emission Strength": 50.0}))
    glow.pass_index = 9
    glow.hide_render = True
    # a second one inside a collection excluded from rendering
    coll = bpy.data.collections.new("HiddenColl")
    scene.collection.children.link(coll)
    coll.hide_render = True
    other = msb.box("InColl", (-3, -1, 0), (-2, 1, 2), msb.material("Red", color=(1, 0, 0)))
    scene.collection.objects.unlink(other)
    coll.objects.link(other)
    other.pass_index = 8
    # and a hidden light
    hidden_lamp = msb.light("HiddenLamp", 'POINT', (0, -2, 1), energy=5000.0)
    hidden_lamp.hide_render = True

    out = render_to_exr(scene)
    st = final_render.LAST_STATS[-1]
    assert st["lights"] == 1, st
    assert st["triangles"] == 2, f"hidden geometry was exported: {st}"
    idx = out["ViewLayer.Object Index.X"]
    assert not np.isin(idx, [8, 9]).any(), "a hidden object shows in the Object Index pass"
    np.testing.assert_array_equal(layer_pass(out, "Combined"), layer_pass(ref, "Combined"),
                                  err_msg="hidden objects changed the image")

    # sanity: the same objects do show up once visible (the test can fail)
    glow.hide_render = False
    shown = render_to_exr(scene)
    assert np.isin(shown["ViewLayer.Object Index.X"], [9]).any()
    assert layer_pass(shown, "Combined").max() > layer_pass(ref, "Combined").max()


# --- command-line renderer -----------------------------------------------------------------------

def test_cli_cornell_box(tmp_path):
    out = tmp_path / "c.exr"
    r = run_cli([os.path.join(SAMPLE_BLENDS, "cornell_box.blend"), "--out", str(out), "--samples", "2",
                 "--resolution", "32", "32", "--set", "max_bounces=2"], tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    info = last_json_line(r.stdout)
    assert info["spp"] == 2, info
    assert info["resolution"] == [32, 32], info
    assert info["cpu_seconds"] > 0 and info["wall_seconds"] > 0, info
    assert info["engine"] == "VXPG"
    assert out.is_file(), "EXR not written"
    assert (tmp_path / "c.png").is_file(), "PNG preview not written"
    ch = read_exr(str(out))
    comb = layer_pass(ch, "Combined")
    assert comb.shape == (32, 32, 3) and np.isfinite(comb).all() and comb.mean() > 1e-3


def test_cli_unknown_setting(tmp_path):
    r = run_cli([os.path.join(SAMPLE_BLENDS, "cornell_box.blend"), "--out", str(tmp_path / "x.exr"),
                 "--samples", "1", "--resolution", "8", "8", "--set", "no_such_setting=1"], tmp_path)
    assert r.returncode != 0
    assert "no_such_setting" in r.stderr and "unknown setting" in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "x.exr").exists()


def test_cli_exits_under_this_blender(tmp_path):
    """The CLI run by *this* interpreter (Blender 5.3 or 4.5) must exit after printing its JSON."""
    out = tmp_path / "e.exr"
    try:
        r = run_cli([os.path.join(SAMPLE_BLENDS, "cornell_box.blend"), "--out", str(out), "--samples", "1",
                     "--resolution", "8", "8", "--no-png"], tmp_path, python=sys.executable, timeout=25)
    except subprocess.TimeoutExpired as e:
        printed = (e.stdout or b"").decode(errors="replace") if isinstance(e.stdout, bytes) else (e.stdout or "")
        pytest.fail(f"tools/vxpg_render.py under Blender {bpy.app.version_string} rendered "
                    f"(EXR written: {out.is_file()}, stdout tail: {printed.strip()[-200:]!r}) but did not exit "
                    "within 25 s: Blender 4.5's bpy deadlocks at exit while the add-on is registered; the CLI "
                    "must call addon.unregister() before returning")
    assert r.returncode == 0, r.stderr[-2000:]
    assert last_json_line(r.stdout)["spp"] == 1


def _cli_cornell(tmp_path, out, *extra, blend=None):
    return run_cli([blend or os.path.join(SAMPLE_BLENDS, "cornell_box.blend"), "--out", str(out), "--samples", "1",
                    "--resolution", "8", "8", *extra], tmp_path)


def test_cli_refuses_to_overwrite_its_input(tmp_path):
    """Found broken: `--out scene.blend` replaced the user's scene with an EXR and exited 0."""
    import hashlib
    import shutil
    blend = tmp_path / "scene.blend"
    shutil.copy(os.path.join(SAMPLE_BLENDS, "cornell_box.blend"), blend)
    digest = hashlib.sha256(blend.read_bytes()).hexdigest()
    for out in (blend, tmp_path / "scene.exr"):  # the input itself; and an EXR whose preview is fine
        r = _cli_cornell(tmp_path, out, "--force", blend=str(blend))
        if out == blend:
            assert r.returncode != 0 and "must name an .exr file" in r.stderr, r.stderr[-2000:]
    assert hashlib.sha256(blend.read_bytes()).hexdigest() == digest, "the input .blend was modified"
    link = tmp_path / "alias.exr"  # an .exr name that is the input file through a symlink
    os.symlink(blend, link)
    r = _cli_cornell(tmp_path, link, "--force", blend=str(blend))
    assert r.returncode != 0 and "refusing to overwrite the input file" in r.stderr, r.stderr[-2000:]
    assert hashlib.sha256(blend.read_bytes()).hexdigest() == digest


def test_cli_never_overwrites_the_exr_with_its_preview(tmp_path):
    """Found broken: `--out x.png` wrote the EXR to x.png, then the PNG preview over it."""
    r = _cli_cornell(tmp_path, tmp_path / "x.png")
    assert r.returncode != 0 and "must name an .exr file" in r.stderr and not (tmp_path / "x.png").exists()
    r = _cli_cornell(tmp_path, tmp_path / "x.exr")
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "x.exr").read_bytes()[:4] == b"\x76\x2f\x31\x01"  # OpenEXR magic
    assert (tmp_path / "x.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_existing_outputs_need_force(tmp_path):
    out = tmp_path / "o.exr"
    out.write_bytes(b"precious")
    r = _cli_cornell(tmp_path, out)
    assert r.returncode != 0 and "exists; use --force" in r.stderr
    assert out.read_bytes() == b"precious"
    r = _cli_cornell(tmp_path, out, "--force")
    assert r.returncode == 0 and out.read_bytes()[:4] == b"\x76\x2f\x31\x01"


def test_cli_ctrl_c_cancels_with_a_nonzero_exit_and_keeps_the_partial_frame(tmp_path):
    """Found broken: Ctrl-C ended the render and the CLI exited 0 as if the frame were complete."""
    import signal
    import time
    out = tmp_path / "c.exr"
    cmd = [CLI_PY, CLI, os.path.join(SAMPLE_BLENDS, "cornell_box.blend"), "--out", str(out), "--samples", "100000",
           "--resolution", "64", "64", "--frames", "1-3", "--no-png"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env=cli_env(tmp_path))
    time.sleep(8)  # Blender loaded and rendering frame 1
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, (proc.returncode, stderr[-2000:])
    info = last_json_line(stdout)
    assert info["cancelled"] is True and len(info["frames"]) == 1 and info["frames"][0]["cancelled"]
    assert 0 < info["spp"] < 100000
    assert (tmp_path / "c_0001.exr").is_file() and not (tmp_path / "c_0002.exr").exists()


# --- instancing ----------------------------------------------------------------------------------

def test_instances_blend_exports_all_instances():
    scene = tiny(open_sample("instances"), 16)
    scene.vxpg.samples = 1
    scene.vxpg.max_bounces = 1
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)
    st = final_render.LAST_STATS[-1]
    assert st["instances"] >= 10201, st   # 101 x 101 grid (+ the ground)
    assert st["instances"] <= 10202, st
    assert st["meshes"] <= 4, f"instances were not shared as one prototype: {st}"
    assert st["triangles"] >= 10201 * 80, st  # Blender ico sphere, subdivisions=2: 80 triangles
    assert np.isfinite(layer_pass(ch, "Combined")).all()
