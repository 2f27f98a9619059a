"""HDRI worlds: the equirectangular environment map, its importance sampling and its export.

1. Sampling (native, synthetic maps with a bright spot and a black patch, under a rotation):
   chi-square of the sampled directions against the integral of light_pdf (what MIS uses) over a
   grid of half-texel cells in map (u, v) space (where the map is lit: samples of zero radiance
   are discarded, and their share equals the pdf's mass on black parts of the map); every sample's pdf equals light_pdf of its
   direction and its radiance equals what an escaped ray sees; the pdf integrates to 1 over the
   sphere on a world-space (theta, phi) grid that is not aligned with the map.
2. Light selection uses the map's average radiance like a constant world of that colour.
3. Convention and rotation: camera rays that escape show the expected texels (Cycles'
   direction_to_equirectangular, Euler XYZ Mapping rotation) in VXPG and in Cycles, for Closest
   and Linear interpolation and for a byte sRGB image; a spot rotated by Mapping Z 90 degrees moves
   from +X to -Y.
4. A diffuse sphere on a ground plane lit only by an HDRI with a sun-like hot spot agrees with
   Cycles (image mean within 2 %, 8x8 block test); guided renders of it agree with unguided ones,
   and the guide receives the HDRI's light.
5. Image export: byte sRGB images get the sRGB EOTF, data / linear ones stay, other colour spaces
   are approximated with one warning; float images stay as they are (EXR round trip); a missing
   external file or an image-less Environment Texture warns and renders magenta like Cycles;
   unsupported world set-ups warn.
"""
import functools
import math
import os

import bpy
import numpy as np
import pytest
from scipy import stats

import vxpg_core
from helpers import hdri_world, msb, packed_image, render_combined, two_sample_block_test, write_exr
from vxpg_core import _core as vx
from addon.export import ExportReport, export_depsgraph
from addon.export import images as images_mod
from addon.export import world as world_mod
from addon.final_render import settings_dict

IDENTITY4 = np.eye(4).tolist()
CAMERA = {"cam_to_world": IDENTITY4, "inv_proj": IDENTITY4, "width": 8, "height": 8}
N_SAMPLES = 200_000
SIGNIFICANCE = 0.01
THREADS = 2


def f32(a):
    return np.ascontiguousarray(a, dtype=np.float32)


def lum(c):
    c = np.asarray(c, dtype=np.float64)
    return 0.2126 * c[..., 0] + 0.7152 * c[..., 1] + 0.0722 * c[..., 2]


# --------------------------------------------------------------------------------------------
# The equirectangular convention, written independently of the native code (float64)
# --------------------------------------------------------------------------------------------

def dir_to_uv(m):
    """Cycles' direction_to_equirectangular of map-space directions (n, 3)."""
    m = np.asarray(m, np.float64)
    m = m / np.linalg.norm(m, axis=-1, keepdims=True)
    u = (np.arctan2(m[..., 1], m[..., 0]) - np.pi) / (-2 * np.pi)
    v = (np.arccos(np.clip(m[..., 2], -1, 1)) - np.pi) / (-np.pi)
    return u, v


def uv_to_dir(u, v):
    phi, theta = np.pi - 2 * np.pi * np.asarray(u, np.float64), np.pi - np.pi * np.asarray(v, np.float64)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)


def lookup(px, u, v, interp):
    """Texture lookup of pixels (h, w, c) at (u, v): Closest or bilinear, wrapping in u, clamped in v."""
    h, w = px.shape[:2]
    if interp == "Closest":
        return px[np.clip(np.floor(v * h).astype(int), 0, h - 1), np.floor(u * w).astype(int) % w, :3]
    fx, fy = u * w - 0.5, v * h - 0.5
    x0, y0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    tx, ty = (fx - x0)[..., None], (fy - y0)[..., None]
    T = lambda x, y: px[np.clip(y, 0, h - 1), x % w, :3]  # noqa: E731
    return (T(x0, y0) * (1 - tx) + T(x0 + 1, y0) * tx) * (1 - ty) + (T(x0, y0 + 1) * (1 - tx) + T(x0 + 1, y0 + 1) * tx) * ty


ROT = world_mod.euler_xyz_matrix(0.4, -0.3, 2.0)  # world -> map


