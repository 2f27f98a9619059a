"""Agreement with Cycles on the diffuse-only Cornell box at equal bounce settings, rendered in
the same test run: per-channel image mean within 1 %, 8x8-block means within a Welch t-test
bound (Bonferroni-corrected), and matching Depth / Normal passes."""
import numpy as np
import pytest

from helpers import layer_pass, open_sample, render_combined, render_to_exr, two_sample_block_test, vxpg_render

RES = 96
SEEDS = range(6)
SPP = 32


def cornell():
    scene = open_sample("cornell_box")
    scene.render.resolution_x = scene.render.resolution_y = RES
    scene.render.resolution_percentage = 100
    p = scene.vxpg
    p.max_bounces = p.diffuse_bounces = p.glossy_bounces = 8
    return scene


@pytest.fixture(scope="module")
def renders():
    out = {}
    for engine in ("VXPG", "CYCLES"):
        imgs = []
        for s in SEEDS:
            scene = cornell()
            imgs.append(render_combined(scene, engine, samples=SPP, seed=s + 1))
        out[engine] = imgs
    return out


def test_image_mean_matches_cycles(renders):
    v = np.mean([x.reshape(-1, 3).mean(0) for x in renders["VXPG"]], axis=0)
    c = np.mean([x.reshape(-1, 3).mean(0) for x in renders["CYCLES"]], axis=0)
    assert np.all(np.abs(v / c - 1) < 0.01), f"VXPG mean {v} vs Cycles {c}"


def test_block_means_match_cycles(renders):
    t, crit, m = two_sample_block_test(renders["VXPG"], renders["CYCLES"], b=8, alpha=0.01)
    bad = np.argwhere(t > crit)
    assert len(bad) == 0, f"{len(bad)} of {t.size} block channels differ; worst t {t.max():.2f}"


def test_depth_and_normal_passes_match_cycles():
    chans = {}
    for engine in ("VXPG", "CYCLES"):
        scene = cornell()
        vl = scene.view_layers[0]
        vl.use_pass_z = vl.use_pass_normal = True
        scene.vxpg.samples = 4
        if engine == "CYCLES":
            vxpg_render.configure_cycles(scene)
        else:
            scene.render.engine = 'VXPG'
        chans[engine] = render_to_exr(scene)
    dv, dc = chans["VXPG"]["ViewLayer.Depth.Z"], chans["CYCLES"]["ViewLayer.Depth.Z"]
    close = np.abs(dv - dc) <= 1e-3 * np.maximum(1, np.abs(dc))
    assert close.mean() > 0.98, f"only {close.mean():.3f} of depth pixels agree"
    nv = layer_pass(chans["VXPG"], "Normal", chans="XYZ")
    nc = layer_pass(chans["CYCLES"], "Normal", chans="XYZ")
    # interior pixels (away from silhouettes, where both average different sub-pixel hits)
    ok = np.linalg.norm(nv - nc, axis=-1) < 0.05
    assert ok.mean() > 0.9, f"only {ok.mean():.3f} of normal pixels agree"
