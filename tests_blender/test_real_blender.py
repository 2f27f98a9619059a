"""A real Blender binary (Debian trixie's 4.3.2, Python 3.13, system Embree) with the extension
installed by the README's command: `blender -b` renders of every sample scene against the bpy
module's render of the same scene and seed, an animation range, and the Rendered viewport under
Xvfb (screenshot compared with a final render of the camera view, clean quit)."""
import glob
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT

PY = sys.executable  # build/venv313: bpy 5.3 module, for the reference renders
SAMPLES = {"door_ajar": None, "cornell_box": 16, "glossy_spheres": 16, "instances": 16, "studio": 16,
           "interior": 16}  # None: render the file exactly as saved (64 samples)
BAD_LOG = ("Traceback", "Error: Not freed memory", "leaked", "Segmentation fault", "Unable to", "VXPG: ")


def read_exr_rgb(path):
    """(H, W, 3) float32 of an EXR's colour: single-layer R/G/B or a multilayer Combined pass."""
    import OpenEXR
    with OpenEXR.File(path, separate_channels=True) as f:
        ch = {n: np.asarray(c.pixels, dtype=np.float32) for p in f.parts for n, c in p.channels.items()}
    for names in (("R", "G", "B"), tuple(f"ViewLayer.Combined.{c}" for c in "RGB")):
        if all(n in ch for n in names):
            return np.stack([ch[n] for n in names], axis=-1)
    raise AssertionError(f"no colour channels in {path}: {sorted(ch)}")


def bpy_module_render(name, out, samples, seed):
    cmd = [PY, os.path.join(ROOT, "tools", "vxpg_render.py"), os.path.join(ROOT, "sample_blends", name + ".blend"),
           "--out", out, "--seed", str(seed), "--no-png"] + (["--samples", str(samples)] if samples else [])
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"bpy module render of {name} failed:\n{r.stdout[-1500:]}\n{r.stderr[-1500:]}"
    return read_exr_rgb(out)


