"""Adaptive sampling (native/cpp/adaptive_sampling.cpp): converged pixels stop receiving samples,
noisy ones keep them, threshold 0 is the plain render, the image agrees with the plain render
(its small bias bounded, with power checks), and it works with guiding and the time limit."""
import functools
import time

import numpy as np
import pytest

import helpers
import vxpg_core

W, H = 64, 36


@functools.lru_cache(maxsize=None)
def cornell():
    return helpers.exported_sample("cornell_box", W, H, bounces=4)


def render(seed=0, spp=256, threads=2, **settings):
    scn, base = cornell()
    r = vxpg_core.Renderer(scn, dict(base, seed=seed, **settings), threads)
    st = r.render(spp, 0.0, threads, None)
    p = r.passes()
    return r, st, np.asarray(p["Combined"])[..., :3].astype(np.float64), np.asarray(p["Sample Count"])[..., 0]


def test_threshold_zero_is_the_plain_render():
    _, _, plain, n0 = render(spp=24)
    r, _, adaptive, n1 = render(spp=24, use_adaptive_sampling=True, adaptive_threshold=0.0)
    np.testing.assert_array_equal(plain, adaptive)
    np.testing.assert_array_equal(n0, n1)
    assert r.adaptive_min_samples == 0 and not r.converged


def test_automatic_and_explicit_minimum_samples():
    r, _, _, n = render(spp=8, use_adaptive_sampling=True, adaptive_threshold=0.01)
    assert r.adaptive_min_samples == 64  # Cycles' automatic value at 0.01
    r, _, _, n = render(spp=48, use_adaptive_sampling=True, adaptive_threshold=0.5, adaptive_min_samples=24)
    assert r.adaptive_min_samples == 24
    assert n.min() >= 24 and n.max() <= 48


def test_converged_pixels_get_fewer_samples_than_noisy_ones():
    # Per-pixel noise from plain renders (relative to sqrt of the mean, as the error estimate).
    plain = np.stack([render(seed=s, spp=16)[2] for s in range(6)])
    mean = plain.mean(0).sum(-1)
    noise = plain.sum(-1).std(0, ddof=1) / np.sqrt(np.maximum(mean, 1e-6))
    r, st, _, n = render(seed=50, spp=512, use_adaptive_sampling=True, adaptive_threshold=0.02)
    m = r.adaptive_min_samples
    assert n.min() == m and n.max() == 512
    black = mean == 0  # outside the box: nothing to converge to, so the minimum
    interior = black.copy()
    interior[1:-1, 1:-1] = black[:-2, 1:-1] & black[2:, 1:-1] & black[1:-1, :-2] & black[1:-1, 2:]
    interior[[0, -1], :] = interior[:, [0, -1]] = False
    assert interior.sum() > 20 and (n[interior] == m).all()
    lit = mean > 0
    lo, hi = np.quantile(noise[lit], [0.25, 0.75])
    quiet, loud = n[lit & (noise <= lo)].mean(), n[lit & (noise >= hi)].mean()
    assert loud > 1.5 * quiet, (quiet, loud)
    # Skipped pixels are skipped work: far fewer paths than 512 passes of every pixel.
    assert n.sum() < 0.8 * 512 * W * H


def test_render_stops_when_every_pixel_converged():
    r, st, img, n = render(spp=4096, use_adaptive_sampling=True, adaptive_threshold=0.3)
    assert r.converged and st["samples_done"] < 4096
    assert n.max() == st["samples_done"]
    again = r.render(4096, 0.0, 2, None)  # nothing left to do: returns at once
    assert again["samples_done"] == 0 and r.converged


def test_time_limit_still_stops_an_adaptive_render():
    scn, base = cornell()
    r = vxpg_core.Renderer(scn, dict(base, use_adaptive_sampling=True, adaptive_threshold=0.0001), 2)
    t = time.perf_counter()
    st = r.render(1 << 20, 0.5, 2, None)
    assert time.perf_counter() - t < 5 and 0 < st["samples_done"] < 1 << 20 and not r.converged


def adaptive_set(seeds, **extra):
    return [render(seed=s, spp=192, use_adaptive_sampling=True, adaptive_threshold=0.03, **extra)[2]
            for s in seeds]


@pytest.mark.native_statistics
@pytest.mark.parametrize("guiding", [False, True])
def test_adaptive_image_agrees_with_the_plain_render(guiding):
    """8x8 block z-tests against plain renders of other seeds, and the image mean within 0.5 %.
    The stopping rule reads each pixel's own samples (as Cycles'), so a pixel whose first samples
    missed rare bright paths can stop early and low: measured -0.16 % (z -2.4) without guiding,
    -0.12 % (z -2.0) with it, at threshold 0.03. Power: the blocks must see a 2 % change and the
    mean's standard error must be small enough for 0.5 % to show (z > 3.3)."""
    extra = dict(guiding=True) if guiding else {}
    ada = adaptive_set(range(12), **extra)
    plain = [render(seed=s, spp=192, **extra)[2] for s in range(100, 112)]
    t, crit, _ = helpers.two_sample_block_test(ada, plain, b=8, alpha=0.01)
    assert (t > crit).sum() == 0, f"{(t > crit).sum()} of {t.size} blocks differ, worst t {t.max():.1f}"
    t2, crit2, _ = helpers.two_sample_block_test([1.02 * x for x in ada], plain, b=8, alpha=0.01)
    assert (t2 > crit2).sum() > 0, "the block test could not see a 2 % change"
    ma, mp = [np.array([x.mean() for x in runs]) for runs in (ada, plain)]
    se = np.sqrt(ma.var(ddof=1) / len(ma) + mp.var(ddof=1) / len(mp))
    rel = ma.mean() / mp.mean() - 1
    assert abs(rel) < 0.005, f"image mean differs by {100 * rel:.2f} %"
    assert 0.005 * mp.mean() / se > 3.3, "too few seeds to bound the bias at 0.5 %"


def test_guiding_still_learns_with_adaptive_sampling():
    r, st, img, n = render(spp=160, guiding=True, guiding_adaptive=False, use_adaptive_sampling=True,
                           adaptive_threshold=0.05)
    g = r.guide_stats()
    assert g["rebuilds"] >= 3 and g["injections_per_pass"][-1] > 0
    assert n.min() < n.max() and np.isfinite(img).all()
