"""Object motion blur: Cycles' shutter convention (frames, centred on the frame by default),
transforms sampled with RenderEngine.frame_set, compared with Cycles in the same run."""
import bpy
import numpy as np
import pytest

from helpers import msb, render_combined, two_sample_block_test


def moving_scene(scene, position='CENTER', shutter=1.0, blur=True, size=48):
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'
    p = scene.vxpg
    p.max_bounces = p.diffuse_bounces = p.glossy_bounces = 2
    p.use_guiding = False
    msb.camera((0, -5, 1), (0, 0, 1), lens=40)
    msb.light("Area", 'AREA', (0, -2, 4), energy=400.0, size=2.0)
    msb.quad("Floor", (-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0), msb.material("F", color=(0.5, 0.5, 0.5)))
    box = msb.box("Mover", (-0.3, -0.3, 0.5), (0.3, 0.3, 1.1), msb.material("B", color=(0.9, 0.2, 0.1)))
    # Moves 1.2 units along x per frame, spinning a quarter turn (rotation interpolation matters)
    # (keys at frames 0 and 2, rendered at frame 1: in motion on both sides of the frame)
    box.location = (-1.2, 0, 0)
    box.rotation_euler = (0, 0, -0.5)
    box.keyframe_insert("location", frame=0)
    box.keyframe_insert("rotation_euler", frame=0)
    box.location = (1.2, 0, 0)
    box.rotation_euler = (0, 0, 0.5)
    box.keyframe_insert("location", frame=2)
    box.keyframe_insert("rotation_euler", frame=2)
    _linear_keys(box)
    scene.frame_set(1)
    scene.render.use_motion_blur = blur
    scene.render.motion_blur_shutter = shutter
    scene.render.motion_blur_position = position
    return box


def _linear_keys(ob):
    """Linear keyframes on Blender 4.5 (action.fcurves) and 5.x (layered actions)."""
    act = ob.animation_data.action
    curves = []
    if hasattr(act, "fcurves"):
        curves = list(act.fcurves)
    for layer in getattr(act, "layers", []):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", []):
                curves += list(bag.fcurves)
    for fc in curves:
        for kp in fc.keyframe_points:
            kp.interpolation = 'LINEAR'


def renders(position, seeds=4, spp=16):
    out = {"VXPG": [], "CYCLES": []}
    for engine in out:
        for s in range(seeds):
            bpy.ops.wm.read_homefile(use_empty=True)
            scene = bpy.context.scene
            moving_scene(scene, position)
            out[engine].append(render_combined(scene, engine, samples=spp, seed=s + 1))
    return out


@pytest.mark.parametrize("position", ["CENTER", "START"])
def test_motion_blur_matches_cycles(position):
    out = renders(position)
    v = np.mean([x.reshape(-1, 3).mean(0) for x in out["VXPG"]], axis=0)
    c = np.mean([x.reshape(-1, 3).mean(0) for x in out["CYCLES"]], axis=0)
    assert np.all(np.abs(v / c - 1) < 0.02), f"VXPG mean {v} vs Cycles {c}"
    t, crit, m = two_sample_block_test(out["VXPG"], out["CYCLES"], b=8, alpha=0.01)
    assert (t > crit).sum() == 0, f"{(t > crit).sum()} of {t.size} blocks differ, worst t {t.max():.1f}"


def test_motion_blur_smears_and_shutter_position_shifts(empty_scene):
    def red_profile(**kw):
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        moving_scene(scene, **kw)
        img = render_combined(scene, samples=16, seed=1)
        red = img[..., 0] - img[..., 2]  # the red box against the grey floor
        return red[18:30].mean(axis=0)   # rows through the box, per column
    sharp = red_profile(blur=False)
    centre = red_profile(position='CENTER')
    start = red_profile(position='START')
    cols = np.arange(sharp.size)
    centroid = lambda p: float((cols * np.maximum(p, 0)).sum() / np.maximum(p, 0).sum())  # noqa: E731
    spread = lambda p: float(np.sqrt((np.maximum(p, 0) * (cols - centroid(p)) ** 2).sum() / np.maximum(p, 0).sum()))  # noqa: E731
    # 0.6 m box moving 1.2 m over the shutter: the smear doubles the profile's standard deviation
    assert spread(centre) > 1.5 * spread(sharp), (spread(sharp), spread(centre))
    assert abs(centroid(centre) - centroid(sharp)) < 1.5  # centred shutter: blur around the frame
    assert centroid(start) > centroid(centre) + 2        # START: the box moves on (+x) after the frame
