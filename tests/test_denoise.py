"""Denoising with Open Image Denoise (addon/denoise.py): final renders, the Noisy Image pass,
the CLI, and the fallback when the library is missing or broken."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import helpers
from addon import denoise, final_render

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture
def fresh_library(monkeypatch):
    """Forget the loaded library so that VXPG_OIDN_LIBRARY set by the test takes effect."""
    monkeypatch.setattr(denoise, "_loaded", None)
    yield monkeypatch


def _cornell(width=96, height=96, samples=16, seed=3, **props):
    scene = helpers.open_sample("cornell_box")
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
    p = scene.vxpg
    p.use_guiding = False
    p.filter_type = 'BOX'
    p.filter_width = 1.0
    p.samples, p.seed = samples, seed
    for k, v in props.items():
        setattr(p, k, v)
    scene.render.engine = 'VXPG'
    return scene


def _render(scene):
    del final_render.LAST_STATS[:]
    ch = helpers.render_to_exr(scene)
    return ch, final_render.LAST_STATS[-1]


def _rel_mse(img, ref):
    return float(np.mean((img - ref) ** 2 / (ref ** 2 + 1e-2)))


def test_denoised_combined_beats_noisy_and_noisy_pass_is_the_raw_render():
    scene = _cornell(samples=16)
    raw, _ = _render(scene)
    raw_rgba = helpers.layer_pass(raw, "Combined", chans="RGBA")
    assert not any(".Noisy Image." in k for k in raw)  # the pass exists only with denoising on
    scene.vxpg.use_denoising = True
    ch, st = _render(scene)
    noisy = helpers.layer_pass(ch, "Noisy Image", chans="RGBA")
    den = helpers.layer_pass(ch, "Combined", chans="RGBA")
    np.testing.assert_array_equal(noisy, raw_rgba)  # same seed: the raw render, bit for bit
    assert np.isfinite(den).all()
    np.testing.assert_array_equal(den[..., 3], raw_rgba[..., 3])  # alpha is not denoised
    assert st["denoise_seconds"] is not None and st["denoise_seconds"] > 0
    assert not [w for w in st["warnings"] if "Denois" in w]

    ref_scene = _cornell(samples=1024, seed=11)
    ref = helpers.layer_pass(_render(ref_scene)[0], "Combined")
    e_noisy, e_den = _rel_mse(noisy[..., :3], ref), _rel_mse(den[..., :3], ref)
    # Measured: 16 spp noisy 0.023, denoised 0.0021 (against a 1024-spp reference, its noise included).
    assert e_den < 0.25 * e_noisy, (e_noisy, e_den)


@pytest.mark.parametrize("inputs,prefilter", [("RGB", "NONE"), ("RGB_ALBEDO", "FAST"),
                                              ("RGB_ALBEDO_NORMAL", "ACCURATE"), ("RGB_ALBEDO_NORMAL", "NONE")])
def test_every_input_and_prefilter_setting_denoises(inputs, prefilter):
    scene = _cornell(width=48, height=48, samples=4, use_denoising=True, denoising_input_passes=inputs,
                     denoising_prefilter=prefilter)
    ch, st = _render(scene)
    den = helpers.layer_pass(ch, "Combined")
    noisy = helpers.layer_pass(ch, "Noisy Image")
    assert np.isfinite(den).all() and st["denoise_seconds"] is not None
    # A denoiser smooths: neighbouring pixels differ much less than in the noisy image.
    rough = lambda a: float(np.mean(np.abs(np.diff(a, axis=1))))  # noqa: E731
    assert rough(den) < 0.5 * rough(noisy)


def test_inputs_change_the_result():
    """The albedo and normal guides are really passed: each choice gives a different image."""
    imgs = {}
    for inputs in ("RGB", "RGB_ALBEDO", "RGB_ALBEDO_NORMAL"):
        scene = _cornell(width=48, height=48, samples=4, use_denoising=True, denoising_input_passes=inputs)
        imgs[inputs] = helpers.layer_pass(_render(scene)[0], "Combined")
    assert not np.array_equal(imgs["RGB"], imgs["RGB_ALBEDO"])
    assert not np.array_equal(imgs["RGB_ALBEDO"], imgs["RGB_ALBEDO_NORMAL"])


@pytest.mark.parametrize("library", ["/nonexistent/libOpenImageDenoise.so.2", "libm.so.6"])
def test_missing_or_wrong_library_warns_and_keeps_the_noisy_image(fresh_library, library):
    fresh_library.setenv(denoise.ENV_LIBRARY, library)
    scene = _cornell(width=32, height=32, samples=2, use_denoising=True)
    ch, st = _render(scene)
    np.testing.assert_array_equal(helpers.layer_pass(ch, "Combined", chans="RGBA"),
                                  helpers.layer_pass(ch, "Noisy Image", chans="RGBA"))
    assert st["denoise_seconds"] is None
    msgs = [w for w in st["warnings"] if w.startswith("Denoising skipped")]
    assert msgs and library in msgs[0], st["warnings"]


def test_denoise_function_checks_its_inputs():
    img = np.full((32, 32, 4), 0.5, np.float32)
    with pytest.raises(denoise.DenoiseError, match="shape"):
        denoise.denoise(img, albedo=np.zeros((4, 4, 3), np.float32))
    out = denoise.denoise(img)
    assert out.shape == img.shape and out.dtype == np.float32
    np.testing.assert_allclose(out[..., 3], 0.5)  # alpha copied
    assert abs(float(out[..., :3].mean()) - 0.5) < 0.01  # a flat image stays flat (OIDN: max 0.03 off)
    assert float(np.abs(out[..., :3] - 0.5).max()) < 0.06
    bad = img.copy()
    bad[3, 3, 0] = np.nan
    assert np.isfinite(denoise.denoise(bad)).all()


def test_cli_denoise_flag(tmp_path):
    out = tmp_path / "c.exr"
    cmd = [sys.executable, os.path.join(REPO, "tools", "vxpg_render.py"),
           os.path.join(REPO, "sample_blends", "cornell_box.blend"), "--out", str(out), "--samples", "2",
           "--resolution", "32", "32", "--no-png", "--denoise"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    line = json.loads(res.stdout.strip().splitlines()[-1])
    assert line["denoise_seconds"] > 0
    ch = helpers.read_exr(str(out))
    assert "ViewLayer.Noisy Image.R" in ch and "ViewLayer.Combined.R" in ch