def spot_map(W=24, H=12):
    """Smooth colours, a bright two-texel spot and a black 3x3 patch (pdf 0 at its centre texel
    under Linear, on all 9 under Closest)."""
    v = (np.arange(H) + 0.5) / H
    u = (np.arange(W) + 0.5) / W
    px = np.ones((H, W, 4), np.float32)
    px[..., 0] = 0.2 + 0.5 * v[:, None]
    px[..., 1] = 0.1 + 0.3 * np.cos(2 * np.pi * u)[None, :] ** 2
    px[..., 2] = 0.3 + 0.0 * u[None, :]
    px[8, 5, :3] = (80.0, 60.0, 40.0)
    px[8, 6, :3] = (40.0, 30.0, 20.0)
    px[2:5, 17:20, :3] = 0.0
    return px


def env_scene(px, rot=np.eye(3), strength=1.0, interp="Linear", lights=()):
    s = vx.Scene()
    for l in lights:
        s.add_light(l)
    s.set_world_texture(f32(px), np.asarray(rot).tolist(), float(strength), interp)
    s.set_camera(CAMERA)
    s.commit()
    return s


# --------------------------------------------------------------------------------------------
# 1. Sampling
# --------------------------------------------------------------------------------------------

def chi2_pooled(obs, exp, threshold=5.0):
    """Chi-square statistic and dof; cells with expected count < threshold pooled in increasing
    order of expected count (as tests/test_samplers.py, after Mitsuba 3)."""
    obs, exp = np.asarray(obs, float).ravel(), np.asarray(exp, float).ravel()
    order = np.argsort(exp, kind="stable")
    obs, exp = obs[order], exp[order]
    big = exp >= threshold
    chsq, dof = float(np.sum((obs[big] - exp[big]) ** 2 / exp[big])), int(big.sum())
    po = pe = 0.0
    for o, e in zip(obs[~big], exp[~big]):
        po, pe = po + o, pe + e
        if pe >= threshold:
            chsq, dof, po, pe = chsq + (po - pe) ** 2 / pe, dof + 1, 0.0, 0.0
    if pe > 0:
        chsq, dof = chsq + (po - pe) ** 2 / pe, dof + 1
    return chsq, dof - 1


INTERPS = ["Linear", "Closest"]
SUB = 2  # histogram cells per texel along u and v: also tests that samples are uniform inside a texel


@functools.lru_cache(maxsize=None)
def sampling_run(interp):
    px = spot_map()
    scn = env_scene(px, ROT, 1.5, interp)
    rng = np.random.default_rng(11 + INTERPS.index(interp))
    s = scn.sample_lights([0.1, -0.2, 0.3], f32(rng.random((N_SAMPLES, 3))))
    return px, scn, s


def cell_integrals_uv(scn, nu, nv, k=3, lit_only=True):
    """Integral of light_pdf over each (u, v) cell of the map: Gauss-Legendre k x k in (u, v) with
    the Jacobian d omega = 2 pi^2 sin(theta) du dv. lit_only: only where the map's radiance is
    non-zero (a sample with zero radiance is discarded). With half-texel cells both the pdf and
    that indicator are constant inside a cell (Linear: one bilinear patch per cell), so the rule
    is exact."""
    x, wq = np.polynomial.legendre.leggauss(k)
    cu = (np.arange(nu)[:, None] + (x[None, :] + 1) / 2) / nu  # (nu, k)
    cv = (np.arange(nv)[:, None] + (x[None, :] + 1) / 2) / nv
    U = np.broadcast_to(cu[None, :, None, :], (nv, nu, k, k))
    V = np.broadcast_to(cv[:, None, :, None], (nv, nu, k, k))
    m = uv_to_dir(U.ravel(), V.ravel())
    d = m @ ROT  # world = R^T map
    pdf = scn.light_pdf([0.1, -0.2, 0.3], f32(d)).astype(np.float64).reshape(nv, nu, k, k)
    if lit_only:
        pdf *= (scn.world_emitted(f32(d)).max(axis=1) > 0).reshape(nv, nu, k, k)
    jac = 2 * np.pi ** 2 * np.sin(np.pi * (1 - V))
    W = (wq[:, None] * wq[None, :]) / 4 / (nu * nv)
    return (pdf * jac * W).sum(axis=(2, 3))


