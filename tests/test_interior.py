"""The showcase scene (sample_blends/interior.blend: HDRI sky through a window, image-textured
Principled floor with a roughness map, node-graph walls, glass, metal, an alpha leaf card, depth
of field on the glass ball) renders like Cycles: image mean within 1.5 % and 8x8 block test."""
import numpy as np

from helpers import open_sample, render_combined, two_sample_block_test


def test_interior_matches_cycles():
    imgs = {"VXPG": [], "CYCLES": []}
    for engine in imgs:
        for s in range(4):
            scene = open_sample("interior")
            scene.render.resolution_x, scene.render.resolution_y = 96, 54
            imgs[engine].append(render_combined(scene, engine, samples=32, seed=s + 1))
    v = np.mean([x.reshape(-1, 3).mean(0) for x in imgs["VXPG"]], axis=0)
    c = np.mean([x.reshape(-1, 3).mean(0) for x in imgs["CYCLES"]], axis=0)
    assert np.all(np.abs(v / c - 1) < 0.015), f"VXPG mean {v} vs Cycles {c}"
    t, crit, m = two_sample_block_test(imgs["VXPG"], imgs["CYCLES"], b=8, alpha=0.01)
    assert (t > crit).sum() == 0, f"{(t > crit).sum()} of {t.size} blocks differ, worst t {t.max():.1f}"


def test_guiding_stays_unbiased_with_textures_alpha_hdri_and_dof():
    """Guided vs unguided VXPG on the showcase scene (same samples budget, independent seeds)."""
    imgs = {True: [], False: []}
    for guided in imgs:
        for s in range(4):
            scene = open_sample("interior")
            scene.render.resolution_x, scene.render.resolution_y = 96, 54
            scene.vxpg.use_guiding = guided
            scene.vxpg.guiding_second_bounce = guided  # exercise both guided vertices
            imgs[guided].append(render_combined(scene, samples=32, seed=100 + s))
    g = np.array([x.mean() for x in imgs[True]])
    u = np.array([x.mean() for x in imgs[False]])
    se = np.sqrt(g.var(ddof=1) / g.size + u.var(ddof=1) / u.size)
    assert abs(g.mean() - u.mean()) < 4 * se + 1e-4, (g.mean(), u.mean(), se)
    t, crit, m = two_sample_block_test(imgs[True], imgs[False], b=8, alpha=0.01)
    assert (t > crit).sum() == 0, f"{(t > crit).sum()} of {t.size} blocks differ, worst t {t.max():.1f}"