def block_means(img, b=8):
    h, w = (img.shape[0] // b) * b, (img.shape[1] // b) * b
    return img[:h, :w].reshape(h // b, b, w // b, b, -1).mean(axis=(1, 3))


def assert_clean_log(text, what):
    bad = [ln for ln in text.splitlines() if any(k in ln for k in BAD_LOG)]
    assert not bad, f"{what} printed errors:\n" + "\n".join(bad[:20]) + "\n---\n" + text[-3000:]


def blender_render(blender, name, samples, extra=(), tag=None):
    """blender -b sample_blends/NAME.blend [samples] -E VXPG -F OPEN_EXR -o /scratch/batch/TAG_#### EXTRA"""
    expr = [] if samples is None else ["--python-expr", f"import bpy; bpy.context.scene.vxpg.samples = {samples}"]
    out = f"/scratch/batch/{tag or name}_####"
    r = blender.run(["blender", "-b", f"/vxpg/sample_blends/{name}.blend", *expr, "-E", "VXPG", "-F", "OPEN_EXR",
                     "-o", out, *extra], timeout=600)
    assert r.returncode == 0, f"blender -b {name} failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    assert_clean_log(r.stdout + r.stderr, f"blender -b {name}.blend")
    return r


@pytest.mark.parametrize("name", list(SAMPLES))
def test_batch_render_matches_bpy_module(blender, name, tmp_path):
    """`blender -b FILE -E VXPG -F OPEN_EXR -o ... -f 1`: an EXR, finite, and its mean within noise of
    the bpy module's render of the same file and seed (the noise measured from a second seed)."""
    samples = SAMPLES[name]
    r = blender_render(blender, name, samples, ["-f", "1"])
    path = blender.host(f"/scratch/batch/{name}_0001.exr")
    assert os.path.isfile(path), f"no EXR written:\n{r.stdout[-1500:]}"
    img = read_exr_rgb(path)
    assert np.isfinite(img).all(), "non-finite pixels in the batch render"
    ref0 = bpy_module_render(name, str(tmp_path / "ref0.exr"), samples, seed=0)
    ref1 = bpy_module_render(name, str(tmp_path / "ref1.exr"), samples, seed=1)
    assert img.shape == ref0.shape, (img.shape, ref0.shape)
    # Standard error of an image-mean difference, from the block spread between two seeds.
    d_seed = block_means(ref0 - ref1).reshape(-1, 3)
    sigma = d_seed.std(axis=0) / np.sqrt(len(d_seed))
    diff = img.reshape(-1, 3).mean(0) - ref0.reshape(-1, 3).mean(0)
    mean = ref0.reshape(-1, 3).mean(0)
    assert mean.max() > 1e-3, f"the reference render is black: {mean}"
    print(f"\n{name}: mean diff {diff} / noise sigma {sigma}")
    assert np.all(np.abs(diff) <= 4 * sigma + 2e-3 * mean), (
        f"{name}: Blender binary mean {img.reshape(-1, 3).mean(0)} vs bpy module {mean} (diff {diff}, "
        f"noise sigma {sigma})")


def test_animation_range(blender):
    """`-s 1 -e 3 -a`: one EXR per frame, each finite and lit."""
    r = blender_render(blender, "cornell_box", 4,
                       ["--python-expr", "import bpy; bpy.context.scene.render.resolution_percentage = 25",
                        "-s", "1", "-e", "3", "-a"], tag="anim")
    files = sorted(glob.glob(blender.host("/scratch/batch/anim_*.exr")))
    names = [os.path.basename(f) for f in files]
    assert names == ["anim_0001.exr", "anim_0002.exr", "anim_0003.exr"], (names, r.stdout[-1500:])
    for f in files:
        img = read_exr_rgb(f)
        assert np.isfinite(img).all() and img.mean() > 1e-3, f


# 16: at 8 the block comparison with the final render is at its noise (mean |diff| 0.020 against
# 0.02 once guided passes got their own Sobol scrambles; 0.0125 at 16).
VIEWPORT_SAMPLES = 16


def srgb_display(linear):
    """Blender's Standard view transform on an 8-bit display: clip, sRGB OETF."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


@pytest.fixture(scope="module")
def viewport_session(blender):
    """door_ajar.blend in a Blender window under Xvfb: Rendered shading, a drag, then camera view
    until VIEWPORT_SAMPLES samples, screenshots, quit (tests_blender/gui_viewport.py)."""
    r = blender.run(["bash", "/vxpg/tests_blender/gui_session.sh", "77", "/scratch/gui", str(VIEWPORT_SAMPLES),
                     "1280x800"], timeout=480)
    with open(blender.host("/scratch/gui/blender.log"), errors="replace") as f:
        log = f.read()
    res_path = blender.host("/scratch/gui/result.json")
    assert os.path.isfile(res_path), f"the GUI session wrote no result (rc {r.returncode}):\n{log[-3000:]}"
    with open(res_path) as f:
        res = json.load(f)
    return r, log, res


def test_viewport_gui_session_runs_and_quits_cleanly(viewport_session):
    r, log, res = viewport_session
    assert res["ok"], res.get("error")
    assert r.returncode == 0, f"Blender exited with {r.returncode}:\n{log[-3000:]}"
    assert "Blender quit" in log, log[-2000:]
    assert_clean_log(log, "the Blender GUI session")


def test_viewport_navigation_shows_preview_passes(viewport_session):
    """While the view changes every 1/15 s, each change is answered by the navigation-resolution
    preview of the new view (1/4 of the region in each axis): typically within one drag step
    (median under 1/15 s), every one before the next-but-one step (2/15 s). On the 2-core CI
    machine llvmpipe's drawing competes with the render threads: one CI run measured 43-67 ms
    per step where the benchmark (bench/results/viewport_real_blender*.md) has a 17 ms median,
    so a hard 1/15 s bound on every single step failed by 0.6 ms once."""
    _, _, res = viewport_session
    assert res["ok"], res.get("error")
    drags = res["drag"]
    assert len(drags) == 12
    region = res["region"]
    for d in drags:
        assert d["job_changed"], drags
        # The native job always publishes the preview first; latency_s is its time from the change.
        assert 0 <= d["latency_s"] < 2 / 15, drags
        if d["preview"]:
            assert d["size"] == [region[0] // 4, region[1] // 4], (d, region)
    latencies = sorted(d["latency_s"] for d in drags)
    assert latencies[len(latencies) // 2] < 1 / 15, latencies
    # The check runs on Blender's next timer tick: when a tick comes late, an unguided full-resolution
    # pass of the new view may already have replaced the preview on screen. Most ticks must still
    # see the preview itself.
    seen = sum(d["preview"] for d in drags)
    assert seen >= 8, f"only {seen} of 12 view changes were seen answered by the preview: {drags}"


def test_viewport_image_matches_final_render(viewport_session, blender, tmp_path):
    """The screenshot's camera frame is not blank and matches a final render of the camera view at the
    same sample count (both through the Standard view transform, 16 x 9 block means)."""
    _, _, res = viewport_session
    assert res["ok"], res.get("error")
    from PIL import Image
    shot = np.asarray(Image.open(res["screenshot"].replace("/scratch/", blender.scratch + "/", 1)).convert("RGB"),
                      dtype=np.float32) / 255.0
    win_h = res["window"][3]
    x0, y0, x1, y1 = res["camera_frame_region"]
    ox, oy = res["region_origin"]
    # Region rows are bottom-up, screen rows top-down; keep one pixel off the frame's edge.
    top, bottom = int(np.ceil(win_h - (oy + y1))) + 1, int(np.floor(win_h - (oy + y0))) - 1
    left, right = int(np.ceil(ox + x0)) + 1, int(np.floor(ox + x1)) - 1
    crop = shot[top:bottom, left:right]
    assert crop.shape[0] > 200 and crop.shape[1] > 200, (crop.shape, res)
    assert crop.std() > 0.02 and 0.02 < crop.mean() < 0.98, f"blank viewport: mean {crop.mean()}, std {crop.std()}"
    blender_render(blender, "door_ajar", VIEWPORT_SAMPLES, ["-f", "1"], tag="door_ajar_viewport_ref")
    final = srgb_display(read_exr_rgb(blender.host("/scratch/batch/door_ajar_viewport_ref_0001.exr")))

    def grid(img, gy=9, gx=16):
        h, w = img.shape[:2]
        return np.array([[img[j * h // gy:(j + 1) * h // gy, i * w // gx:(i + 1) * w // gx].mean(axis=(0, 1))
                          for i in range(gx)] for j in range(gy)])
    gv, gf = grid(crop), grid(final)
    assert gv.std() > 0.01, "the viewport image has no structure"
    d = np.abs(gv - gf)
    print(f"\nviewport vs final render: mean |diff| {d.mean():.4f}, max {d.max():.4f} (display values)")
    assert d.mean() < 0.02 and d.max() < 0.08, (
        f"viewport vs final render (display values, 16x9 blocks): mean |diff| {d.mean():.4f}, max {d.max():.4f}\n"
        f"viewport {gv.mean(axis=(0, 1))}, final {gf.mean(axis=(0, 1))}")


def test_viewport_reports_its_sample_rate(viewport_session):
    """The header says how far it is and how fast (the rate is measured, not assumed)."""
    _, _, res = viewport_session
    assert res["ok"], res.get("error")
    assert res["header"].startswith(f"Sample {res['samples']}/") and "Msamples/s" in res["header"], res["header"]
    rate = float(res["header"].split("|")[1].split()[0])
    assert rate > 0 and abs(rate - res["pixel_samples_per_second"] * 1e-6) < 0.01, res
    print(f"\nviewport {res['render_size'][0]}x{res['render_size'][1]}: "
          f"{res['pixel_samples_per_second'] / 1e6:.2f} Msamples/s, {res['passes_per_second']:.2f} samples/pixel/s")


def test_sample_generator_runs_under_blender_binary(blender):
    """`blender -b --python tools/make_sample_blends.py -- --out DIR NAMES` (Blender keeps its own
    arguments in sys.argv) writes files that open with VXPG as their engine."""
    r = blender.run(["blender", "-b", "--python", "/vxpg/tools/make_sample_blends.py", "--", "--out", "/scratch/gen",
                     "door_ajar", "cornell_box"], timeout=300)
    assert r.returncode == 0, f"{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    assert_clean_log(r.stdout + r.stderr, "the sample generator")
    for name in ("door_ajar", "cornell_box"):
        assert os.path.isfile(blender.host(f"/scratch/gen/{name}.blend")), r.stdout[-1500:]
    r = blender.run(["blender", "-b", "/scratch/gen/door_ajar.blend", "--python-expr",
                     "import bpy; print('ENGINE', bpy.context.scene.render.engine, bpy.context.scene.vxpg.samples)"])
    assert "ENGINE VXPG 64" in r.stdout, r.stdout[-1500:]


NO_NUMPY = r'''
import sys, addon_utils
class NoNumpy:  # this Blender's Python without numpy (Debian's blender without python3-numpy)
    def find_spec(self, name, path=None, target=None):
        if name == "numpy" or name.startswith("numpy."):
            raise ModuleNotFoundError("No module named 'numpy'")
for m in [m for m in sys.modules if m == "numpy" or m.startswith("numpy.")]:
    del sys.modules[m]
sys.meta_path.insert(0, NoNumpy())
mod = addon_utils.enable("bl_ext.user_default.vxpg", default_set=False, handle_error=lambda e: print("ENABLE-ERROR", e))
print("ENABLED" if mod is not None else "NOT-ENABLED")
'''


def test_missing_numpy_is_reported_clearly(blender):
    """Debian's Blender without python3-numpy: enabling the add-on fails with the fix in the message
    (no crash, no half-registered engine)."""
    r = blender.run(["blender", "-b", "--factory-startup", "--python-expr", NO_NUMPY], timeout=120)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-2000:]
    assert "NOT-ENABLED" in out and "apt-get install python3-numpy" in out, out[-2000:]


def test_artist_settings_region_adaptive_denoise_persistent(blender):
    """What an artist ticks in a real Blender: Render Region with Crop, Noise Threshold, Denoise and
    Persistent Data over a 2-frame animation. The result is the cropped region, each pixel got at
    most the sample limit, frame 2 reused the kept scene, and Denoise either ran or (a build
    without Open Image Denoise, like Debian's) said why and kept the noisy image."""
    import ast
    expr = ("import bpy; s = bpy.context.scene; r = s.render; r.resolution_percentage = 25; "
            "r.use_border = True; r.use_crop_to_border = True; r.border_min_x, r.border_max_x = 0.25, 0.75; "
            "r.border_min_y, r.border_max_y = 0.5, 1.0; r.use_persistent_data = True; "
            "s.vxpg.samples = 64; s.vxpg.use_adaptive_sampling = True; s.vxpg.adaptive_threshold = 0.1; "
            "s.vxpg.adaptive_min_samples = 16; s.vxpg.use_denoising = True")
    r = blender.run(["env", "VXPG_VERBOSE=1", "blender", "-b", "/vxpg/sample_blends/cornell_box.blend",
                     "--python-expr", expr, "-E", "VXPG", "-F", "OPEN_EXR_MULTILAYER", "-o",
                     "/scratch/batch/artist_####", "-s", "1", "-e", "2", "-a"], timeout=600)
    log = r.stdout + r.stderr
    assert r.returncode == 0, log[-3000:]
    assert "Traceback" not in log and "Segmentation fault" not in log, log[-3000:]
    stats = [ast.literal_eval(ln.split("VXPG: ", 1)[1]) for ln in log.splitlines() if ln.startswith("VXPG: {")]
    assert len(stats) == 2, log[-3000:]
    import bpy  # the bpy module: the file's resolution
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", "cornell_box.blend"))
    w, h = (bpy.context.scene.render.resolution_x * 25 // 100, bpy.context.scene.render.resolution_y * 25 // 100)
    x0, x1, y0, y1 = int(0.25 * w), int(0.75 * w), int(0.5 * h), int(1.0 * h)
    for st in stats:
        assert st["border"] == [x0, y0, x1 - x0, y1 - y0]
        assert 16 <= st["adaptive"]["min"] <= st["adaptive"]["max"] <= 64
    assert stats[0]["persistent"]["full"] and not stats[1]["persistent"]["full"]
    assert stats[1]["persistent"]["exported"].get("meshes", 0) == 0
    denoised = [st["denoise_seconds"] is not None for st in stats]
    if not all(denoised):
        assert all(any(w_.startswith("Denoising skipped: Open Image Denoise") for w_ in st["warnings"])
                   for st in stats), [st["warnings"] for st in stats]
    import OpenEXR
    for f in ("artist_0001.exr", "artist_0002.exr"):
        with OpenEXR.File(blender.host(f"/scratch/batch/{f}"), separate_channels=True) as exr:
            ch = {n: np.asarray(c.pixels) for p in exr.parts for n, c in p.channels.items()}
        comb = next(v for k, v in ch.items() if k.endswith("Combined.R"))
        assert comb.shape == (y1 - y0, x1 - x0), comb.shape
        assert any(k.endswith("Noisy Image.R") for k in ch), sorted(ch)
        assert np.isfinite(comb).all() and comb.mean() > 1e-3
