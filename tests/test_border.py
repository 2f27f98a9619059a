"""Render region (Ctrl-B) with and without Crop to Render Region: the result has Cycles' size and
placement, and its pixels are the full render's pixels (same random numbers per frame pixel)."""
import numpy as np
import pytest

import helpers
import vxpg_core
from addon import final_render

W, H = 70, 50
BORDER = (0.13, 0.7, 0.2, 0.9)  # 0.7 * 70 is 49 in float32 but 48.99.. in double


def _scene(border=BORDER, crop=False):
    scene = helpers.open_sample("cornell_box")
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = W, H, 100
    r.use_border = border is not None
    r.use_crop_to_border = crop
    if border is not None:
        r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = border
    scene.view_layers[0].use_pass_z = True
    scene.vxpg.use_guiding = False
    return scene


def _render(scene, engine):
    scene.vxpg.samples, scene.vxpg.seed = 4, 1
    if engine == 'CYCLES':
        helpers.vxpg_render.configure_cycles(scene)
    else:
        scene.render.engine = 'VXPG'
    ch = helpers.render_to_exr(scene)
    return helpers.layer_pass(ch, "Combined", chans="RGBA"), ch["ViewLayer.Depth.Z"]


@pytest.mark.parametrize("crop", [False, True])
def test_result_layout_matches_cycles(crop):
    cyc, _ = _render(_scene(crop=crop), 'CYCLES')
    ours, _ = _render(_scene(crop=crop), 'VXPG')
    assert ours.shape == cyc.shape == ((35, 40, 4) if crop else (H, W, 4))
    # Same rendered rectangle: where Cycles wrote pixels (alpha > 0 inside the box), so did we.
    np.testing.assert_array_equal(ours[..., 3] > 0, cyc[..., 3] > 0)


def test_region_pixels_are_the_full_render_pixels():
    full, full_z = _render(_scene(border=None), 'VXPG')
    part, part_z = _render(_scene(crop=True), 'VXPG')
    x0, y0, w, h = final_render.border_window(_scene(), W, H)
    assert (x0, y0, w, h) == (9, 10, 40, 35)
    # The same paths: only the float rounding of the film position differs (window offset added
    # to the jittered position), so agreement to float precision, not bit for bit.
    np.testing.assert_allclose(part, full[y0:y0 + h, x0:x0 + w], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(part_z, full_z[y0:y0 + h, x0:x0 + w], rtol=1e-5)
    uncropped, _ = _render(_scene(crop=False), 'VXPG')
    np.testing.assert_array_equal(uncropped[y0:y0 + h, x0:x0 + w], part)
    outside = np.ones((H, W), bool)
    outside[y0:y0 + h, x0:x0 + w] = False
    assert not uncropped[outside].any()  # Blender leaves the rest of the frame empty


def test_whole_frame_border_is_a_plain_render_and_empty_border_is_an_error():
    assert final_render.border_window(_scene(border=(0, 1, 0, 1)), W, H) is None
    with pytest.raises(RuntimeError, match="render region is empty"):
        final_render.border_window(_scene(border=(0.5, 0.505, 0.2, 0.9)), W, H)


def test_native_window_is_checked():
    scn, base = helpers.exported_sample("cornell_box", 32, 32)
    vxpg_core.Renderer(scn, base, 1, (4, 4, 8, 8))
    for bad in [(30, 0, 8, 8), (0, 0, 0, 8), (-1, 0, 4, 4)]:
        with pytest.raises(ValueError, match="not inside the 32x32 frame"):
            vxpg_core.Renderer(scn, base, 1, bad)
