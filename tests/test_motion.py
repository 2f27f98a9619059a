"""Object motion blur: Cycles' shutter convention (frames, centred on the frame by default),
transforms sampled with RenderEngine.frame_set, compared with Cycles in the same run."""
import bpy
import numpy as np
import pytest

from helpers import compare, engine_renders, moving_scene, render_combined


@pytest.mark.parametrize("position", ["CENTER", "START"])
def test_motion_blur_matches_cycles(position):
    v, c, t, crit, _ = compare(engine_renders(lambda scene: moving_scene(scene, position)))
    assert np.all(np.abs(v / c - 1) < 0.02), f"VXPG mean {v} vs Cycles {c}"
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