@pytest.mark.parametrize("interp", INTERPS)
def test_env_sampling_chi2(interp):
    px, scn, s = sampling_run(interp)
    h, w = px.shape[:2]
    good = s["pdf"] > 0
    assert np.all(s["light"][good] == 0) and not np.any(s["delta"][good])
    u, v = dir_to_uv(s["wi"][good].astype(np.float64) @ ROT.T)
    nu, nv = SUB * w, SUB * h
    hist = np.histogram2d(v, u, bins=[np.linspace(0, 1, nv + 1), np.linspace(0, 1, nu + 1)])[0]
    lit = cell_integrals_uv(scn, nu, nv)
    # Samples fail exactly where the map is black inside a texel of non-zero pdf (Linear: the
    # corners of the black patch's border texels); nowhere else.
    frac_ok = good.mean()
    sigma = math.sqrt(max(frac_ok * (1 - frac_ok), 1 / N_SAMPLES) / N_SAMPLES)
    assert abs(lit.sum() - frac_ok) < 5 * sigma + 1e-5, f"lit pdf mass {lit.sum():.6f} vs successful samples {frac_ok:.6f}"
    assert frac_ok > 0.99
    expected = N_SAMPLES * lit
    zero = expected <= 0
    assert zero.any(), "the black patch should have cells with pdf 0"
    assert hist[zero].sum() == 0, f"{int(hist[zero].sum())} samples where the pdf is 0"
    chsq, dof = chi2_pooled(hist[~zero], expected[~zero])
    p = stats.chi2.sf(chsq, dof)
    print(f"env chi2 {interp}: {chsq:.1f} for {dof} dof, p = {p:.3g}")
    assert p > SIGNIFICANCE / len(INTERPS), f"{interp}: chi2 = {chsq:.1f} for {dof} dof, p = {p:.3g}"
    # The bright spot (two texels) gets the share of its luminance.
    spot = hist[8 * SUB:9 * SUB, 5 * SUB:7 * SUB].sum() / N_SAMPLES
    assert spot > 0.2, f"spot sampled with probability {spot:.3f}"


@pytest.mark.parametrize("interp", INTERPS)
def test_env_sample_pdf_and_radiance_are_consistent(interp):
    """A sample's pdf is exactly light_pdf of its direction (the MIS value), its radiance what an
    escaped ray in that direction sees, and that radiance the texture lookup times strength."""
    px, scn, s = sampling_run(interp)
    good = s["pdf"] > 0
    wi = f32(s["wi"][good][:20000])
    np.testing.assert_allclose(scn.light_pdf([0.1, -0.2, 0.3], wi), s["pdf"][good][:20000], rtol=1e-6)
    seen = scn.world_emitted(wi)
    np.testing.assert_allclose(seen, s["Le"][good][:20000], rtol=1e-6)
    u, v = dir_to_uv(wi.astype(np.float64) @ ROT.T)
    # float32 vs float64 directions may fall on different sides of a texel edge (Closest)
    close = np.all(np.isclose(seen, 1.5 * lookup(px, u, v, interp), rtol=2e-4, atol=1e-5), axis=-1)
    assert close.mean() > 0.999, f"only {close.mean():.5f} of the samples see the expected texel value"


@pytest.mark.parametrize("interp", INTERPS)
def test_env_pdf_integrates_to_one(interp):
    """Midpoint rule on a world-space (theta, phi) grid (d omega = sin theta d theta d phi), not
    aligned with the rotated map."""
    _, scn, _ = sampling_run(interp)
    nt, nph = 360, 720
    th = (np.arange(nt) + 0.5) * np.pi / nt
    ph = (np.arange(nph) + 0.5) * 2 * np.pi / nph
    T, P = np.meshgrid(th, ph, indexing="ij")
    d = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    pdf = scn.light_pdf([0.0, 0.0, 0.0], f32(d)).astype(np.float64)
    total = float((pdf * np.sin(T).ravel()).sum() * (np.pi / nt) * (2 * np.pi / nph))
    assert abs(total - 1) < 4e-3, f"integral of the environment pdf = {total:.5f}"


# --------------------------------------------------------------------------------------------
# 2. Light selection
# --------------------------------------------------------------------------------------------

def test_world_texture_light_power():
    """Selection power: average radiance (texels weighted by their solid angle) x the constant
    world's scale, so the pmf against a sun is 4 pi lum(avg) / lum(sun) as for a constant world."""
    px = spot_map()
    sun = dict(type="SUN", L=(3.0, 3.0, 3.0), n=(0, 0, 1), cos_spread=1.0)
    h = px.shape[0]
    sin_row = np.sin(np.pi * (np.arange(h) + 0.5) / h)
    avg = (px[..., :3] * sin_row[:, None, None]).sum(axis=(0, 1)) / (sin_row.sum() * px.shape[1])
    ratio = 4 * math.pi * 2.0 * lum(avg) / lum((3.0, 3.0, 3.0))
    scn = env_scene(px, strength=2.0, lights=[sun])
    assert scn.world_light_pmf == pytest.approx(ratio / (1 + ratio), rel=1e-4)
    # A constant texture selects like the constant world of that colour.
    flat = np.ones((6, 12, 3), np.float32) * np.float32([0.3, 0.5, 0.2])
    const = vx.Scene()
    const.add_light(sun)
    const.set_world([0.6, 1.0, 0.4])
    const.set_camera(CAMERA)
    const.commit()
    assert env_scene(flat, strength=2.0, lights=[sun]).world_light_pmf == pytest.approx(const.world_light_pmf, rel=1e-5)


def test_dynamic_scene_switches_world():
    """The viewport re-exports worlds into a dynamic scene: texture -> colour -> texture."""
    px = spot_map()
    s = vx.Scene()
    s.set_dynamic(True)
    s.set_camera(CAMERA)
    s.set_world_texture(f32(px), np.eye(3).tolist(), 1.0, "Closest")
    s.commit()
    d = np.array([[1.0, 0.3, 0.2], [0.1, 0.2, 1.0]])  # away from texel edges
    d = f32(d / np.linalg.norm(d, axis=1, keepdims=True))
    u, v = dir_to_uv(d)
    np.testing.assert_allclose(s.world_emitted(d), lookup(px, u, v, "Closest"), rtol=1e-6)
    s.set_world([0.1, 0.2, 0.3])
    assert not s.has_world_texture
    s.commit()
    np.testing.assert_allclose(s.world_emitted(d), [[0.1, 0.2, 0.3]] * 2, rtol=1e-6)
    s.set_world_texture(f32(px), np.eye(3).tolist(), 2.0, "Closest")
    s.set_world_texture(f32(px), np.eye(3).tolist(), 3.0, "Closest")  # replaced before commit
    s.commit()
    np.testing.assert_allclose(s.world_emitted(d), 3 * lookup(px, u, v, "Closest"), rtol=1e-6)
    with pytest.raises(ValueError):
        s.set_world_texture(f32(px), (2 * np.eye(3)).tolist(), 1.0, "Closest")  # not a rotation
    with pytest.raises(ValueError):
        s.set_world_texture(f32(px), np.eye(3).tolist(), 1.0, "Cubic")


# --------------------------------------------------------------------------------------------
# 3. Blender worlds: convention, rotation, camera rays
# --------------------------------------------------------------------------------------------

def exported_world(scene):
    """The scene's world exported into a bare native scene (no geometry)."""
    report = ExportReport()
    scn = vx.Scene()
    world_mod.export_world(scn, scene, report)
    scn.set_camera(CAMERA)
    scn.commit()
    return scn, report


def test_mapping_z90_moves_spot_from_x_to_minus_y():
    W, H = 32, 16
    px = np.ones((H, W, 4), np.float32) * np.float32([0.1, 0.1, 0.1, 1.0])
    px[7:9, 15:17, :3] = (50.0, 40.0, 30.0)  # a 2x2 spot centred on u = v = 0.5: map +X
    out = {}
    for rz in (0.0, math.pi / 2):
        scene = msb.reset()
        hdri_world(scene, px, "Closest", rotation=(0.0, 0.0, rz))
        scn, report = exported_world(scene)
        assert not report.warnings, report.warnings
        rng = np.random.default_rng(5)
        s = scn.sample_lights([0.0, 0.0, 0.0], f32(rng.random((20000, 3))))
        bright = lum(s["Le"]) > 10
        out[rz] = (scn.world_emitted(f32([[1, 0, 0], [0, -1, 0]])), s["wi"][bright].mean(axis=0), bright.mean())
    (e0, m0, f0), (e90, m90, f90) = out[0.0], out[math.pi / 2]
    np.testing.assert_allclose(e0, [[50, 40, 30], [0.1, 0.1, 0.1]], rtol=1e-6)
    np.testing.assert_allclose(e90, [[0.1, 0.1, 0.1], [50, 40, 30]], rtol=1e-6)
    assert f0 > 0.5 and f90 > 0.5, "the spot should draw most samples"
    assert np.dot(m0 / np.linalg.norm(m0), [1, 0, 0]) > 0.99, m0
    assert np.dot(m90 / np.linalg.norm(m90), [0, -1, 0]) > 0.99, m90


SKY_ROT = (0.3, -0.5, 1.2)
# name: (interpolation, image kind): packed float, packed 8-bit sRGB, external EXR tagged sRGB
# (Blender linearises float buffers on load by their colour space; the exporter passes them on).
SKY_CASES = {"closest_float": ("Closest", "float"), "linear_float": ("Linear", "float"),
             "closest_byte_srgb": ("Closest", "byte"), "linear_byte_srgb": ("Linear", "byte"),
             "closest_exr_tagged_srgb": ("Closest", "exr_srgb")}


def srgb_eotf64(c):
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((np.maximum(c, 0) + 0.055) / 1.055) ** 2.4)


def sky_scene(interp, kind, tmpdir):
    scene = msb.reset()
    scene.render.resolution_x, scene.render.resolution_y = 48, 32
    rng = np.random.default_rng(3)
    W, H = 16, 8
    px = np.ones((H, W, 4), np.float32)
    image = None
    if kind == "byte":
        px[..., :3] = rng.integers(0, 256, (H, W, 3)) / 255.0
        linear = px.copy()
        linear[..., :3] = srgb_eotf64(px[..., :3])
    elif kind == "exr_srgb":
        px[..., :3] = rng.random((H, W, 3)) * 3
        path = os.path.join(tmpdir, "sky_srgb.exr")
        write_exr(path, px)
        image = bpy.data.images.load(path, check_existing=False)
        image.colorspace_settings.name = 'sRGB'
        linear = px.copy()
        linear[..., :3] = srgb_eotf64(px[..., :3])
    else:
        px[..., :3] = rng.random((H, W, 3)) * 3
        linear = px
    hdri_world(scene, px, interp, rotation=SKY_ROT, byte=kind == "byte", image=image)
    msb.camera((0, 0, 0), (1, 0.3, 0.2), lens=12)
    scene.vxpg.filter_type = 'BOX'
    scene.vxpg.filter_width = 0.01  # every sample at the pixel centre
    return scene, linear, (px if kind == "byte" else None)


def pixel_center_directions(scene):
    bpy.context.view_layer.update()
    cam = scene.camera
    M = np.array(cam.matrix_world)[:3, :3]
    W, H = scene.render.resolution_x, scene.render.resolution_y
    half = cam.data.sensor_width / 2 / cam.data.lens  # sensor fit AUTO, landscape: horizontal
    xs = ((np.arange(W) + 0.5) / W - 0.5) * 2 * half
    ys = ((np.arange(H) + 0.5) / H - 0.5) * 2 * half * H / W  # rows bottom-up like the passes
    X, Y = np.meshgrid(xs, ys)
    d = np.stack([X, Y, -np.ones_like(X)], -1) @ M.T
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


@pytest.mark.parametrize("case", list(SKY_CASES))
def test_camera_rays_see_the_texels(case, tmp_path):
    """Escaped camera rays show the texel the convention predicts, in VXPG and in Cycles (which
    anchors the convention, the Euler order and the colour decoding of the images)."""
    interp, kind = SKY_CASES[case]
    scene, linear, codes = sky_scene(interp, kind, str(tmp_path))
    u, v = dir_to_uv(pixel_center_directions(scene) @ world_mod.euler_xyz_matrix(*SKY_ROT).T)
    # 8-bit sRGB: Cycles interpolates the codes and decodes after the lookup.
    expected = lookup(linear, u, v, interp) if codes is None else srgb_eotf64(lookup(codes, u, v, interp))
    vxpg = render_combined(scene, 'VXPG', samples=2)
    scene, _, _ = sky_scene(interp, kind, str(tmp_path))
    # Cycles' box filter is always 1 px wide: a narrow Gaussian puts its samples at the centre too.
    cycles = render_combined(scene, 'CYCLES', samples=2, pixel_filter_type='GAUSSIAN', filter_width=0.01)
    # Closest: pixels on texel edges may differ; Linear: the samples' +-0.005 px filter offsets
    # move along the bilinear slopes (about 1e-3 here).
    tol, need = (1e-3, 0.99) if interp == "Closest" else (5e-3, 0.97)
    for name, img in (("VXPG", vxpg), ("Cycles", cycles)):
        close = np.all(np.abs(img - expected) <= tol * np.maximum(expected, 1e-2), axis=-1)
        print(f"{case} {name}: {close.mean():.4f} of the pixels within {tol:g}")
        assert close.mean() >= need, f"{name}: only {close.mean():.3f} of the sky pixels show the expected texel"


# --------------------------------------------------------------------------------------------
# 4. Lighting: Cycles comparison and guiding
# --------------------------------------------------------------------------------------------

def sun_sky_pixels(W=64, H=32):
    """Sky gradient above the horizon, dark ground below, and a 2x2-texel sun at 40 degrees."""
    v = (np.arange(H) + 0.5) / H
    elev = (v - 0.5) * np.pi
    up = (elev > 0)[:, None]
    sky = np.clip(np.sin(elev), 0, 1)[:, None]
    px = np.ones((H, W, 4), np.float32)
    px[..., 0] = np.where(up, 0.25 + 0.35 * sky, 0.08)
    px[..., 1] = np.where(up, 0.35 + 0.45 * sky, 0.07)
    px[..., 2] = np.where(up, 0.6 + 0.6 * sky, 0.05)
    r, c = int(round((40 / 180 + 0.5) * H)), int(0.3 * W)
    px[r:r + 2, c:c + 2, :3] = (300.0, 270.0, 230.0)
    return px


def sphere_on_ground(res=(48, 48)):
    scene = msb.reset()
    scene.render.resolution_x, scene.render.resolution_y = res
    hdri_world(scene, sun_sky_pixels(), "Linear")
    msb.quad("Ground", (-8, -8, 0), (8, -8, 0), (8, 8, 0), (-8, 8, 0), msb.material("Ground", color=(0.5, 0.5, 0.5)))
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.6, location=(0, 0, 0.6))
    ob = bpy.context.active_object
    ob.data.materials.append(msb.material("Ball", color=(0.8, 0.6, 0.4)))
    ob.data.shade_smooth()
    msb.camera((0, -3.2, 1.4), (0, 0, 0.5), lens=35)
    p = scene.vxpg
    p.max_bounces = p.diffuse_bounces = p.glossy_bounces = 4
    p.use_guiding = False
    return scene


CYC_SEEDS, CYC_SPP = 6, 16


@pytest.fixture(scope="module")
def hdri_renders():
    out = {}
    for engine in ("VXPG", "CYCLES"):
        out[engine] = [render_combined(sphere_on_ground(), engine, samples=CYC_SPP, seed=s + 1) for s in range(CYC_SEEDS)]
    return out


def test_hdri_image_mean_matches_cycles(hdri_renders):
    v = np.mean([x.reshape(-1, 3).mean(0) for x in hdri_renders["VXPG"]], axis=0)
    c = np.mean([x.reshape(-1, 3).mean(0) for x in hdri_renders["CYCLES"]], axis=0)
    print(f"HDRI scene mean: VXPG {v}, Cycles {c}, ratio - 1 = {v / c - 1}")
    assert np.all(np.abs(v / c - 1) < 0.02), f"VXPG mean {v} vs Cycles {c}"


def test_hdri_block_means_match_cycles(hdri_renders):
    t, crit, m = two_sample_block_test(hdri_renders["VXPG"], hdri_renders["CYCLES"], b=8, alpha=0.01)
    bad = np.argwhere(t > crit)
    assert len(bad) == 0, f"{len(bad)} of {t.size} block channels differ; worst t {t.max():.2f}"


UNB_W, UNB_H, UNB_SPP = 48, 32, 32
UNB_GUIDED, UNB_REF = 6, 8


@functools.lru_cache(maxsize=None)
def hdri_export():
    scene = sphere_on_ground((UNB_W, UNB_H))
    ex = export_depsgraph(bpy.context.evaluated_depsgraph_get(), UNB_W, UNB_H)
    assert ex.scene.has_world_texture and not ex.report.warnings, ex.report.warnings
    return ex.scene, settings_dict(scene, scene.vxpg)


def native_render(guiding, seed, estimator="PATH"):
    scn, base = hdri_export()
    s = dict(base, guiding=guiding, seed=seed, guiding_estimator=estimator, guiding_adaptive=False)
    r = vxpg_core.Renderer(scn, s, THREADS)
    r.render(UNB_SPP, 0.0, THREADS, None)
    return r


@functools.lru_cache(maxsize=None)
def unguided_hdri_set():
    return [np.asarray(native_render(False, seed).passes()["Combined"])[..., :3].astype(np.float64)
            for seed in range(1000, 1000 + UNB_REF)]


@pytest.mark.parametrize("estimator", ["PATH", "PAPER"])
def test_guided_unbiased_under_hdri(estimator):
    """Guided vs unguided renders of the HDRI-only scene: Welch test of the image means and the
    8x8 block test; the guide learns from the HDRI, the only light (PAPER: lit first-bounce
    samples populate voxels; PATH: records build region tables)."""
    guided = []
    for seed in range(UNB_GUIDED):
        r = native_render(True, seed, estimator)
        if seed == 0:
            st = r.guide_stats()
            learned = st["populated_voxels"] if estimator == "PAPER" else st["region_tables"]
            assert st["injections"] > 0 and learned > 0, f"the HDRI did not feed the guide: {st}"
        guided.append(np.asarray(r.passes()["Combined"])[..., :3].astype(np.float64))
    unguided = unguided_hdri_set()
    assert all(np.all(np.isfinite(x)) for x in guided)
    ma, mb = np.array([x.mean() for x in guided]), np.array([x.mean() for x in unguided])
    p = stats.ttest_ind(ma, mb, equal_var=False).pvalue
    t, crit, m = two_sample_block_test(guided, unguided, b=8, alpha=SIGNIFICANCE)
    print(f"guided {ma.mean():.5f} vs unguided {mb.mean():.5f}, Welch p = {p:.3g}, worst block t {t.max():.2f}")
    assert p > SIGNIFICANCE, f"guided image mean {ma.mean():.5f} vs unguided {mb.mean():.5f} (p = {p:.3g})"
    assert np.all(t < crit), f"{int((t >= crit).sum())} blocks differ; worst t {t.max():.2f}"


# --------------------------------------------------------------------------------------------
# 5. Image export and warnings
# --------------------------------------------------------------------------------------------

def byte_image(name, colorspace):
    """A 64x4 RGBA byte image holding every byte value 0..255 in each channel (shifted per channel)."""
    k = np.arange(256)
    px = np.stack([k, (k + 85) % 256, (k + 170) % 256, (255 - k)], -1).reshape(4, 64, 4) / 255.0
    img = bpy.data.images.new(name, 64, 4, float_buffer=False, alpha=True)
    img.colorspace_settings.name = colorspace  # first: it regenerates a generated image
    img.pixels.foreach_set(px.astype(np.float32).ravel())
    return img, px


def test_byte_image_colour_spaces(empty_scene):
    report = ExportReport()
    cache = images_mod.ImageCache(report)
    img, px = byte_image("srgb", "sRGB")
    out = cache.get(img)
    assert out.dtype == np.float32 and out.shape == (4, 64, 4)
    np.testing.assert_allclose(out[..., :3], srgb_eotf64(px[..., :3]), rtol=2e-6, atol=1e-7)
    np.testing.assert_allclose(out[..., 3], px[..., 3], atol=1e-7)  # alpha is not a colour
    assert cache.get(img) is out  # cached
    for cs in ("Non-Color", "Linear Rec.709"):
        data, dpx = byte_image("data_" + cs, cs)
        np.testing.assert_allclose(cache.get(data), dpx, atol=1e-7)
    assert not report.warnings, report.warnings
    # Spaces without an exact conversion here: approximated, one warning per image.
    log, lpx = byte_image("log", "Filmic Log")
    np.testing.assert_allclose(images_mod.image_pixels(log, report)[..., :3], srgb_eotf64(lpx[..., :3]), rtol=2e-6, atol=1e-7)
    images_mod.image_pixels(log, report)
    wide, wpx = byte_image("wide", "Linear Rec.2020")
    np.testing.assert_allclose(images_mod.image_pixels(wide, report), wpx, atol=1e-7)
    assert len(report.warnings) == 2 and all("approximated" in w for w in report.warnings), report.warnings
    assert "'Filmic Log'" in report.warnings[0] and "'Linear Rec.2020'" in report.warnings[1]


def test_float_images_are_linear(empty_scene, tmp_path):
    """Float images are returned as Blender holds them: scene linear (Blender linearises a float
    file by its colour space when it loads it, see the Cycles-checked exr_tagged_srgb case above),
    with no warning whatever the tag."""
    rng = np.random.default_rng(2)
    px = (rng.random((6, 10, 4)) * 20).astype(np.float32)
    px[..., 3] = 1
    report = ExportReport()
    np.testing.assert_array_equal(images_mod.image_pixels(packed_image(px), report), px)
    path = str(tmp_path / "env.exr")
    write_exr(path, px)
    ext = bpy.data.images.load(path)
    assert ext.is_float and ext.packed_file is None
    np.testing.assert_array_equal(images_mod.image_pixels(ext, report), px)
    ext.colorspace_settings.name = 'sRGB'
    out = images_mod.image_pixels(ext, report)
    np.testing.assert_allclose(out[..., :3], srgb_eotf64(px[..., :3]), rtol=1e-4)
    assert not report.warnings, report.warnings


def test_missing_external_image_warns_and_renders_magenta(empty_scene):
    scene = empty_scene
    scene.world = bpy.data.worlds.new("W")
    msb.set_world(1.0)
    env = hdri_world(scene, np.ones((2, 4, 4), np.float32), strength=2.0)
    missing = bpy.data.images.new("gone", 4, 2, float_buffer=True)
    missing.source = 'FILE'
    missing.filepath = "/nonexistent/vxpg/sky.exr"
    env.image = missing
    msb.camera((0, 0, 0), (1, 0, 0))
    ex = export_depsgraph(bpy.context.evaluated_depsgraph_get(), 8, 8)
    assert any("sky.exr" in w and "not found" in w for w in ex.report.warnings), ex.report.warnings
    np.testing.assert_allclose(ex.scene.world_emitted(f32([[1, 0, 0], [0, 0, 1]])), [[2, 0, 2]] * 2)
    # No image at all: the same fallback (Cycles renders magenta too).
    env.image = None
    ex = export_depsgraph(bpy.context.evaluated_depsgraph_get(), 8, 8)
    assert any("has no image" in w for w in ex.report.warnings), ex.report.warnings
    np.testing.assert_allclose(ex.scene.world_emitted(f32([[0, 1, 0]])), [[2, 0, 2]])


def test_unsupported_world_setups_warn(empty_scene):
    scene = empty_scene
    scene.world = bpy.data.worlds.new("W")
    msb.set_world(1.0)
    px = np.ones((4, 8, 4), np.float32) * np.float32([0.2, 0.4, 0.6, 1.0])
    env = hdri_world(scene, px, "Cubic", rotation=(0.0, 0.0, 0.5))
    mp = env.inputs["Vector"].links[0].from_node
    mp.inputs["Location"].default_value = (1.0, 0.0, 0.0)
    mp.inputs["Scale"].default_value = (1.0, 2.0, 1.0)
    scn, report = exported_world(scene)
    text = " | ".join(report.warnings)
    assert "Cubic interpolation" in text and "location is ignored" in text and "non-uniform" in text, text
    assert scn.has_world_texture
    np.testing.assert_allclose(scn.world_emitted(f32([[0, 0, 1]])), [[0.2, 0.4, 0.6]], rtol=1e-6)
    # Mirror ball: the image's average colour, warned.
    env.projection = 'MIRROR_BALL'
    scn, report = exported_world(scene)
    assert any("mirror ball" in w for w in report.warnings), report.warnings
    assert not scn.has_world_texture
    np.testing.assert_allclose(scn.world_emitted(f32([[0, 0, 1]])), [[0.2, 0.4, 0.6]], rtol=1e-6)
    # Sky Texture: a constant (the world's viewport colour), warned as an approximation.
    nt = scene.world.node_tree
    sky = nt.nodes.new("ShaderNodeTexSky")
    nt.links.new(sky.outputs["Color"], nt.nodes["Background"].inputs["Color"])
    scene.world.color = (0.3, 0.2, 0.1)
    scn, report = exported_world(scene)
    assert any("Sky Texture is approximated" in w for w in report.warnings), report.warnings
    np.testing.assert_allclose(scn.world_emitted(f32([[0, 0, 1]])), [[0.3, 0.2, 0.1]], rtol=1e-6)
