"""Chi-square tests of the BSDF and light samplers against their pdfs (after Mitsuba 3's
ChiSquareTest): sampled directions are histogrammed on a (z = cos theta, phi) grid over the whole
sphere, the expected count of each cell is n times the pdf integrated over the cell (Gauss-Legendre
product rule for the smooth BSDF pdfs; midpoint rule, refined on the outline, for area lights; the
edge of cone-shaped lights is made a cell boundary), cells with an expected count below 5 are
pooled, and the chi-square p-value must exceed a significance level that is Sidak-corrected for the
number of chi-square cases in this file.

Samples that fail (BSDF 'ok' = 0, light pdf 0) are missing probability mass: expected counts are
n * integral(pdf) over the cell (never renormalised), and the pdf's integral over the sphere must
equal the fraction of successful samples."""
import functools
import math

import numpy as np
import pytest
from scipy import stats

import vxpg_core as vx

N_SAMPLES = 200_000
MIN_EXPECTED = 5.0
SIGNIFICANCE = 0.01
IDENTITY = np.eye(4).tolist()
CAMERA = {"cam_to_world": IDENTITY, "inv_proj": IDENTITY, "width": 8, "height": 8}


# --------------------------------------------------------------------------------------------
# Geometry helpers
# --------------------------------------------------------------------------------------------

def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def sph(theta_deg, phi_deg=0.0):
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return [math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)]


def frame(axis):
    """3x3 matrix whose columns (s, t, n) form an orthonormal basis with n = axis."""
    n = unit(axis)
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    s = unit(np.cross(a, n))
    return np.stack([s, np.cross(n, s), n], axis=1)


def f32(a):
    return np.ascontiguousarray(a, dtype=np.float32)


def edges(n_coarse, lo=-1.0, hi=1.0, fine=None):
    """Sorted bin edges: n_coarse uniform bins on [lo, hi], refined by (a, b, k) = k uniform bins
    on [a, b]."""
    e = [np.linspace(lo, hi, n_coarse + 1)]
    for a, b, k in fine or ():
        e.append(np.linspace(max(a, lo), min(b, hi), k + 1))
    e = np.unique(np.concatenate(e))
    keep = np.concatenate([[True], np.diff(e) > 1e-9])
    return e[keep]


class Grid:
    """(z, phi) grid over the whole sphere in the frame R (columns s, t, n)."""

    def __init__(self, z_edges, phi_edges, R=np.eye(3), ires=6, rule="gauss"):
        self.z, self.phi, self.R, self.ires, self.rule = np.asarray(z_edges), np.asarray(phi_edges), R, ires, rule
        self.shape = (len(self.z) - 1, len(self.phi) - 1)

    @staticmethod
    def _rule(k, rule):
        if rule == "gauss":
            return np.polynomial.legendre.leggauss(k)
        return (2 * np.arange(k) + 1) / k - 1, np.full(k, 2 / k)

    def _nodes(self, iz, ip, k, rule):
        """k x k nodes of the cells (iz, ip): world directions and weights (dz dphi)."""
        x, w = self._rule(k, rule)
        z0, z1, p0, p1 = self.z[iz], self.z[iz + 1], self.phi[ip], self.phi[ip + 1]
        Z = ((z0 + z1) / 2)[:, None, None] + ((z1 - z0) / 2)[:, None, None] * x[None, :, None]
        P = ((p0 + p1) / 2)[:, None, None] + ((p1 - p0) / 2)[:, None, None] * x[None, None, :]
        W = ((z1 - z0) * (p1 - p0) / 4)[:, None, None] * (w[:, None] * w[None, :])[None]
        Z, P = np.broadcast_arrays(Z, P)
        r = np.sqrt(np.maximum(0.0, 1 - Z * Z))
        local = np.stack([r * np.cos(P), r * np.sin(P), Z], axis=-1).reshape(-1, 3)
        return local @ self.R.T, W.reshape(-1)

    def _integrate(self, fn, iz, ip, k, rule):
        d, w = self._nodes(iz, ip, k, rule)
        v = np.asarray(fn(d), dtype=np.float64).reshape(len(d), -1)
        v = v.reshape(len(iz), k * k, -1)
        return (v * w.reshape(len(iz), k * k, 1)).sum(axis=1), v[:, :, 0]

    def cell_integrals(self, fn, refine=0):
        """Integral of fn (directions (m, 3) -> values (m,) or (m, c)) over every cell, shape
        (nz, nphi, c): a Gauss-Legendre product rule (smooth integrands) or a midpoint rule
        (self.rule). With refine = k, the cells on the outline of fn's first column's support
        (some nodes zero, some not) and their neighbours are integrated again with a k x k
        midpoint rule: that is where the integrand jumps (area lights' edges)."""
        nz, nphi = self.shape
        iz, ip = [a.ravel() for a in np.meshgrid(np.arange(nz), np.arange(nphi), indexing="ij")]
        out, first = self._integrate(fn, iz, ip, self.ires, self.rule)
        if refine:
            pos = first > 0
            edge = (pos.any(axis=1) & ~pos.all(axis=1)).reshape(nz, nphi)
            ring = edge | np.roll(edge, 1, axis=1) | np.roll(edge, -1, axis=1)
            grown = ring.copy()
            grown[1:] |= ring[:-1]
            grown[:-1] |= ring[1:]
            sel = np.flatnonzero(grown.ravel())
            if len(sel):
                out[sel] = self._integrate(fn, iz[sel], ip[sel], refine, "midpoint")[0]
        return out.reshape(nz, nphi, -1)

    def histogram(self, dirs):
        local = unit(np.asarray(dirs, dtype=np.float64)) @ self.R
        z = np.clip(local[:, 2], -1, 1)
        phi = np.mod(np.arctan2(local[:, 1], local[:, 0]), 2 * np.pi)
        iz = np.clip(np.searchsorted(self.z, z, side="right") - 1, 0, self.shape[0] - 1)
        ip = np.clip(np.searchsorted(self.phi, phi, side="right") - 1, 0, self.shape[1] - 1)
        return np.bincount(iz * self.shape[1] + ip, minlength=self.shape[0] * self.shape[1]).reshape(self.shape)


def uniform_grid(nz=64, nphi=128, R=np.eye(3), ires=10):
    return Grid(edges(nz), edges(nphi, 0, 2 * np.pi), R, ires)


def cone_grid(axis, half_angle, exact_cone=False, ires=8, nz_fine=40, nphi=64):
    """Grid in a frame around axis, refined in z over the cone of half_angle (and a margin). With
    exact_cone the light covers exactly that cone, whose edge is then made a cell boundary."""
    zc = math.cos(min(math.pi, 1.3 * half_angle + 0.02))
    z = edges(16, fine=[(zc, 1.0, nz_fine)])
    if exact_cone:
        z = np.unique(np.concatenate([z[np.abs(z - math.cos(half_angle)) > 1e-4], [math.cos(half_angle)]]))
    return Grid(z, edges(nphi, 0, 2 * np.pi), frame(axis), ires, rule="gauss" if exact_cone else "midpoint")


# --------------------------------------------------------------------------------------------
# Chi-square statistic with pooling (mitsuba.math.chi2)
# --------------------------------------------------------------------------------------------

def chi2_pooled(obs, exp, pool_threshold=MIN_EXPECTED):
    """Chi-square statistic and degrees of freedom; cells with an expected count below the threshold
    are pooled (in increasing order of expected count) until the pool reaches it."""
    obs, exp = np.asarray(obs, float).ravel(), np.asarray(exp, float).ravel()
    nonzero = exp > 0  # counts where the pdf is zero are bounded separately (check_chi2)
    obs, exp = obs[nonzero], exp[nonzero]
    order = np.argsort(exp, kind="stable")
    obs, exp = obs[order], exp[order]
    big = exp >= pool_threshold
    chsq = float(np.sum((obs[big] - exp[big]) ** 2 / exp[big]))
    dof = int(big.sum())
    p_obs = p_exp = 0.0
    for o, e in zip(obs[~big], exp[~big]):
        p_obs += o
        p_exp += e
        if p_exp >= pool_threshold:
            chsq += (p_obs - p_exp) ** 2 / p_exp
            dof += 1
            p_obs = p_exp = 0.0
    if p_exp > 0:
        chsq += (p_obs - p_exp) ** 2 / p_exp
        dof += 1
    return chsq, dof - 1


def sidak(alpha, n_tests):
    return 1 - (1 - alpha) ** (1.0 / n_tests)


def check_chi2(hist, expected, n, alpha, label):
    """Mitsuba-style acceptance: no (appreciable) counts where the pdf is zero, p-value > alpha."""
    zero = expected <= 0
    stray = int(hist[zero].sum())
    assert stray <= max(5, 1e-4 * n), f"{label}: {stray} samples in cells where the pdf is zero"
    chsq, dof = chi2_pooled(hist, expected)
    assert dof >= 1, f"{label}: not enough cells ({dof} degrees of freedom)"
    p = stats.chi2.sf(chsq, dof)
    assert p > alpha, f"{label}: chi2 = {chsq:.1f} for {dof} dof, p = {p:.3g} <= {alpha:.3g}"
    return p


# --------------------------------------------------------------------------------------------
# BSDF cases
# --------------------------------------------------------------------------------------------

def closure(kind, **kw):
    c = {"kind": kind, "weight": 1.0, "base": (0.8, 0.8, 0.8), "roughness": 0.5, "ior": 1.5,
         "metallic": 0.0, "transmission": 0.0}
    c.update(kw)
    return c


def side(*closures):
    return {"closures": list(closures), "emission": (0.0, 0.0, 0.0)}


BASE = (0.8, 0.6, 0.4)
BSDF_CASES = {
    "diffuse": (side(closure("diffuse", base=BASE)), sph(30, 20)),
    "glossy_r0.3": (side(closure("glossy", base=BASE, roughness=0.3)), sph(40, 35)),
    "glossy_r0.7": (side(closure("glossy", base=BASE, roughness=0.7)), sph(60, -50)),
    "plastic_r0.2_30deg": (side(closure("principled", base=BASE, roughness=0.2)), sph(30, 10)),
    "plastic_r0.2_80deg": (side(closure("principled", base=BASE, roughness=0.2)), sph(80, 10)),
    "plastic_r0.6_30deg": (side(closure("principled", base=BASE, roughness=0.6)), sph(30, 100)),
    "plastic_r0.6_80deg": (side(closure("principled", base=BASE, roughness=0.6)), sph(80, 100)),
    "metal_r0.4": (side(closure("principled", base=(0.9, 0.6, 0.3), roughness=0.4, metallic=1.0)), sph(45, 60)),
    "glass_r0.3_outside": (side(closure("glass", base=(1, 1, 1), roughness=0.3, ior=1.5)), sph(35, 15)),
    "glass_r0.3_inside": (side(closure("glass", base=(1, 1, 1), roughness=0.3, ior=1.5)), sph(150, 15)),
    # anisotropic GGX (tangent = the frame's x axis in these hooks)
    "metal_aniso_0.8": (side(closure("principled", base=(0.9, 0.6, 0.3), roughness=0.5, metallic=1.0,
                                     anisotropic=0.8)), sph(50, 30)),
    "glossy_aniso_0.5": (side(closure("glossy", base=BASE, roughness=0.4, anisotropic=0.5)), sph(35, 70)),
    "plastic_aniso_coat": (side(closure("principled", base=BASE, roughness=0.5, anisotropic=0.9, coat_weight=1.0,
                                        coat_roughness=0.2)), sph(60, -40)),
    "mix_diffuse_glossy": (side(closure("diffuse", weight=0.5, base=BASE),
                                closure("glossy", weight=0.5, base=(0.9, 0.9, 0.9), roughness=0.4)), sph(50, -20)),
}
N_CHI2_CASES = None  # BSDF + light chi-square cases, set once the light cases are defined


@functools.lru_cache(maxsize=None)
def bsdf_run(name):
    sd, wo = BSDF_CASES[name]
    rng = np.random.default_rng(1 + list(BSDF_CASES).index(name))
    u = f32(rng.random((N_SAMPLES, 3)))
    s = vx.bsdf_sample(sd, wo, u)
    grid = uniform_grid()

    def pdf_and_f(d):
        e = vx.bsdf_eval(sd, wo, f32(d))
        return np.concatenate([e["pdf"][:, None], e["f"]], axis=1)

    cells = grid.cell_integrals(pdf_and_f)
    return {"sample": s, "grid": grid, "pdf_cells": cells[..., 0], "f_integral": cells[..., 1:].reshape(-1, 3).sum(axis=0)}


@pytest.mark.parametrize("name", list(BSDF_CASES))
def test_bsdf_chi2(name):
    r = bsdf_run(name)
    s, grid = r["sample"], r["grid"]
    ok = s["ok"] == 1
    assert not np.any(s["flags"][ok] & 8), "a rough lobe produced singular samples"
    hist = grid.histogram(s["wi"][ok])
    check_chi2(hist, N_SAMPLES * r["pdf_cells"], N_SAMPLES, sidak(SIGNIFICANCE, N_CHI2_CASES), name)


@pytest.mark.parametrize("name", list(BSDF_CASES))
def test_bsdf_pdf_integral(name):
    """integral of pdf over the sphere <= 1, and = fraction of successful samples."""
    r = bsdf_run(name)
    total = r["pdf_cells"].sum()
    frac_ok = r["sample"]["ok"].mean()
    assert total <= 1 + 3e-3, f"integral of pdf = {total:.5f} > 1"
    sigma = math.sqrt(max(frac_ok * (1 - frac_ok), 1 / N_SAMPLES) / N_SAMPLES)
    assert abs(total - frac_ok) < 5 * sigma + 3e-3, f"integral of pdf {total:.5f} vs fraction of successful samples {frac_ok:.5f}"


@pytest.mark.parametrize("name", list(BSDF_CASES))
def test_bsdf_eval_matches_sample(name):
    sd, wo = BSDF_CASES[name]
    r = bsdf_run(name)
    s = r["sample"]
    ok = s["ok"] == 1
    assert ok.mean() > 0.8
    wi = f32(s["wi"][ok])
    e = vx.bsdf_eval(sd, wo, wi)
    assert np.all(s["pdf"][ok] > 0) and np.all(np.isfinite(s["weight"][ok]))
    np.testing.assert_allclose(s["pdf"][ok], e["pdf"], rtol=1e-4, err_msg="sample pdf != eval pdf")
    np.testing.assert_allclose(s["weight"][ok], e["f"] / e["pdf"][:, None], rtol=1e-4, atol=1e-6,
                               err_msg="sample weight != eval f / eval pdf")
    # Unbiasedness of the sampler as an estimator of the directional albedo integral(f |cos|).
    wgt = np.where(ok[:, None], s["weight"], 0.0).astype(np.float64)
    mean, se = wgt.mean(axis=0), wgt.std(axis=0) / math.sqrt(N_SAMPLES)
    ref = r["f_integral"]
    assert np.all(np.abs(mean - ref) < 5 * se + 3e-3 * ref + 1e-4), f"E[weight] {mean} vs integral of f {ref}"
    if not any(c["kind"] == "glass" for c in sd["closures"]):
        assert np.all(ref <= 1 + 3e-3), f"reflection-only BSDF with albedo {ref} > 1"


# --------------------------------------------------------------------------------------------
# Singular BSDFs
# --------------------------------------------------------------------------------------------

def fresnel_dielectric(cos_i, eta):
    if cos_i < 0:
        eta, cos_i = 1 / eta, -cos_i
    sin2_t = (1 - cos_i ** 2) / eta ** 2
    if sin2_t >= 1:
        return 1.0
    cos_t = math.sqrt(1 - sin2_t)
    rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return (rs * rs + rp * rp) / 2


@pytest.mark.parametrize("theta", [35.0, 70.0, 150.0, 140.0, 130.0])  # > 90: from inside; 130: total internal reflection
def test_smooth_glass_fresnel_split(theta):
    base = (0.9, 0.7, 0.5)
    sd = side(closure("glass", base=base, roughness=0.0, ior=1.5))
    wo = np.array(sph(theta, 25))
    rng = np.random.default_rng(int(theta))
    n = N_SAMPLES
    s = vx.bsdf_sample(sd, list(wo), f32(rng.random((n, 3))))
    F = fresnel_dielectric(wo[2], 1.5)
    ok = s["ok"] == 1
    assert ok.all()
    assert np.all(s["flags"] & 8), "smooth glass must only produce singular samples"
    trans = (s["flags"] & 4) != 0
    refl = ~trans
    frac = refl.mean()
    sigma = math.sqrt(max(F * (1 - F), 1 / n) / n)
    assert abs(frac - F) < 5 * sigma, f"reflected fraction {frac:.5f}, Fresnel {F:.5f}"
    np.testing.assert_allclose(s["weight"], np.broadcast_to(base, (n, 3)), rtol=1e-5)
    np.testing.assert_allclose(s["pdf"][refl], F, rtol=1e-4)
    np.testing.assert_allclose(s["pdf"][trans], 1 - F, rtol=1e-4)
    mirror = np.array([-wo[0], -wo[1], wo[2]])
    np.testing.assert_allclose(s["wi"][refl], np.broadcast_to(mirror, (refl.sum(), 3)), atol=1e-5)
    if trans.any():
        # Snell: tangential component scales by -1/eta_rel, wi on the other side.
        eta = 1.5 if wo[2] > 0 else 1 / 1.5
        wt = np.array([-wo[0] / eta, -wo[1] / eta, 0.0])
        wt[2] = -math.copysign(math.sqrt(1 - wt[0] ** 2 - wt[1] ** 2), wo[2])
        np.testing.assert_allclose(s["wi"][trans], np.broadcast_to(wt, (trans.sum(), 3)), atol=1e-5)
    e = vx.bsdf_eval(sd, list(wo), f32(s["wi"][:1000]))
    assert np.all(e["f"] == 0) and np.all(e["pdf"] == 0), "eval must not see delta lobes"


def test_smooth_metal_mirror():
    base = (0.9, 0.6, 0.3)
    sd = side(closure("principled", base=base, roughness=0.0, metallic=1.0))
    wo = np.array(sph(50, -30))
    rng = np.random.default_rng(7)
    s = vx.bsdf_sample(sd, list(wo), f32(rng.random((10_000, 3))))
    assert np.all(s["ok"] == 1)
    assert np.all(s["flags"] == (2 | 8))
    np.testing.assert_array_equal(s["wi"], np.broadcast_to(f32([-wo[0], -wo[1], wo[2]]), s["wi"].shape))
    schlick = np.array(base) + (1 - np.array(base)) * (1 - wo[2]) ** 5
    np.testing.assert_allclose(s["weight"], np.broadcast_to(schlick, s["weight"].shape), rtol=1e-5)


def test_compiled_albedo_tables_match_their_integration():
    """The multiscatter / layering albedo tables are compiled in (microfacet_albedo_data.inc):
    they must be what integrating the current GGX sampling gives, else the energy compensation
    is silently that of another BSDF. Regenerate with tools/gen_albedo_tables.py."""
    compiled = dict(vx._core._albedo_tables(integrate=False))
    fresh = dict(vx._core._albedo_tables(integrate=True))
    assert compiled.keys() == fresh.keys() == {"E", "E_avg", "D_ss", "F_avg", "G_out", "G_in"}
    for name, values in fresh.items():
        assert len(compiled[name]) == len(values), name
        # Float rounding of the integration (another sincos, FMA contraction) moves entries by up
        # to ~5e-6; a changed BSDF or integration by far more.
        np.testing.assert_allclose(compiled[name], values, atol=2e-5, rtol=0, err_msg=name)
    assert min(fresh["E"]) < 0.9 and max(fresh["G_out"]) > 0.5  # not a table of zeros or ones


# --------------------------------------------------------------------------------------------
# Lights
# --------------------------------------------------------------------------------------------

def make_scene(lights=(), world=None, triangles=None, emission_sampling="BOTH", light_tree=True):
    s = vx.Scene()
    s.use_light_tree = light_tree
    for l in lights:
        s.add_light(l)
    if world is not None:
        s.set_world(list(world))
    if triangles is not None:
        mid = s.add_material({"front": {"closures": [], "emission": TRI_L},
                              "emission_sampling": emission_sampling})
        tri = np.arange(3 * len(triangles), dtype=np.uint32).reshape(-1, 3)
        m = s.add_mesh(f32(np.asarray(triangles).reshape(-1, 3)), tri)
        s.add_instance(m, np.eye(4, dtype=np.float32), [mid], 0)
    s.set_camera(CAMERA)
    s.commit()
    return s


def max_angle(p, axis, pts):
    d = unit(np.asarray(pts) - p)
    return float(np.arccos(np.clip(d @ unit(axis), -1, 1)).max())


def rect_outline(pos, au, av, ellipse=False, k=64):
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    if ellipse:
        a, b = np.cos(t), np.sin(t)
    else:
        a, b = np.clip(1.5 * np.cos(t), -1, 1), np.clip(1.5 * np.sin(t), -1, 1)
    return np.asarray(pos) + a[:, None] * np.asarray(au) + b[:, None] * np.asarray(av)


P0 = np.array([0.1, -0.2, 0.3])
SPOT_COS, SPOT_BLEND = math.cos(math.radians(30)), 0.5
SPOT_POS = np.array([0.0, 0.0, 3.0])
SPOT_AXIS = unit([0.0, 0.0, -1.0])
P_SPOT = SPOT_POS + 2.5 * unit([math.sin(math.radians(26)), 0, -math.cos(math.radians(26))])  # in the blend ring
RECT = dict(type="RECT", L=(2.0, 2.0, 2.0), pos=(0.4, 0.3, 2.0), n=(0, 0, -1), axis_u=(0.6, 0, 0), axis_v=(0, 0.35, 0))
P_GRAZE = np.array([1.3, 0.1, 1.75])  # 25 cm below the rectangle's plane, 30 cm beside it
RECT_FAR = dict(type="RECT", L=(2.0, 2.0, 2.0), pos=(0.3, -0.1, 40.0), n=(0, 0, -1), axis_u=(0.2, 0, 0),
                axis_v=(0, 0.1, 0))
ELL_N = unit([0.3, 0.2, -1])
ELL_U = 0.7 * unit(np.cross(ELL_N, [1, 0, 0]))
ELL_V = 0.4 * unit(np.cross(ELL_N, ELL_U))
ELLIPSE = dict(type="ELLIPSE", L=(1.0, 3.0, 2.0), pos=(-0.5, 0.2, 1.5), n=tuple(ELL_N), axis_u=tuple(ELL_U),
               axis_v=tuple(ELL_V))
SPHERE_C = P0 + 2.0 * unit([0.3, 0.5, 0.8])
SPHERE = dict(type="POINT", L=(3.0, 3.0, 3.0), pos=tuple(SPHERE_C), radius=0.3)
SUN_N = unit([0.3, -0.2, 1.0])
SUN_HALF = math.radians(5.0)  # Blender sun angle 10 degrees = angular diameter
TRI = np.array([[0.0, 0.0, 1.0], [1.2, 0.1, 1.1], [0.2, 0.9, 1.3]])  # normal ~ +z; P0 is behind it
TRI_L = (1.0, 0.8, 0.6)
P_TRI_FRONT = np.array([0.3, 0.4, 2.4])
P_TRI_GRAZE = np.array([1.5, 0.7, 1.05])  # just below the triangle's plane, beside it
TWO_RECT = dict(type="RECT", L=(4.0, 4.0, 4.0), pos=tuple(P0 + 2.0 * unit([-0.6, 0, 0.8])),
                n=tuple(-unit([-0.6, 0, 0.8])), axis_u=(0, 0.5, 0), axis_v=tuple(0.3 * unit([0.8, 0, 0.6])))
TWO_SPHERE_C = P0 + 2.0 * unit([0.6, 0, 0.8])


def triangle_grid(k=8, size=1.6, z=1.4, tilt=0.3):
    """k x k small triangles on a tilted square above P0, each covering half a cell (no overlap)."""
    tris = []
    for i in range(k):
        for j in range(k):
            x0, y0 = -size / 2 + size * i / k, -size / 2 + size * j / k
            h = size / k
            q = [(x0, y0), (x0 + h, y0), (x0, y0 + h)]
            tris.append([(x, y, z + tilt * x) for x, y in q])
    return np.asarray(tris, np.float64)


TRI_GRID = triangle_grid()
TRI_GRID_C = TRI_GRID.reshape(-1, 3).mean(0)
N_TREE = unit([0.4, -0.3, 1.0])


def light_cases():
    sph_half = math.asin(0.3 / 2.0)
    return {
        "sphere": (lambda: make_scene([SPHERE]), P0, lambda: cone_grid(SPHERE_C - P0, sph_half, exact_cone=True)),
        "spot_sphere_blend": (
            lambda: make_scene([dict(type="SPOT", L=(5.0, 4.0, 3.0), pos=tuple(SPOT_POS), radius=0.2, n=tuple(SPOT_AXIS),
                                     spot_cos=SPOT_COS, spot_smooth=(1 - SPOT_COS) * SPOT_BLEND)]),
            P_SPOT, lambda: cone_grid(SPOT_POS - P_SPOT, math.asin(0.2 / 2.5), exact_cone=True)),
        "sun_10deg": (lambda: make_scene([dict(type="SUN", L=(2.0, 2.0, 2.0), n=tuple(SUN_N), cos_spread=math.cos(SUN_HALF))]),
                      P0, lambda: cone_grid(SUN_N, SUN_HALF, exact_cone=True)),
        "rect": (lambda: make_scene([RECT]), P0,
                 lambda: cone_grid(np.array(RECT["pos"]) - P0,
                                   max_angle(P0, np.array(RECT["pos"]) - P0, rect_outline(RECT["pos"], RECT["axis_u"], RECT["axis_v"])))),
        # Seen at a grazing angle from close by: where solid-angle sampling matters (pdf 1 / solid angle).
        "rect_grazing": (lambda: make_scene([RECT]), P_GRAZE,
                         lambda: cone_grid(np.array(RECT["pos"]) - P_GRAZE,
                                           max_angle(P_GRAZE, np.array(RECT["pos"]) - P_GRAZE,
                                                     rect_outline(RECT["pos"], RECT["axis_u"], RECT["axis_v"])))),
        # Far and small: below the solid angle where the spherical parametrisation is accurate,
        # sampled by area instead (both techniques must agree with light_pdf).
        "rect_far": (lambda: make_scene([RECT_FAR]), P0,
                     lambda: cone_grid(np.array(RECT_FAR["pos"]) - P0,
                                       max_angle(P0, np.array(RECT_FAR["pos"]) - P0,
                                                 rect_outline(RECT_FAR["pos"], RECT_FAR["axis_u"], RECT_FAR["axis_v"])))),
        "ellipse": (lambda: make_scene([ELLIPSE]), P0,
                    lambda: cone_grid(np.array(ELLIPSE["pos"]) - P0,
                                      max_angle(P0, np.array(ELLIPSE["pos"]) - P0, rect_outline(ELLIPSE["pos"], ELL_U, ELL_V, True)))),
        "triangle_both_from_behind": (lambda: make_scene(triangles=TRI, emission_sampling="BOTH"), P0,
                                      lambda: cone_grid(TRI.mean(0) - P0, max_angle(P0, TRI.mean(0) - P0, TRI))),
        "triangle_front_from_front": (lambda: make_scene(triangles=TRI, emission_sampling="FRONT"), P_TRI_FRONT,
                                      lambda: cone_grid(TRI.mean(0) - P_TRI_FRONT, max_angle(P_TRI_FRONT, TRI.mean(0) - P_TRI_FRONT, TRI))),
        # Close and grazing: area sampling's pdf would vary most across it (solid-angle sampling).
        "triangle_grazing": (lambda: make_scene(triangles=TRI, emission_sampling="BOTH"), P_TRI_GRAZE,
                             lambda: cone_grid(TRI.mean(0) - P_TRI_GRAZE, max_angle(P_TRI_GRAZE, TRI.mean(0) - P_TRI_GRAZE, TRI))),
        # 64 emissive triangles picked by the light tree from a point with a normal: the NEE
        # direction density (tree selection x solid angle) against light_pdf from the same (p, n).
        "triangle_grid_tree": (lambda: make_scene(triangles=TRI_GRID, emission_sampling="BOTH"), P0,
                               lambda: cone_grid(TRI_GRID_C - P0, max_angle(P0, TRI_GRID_C - P0, TRI_GRID.reshape(-1, 3)),
                                                 nz_fine=60, nphi=96), N_TREE),
        "world": (lambda: make_scene(world=(0.3, 0.4, 0.5)), P0, lambda: uniform_grid(48, 96, frame([0.2, 0.3, 1]), 4)),
        "two_lights": (
            lambda: make_scene([dict(type="POINT", L=(1.0, 1.0, 1.0), pos=tuple(TWO_SPHERE_C), radius=0.4), TWO_RECT],
                               light_tree=False), P0,
            lambda: Grid(edges(16, fine=[(math.cos(math.radians(60)), math.cos(math.radians(20)), 40)]),
                         edges(32, 0, 2 * np.pi, fine=[(0, 0.7, 30), (np.pi - 0.7, np.pi + 0.7, 40), (2 * np.pi - 0.7, 2 * np.pi, 30)]),
                         np.eye(3), 8, rule="midpoint")),
    }


LIGHT_CASES = light_cases()
N_CHI2_CASES = len(BSDF_CASES) + len(LIGHT_CASES)


@functools.lru_cache(maxsize=None)
def light_run(name):
    build, p, make_grid, *normal = LIGHT_CASES[name]
    n = list(normal[0]) if normal else []  # the receiver normal the light tree weighs by
    scene = build()
    rng = np.random.default_rng(100 + list(LIGHT_CASES).index(name))
    s = scene.sample_lights(list(p), f32(rng.random((N_SAMPLES, 3))), n)
    grid = make_grid()
    cells = grid.cell_integrals(lambda d: scene.light_pdf(list(p), f32(d), n), refine=0 if grid.rule == "gauss" else 32)
    return {"scene": scene, "p": p, "n": n, "sample": s, "grid": grid, "pdf_cells": cells[..., 0]}


@pytest.mark.parametrize("name", list(LIGHT_CASES))
def test_light_chi2(name):
    r = light_run(name)
    s, grid = r["sample"], r["grid"]
    good = s["pdf"] > 0
    assert good.mean() > 0.9, f"only {good.mean():.3f} of the light samples succeeded"
    assert not np.any(s["delta"][good])
    hist = grid.histogram(s["wi"][good])
    check_chi2(hist, N_SAMPLES * r["pdf_cells"], N_SAMPLES, sidak(SIGNIFICANCE, N_CHI2_CASES), name)


@pytest.mark.parametrize("name", list(LIGHT_CASES))
def test_light_pdf_integral(name):
    r = light_run(name)
    total = r["pdf_cells"].sum()
    frac_ok = (r["sample"]["pdf"] > 0).mean()
    sigma = math.sqrt(max(frac_ok * (1 - frac_ok), 1 / N_SAMPLES) / N_SAMPLES)
    assert abs(total - frac_ok) < 5 * sigma + 3e-3, f"integral of light_pdf {total:.5f} vs fraction of successful samples {frac_ok:.5f}"


@pytest.mark.parametrize("name", list(LIGHT_CASES))
def test_light_sample_pdf_matches_light_pdf(name):
    """The pdf a sample reports is the one light_pdf (what MIS uses) gives its direction (the
    lights of each case do not overlap, so the sum over lights has a single term)."""
    r = light_run(name)
    s = r["sample"]
    good = s["pdf"] > 0
    lp = r["scene"].light_pdf(list(r["p"]), f32(s["wi"][good]), r["n"])
    close = np.isclose(lp, s["pdf"][good], rtol=2e-3)
    assert close.mean() > 0.999, f"{(~close).sum()} samples with pdf != light_pdf; e.g. {s['pdf'][good][~close][:5]} vs {lp[~close][:5]}"


def smoothstep(x):
    x = min(max(x, 0.0), 1.0)
    return x * x * (3 - 2 * x)


def on_sphere(c, radius):
    return lambda q: np.abs(np.linalg.norm(q - c, axis=1) - radius) < 1e-3 * radius


def on_area(pos, n, au, av, ellipse=False):
    pos, n, au, av = (np.asarray(x, dtype=np.float64) for x in (pos, n, au, av))

    def f(q):
        d = q - pos
        a, b = d @ au / (au @ au), d @ av / (av @ av)
        inside = (a * a + b * b <= 1 + 1e-3) if ellipse else ((np.abs(a) <= 1 + 1e-4) & (np.abs(b) <= 1 + 1e-4))
        return (np.abs(d @ unit(n)) < 1e-4) & inside
    return f


def on_triangle_of(tri):
    def f(q):
        e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
        n = np.cross(e1, e2)
        d = q - tri[0]
        b1 = np.cross(d, e2) @ n / (n @ n)
        b2 = np.cross(e1, d) @ n / (n @ n)
        return (np.abs(d @ unit(n)) < 1e-4) & (b1 >= -1e-4) & (b2 >= -1e-4) & (b1 + b2 <= 1 + 1e-4)
    return f


on_triangle = on_triangle_of(TRI)


def at_infinity(q_dist):
    return q_dist >= 1e29


def spot_attenuation_at(p):
    c = unit(p - SPOT_POS) @ SPOT_AXIS
    return smoothstep((c - SPOT_COS) / ((1 - SPOT_COS) * SPOT_BLEND))


# name -> per light index: (expected Le, test of the sampled point p + wi * dist, or None: infinite)
LIGHT_GEOMETRY = {
    "sphere": {0: (SPHERE["L"], on_sphere(SPHERE_C, 0.3))},
    "spot_sphere_blend": {0: (tuple(np.array([5.0, 4.0, 3.0]) * spot_attenuation_at(P_SPOT)), on_sphere(SPOT_POS, 0.2))},
    "sun_10deg": {0: ((2.0, 2.0, 2.0), None)},
    "rect": {0: (RECT["L"], on_area(RECT["pos"], RECT["n"], RECT["axis_u"], RECT["axis_v"]))},
    "rect_grazing": {0: (RECT["L"], on_area(RECT["pos"], RECT["n"], RECT["axis_u"], RECT["axis_v"]))},
    "rect_far": {0: (RECT_FAR["L"], on_area(RECT_FAR["pos"], RECT_FAR["n"], RECT_FAR["axis_u"], RECT_FAR["axis_v"]))},
    "ellipse": {0: (ELLIPSE["L"], on_area(ELLIPSE["pos"], ELL_N, ELL_U, ELL_V, ellipse=True))},
    "triangle_both_from_behind": {0: (TRI_L, on_triangle)},
    "triangle_front_from_front": {0: (TRI_L, on_triangle)},
    "triangle_grazing": {0: (TRI_L, on_triangle)},
    "world": {0: ((0.3, 0.4, 0.5), None)},
    "triangle_grid_tree": {i: (TRI_L, on_triangle_of(TRI_GRID[i])) for i in range(len(TRI_GRID))},
    "two_lights": {0: ((1.0, 1.0, 1.0), on_sphere(TWO_SPHERE_C, 0.4)),
                   1: (TWO_RECT["L"], on_area(TWO_RECT["pos"], TWO_RECT["n"], TWO_RECT["axis_u"], TWO_RECT["axis_v"]))},
}


@pytest.mark.parametrize("name", list(LIGHT_CASES))
def test_light_sample_point_and_radiance(name):
    """Sampled points lie on the light (infinite lights: dist = inf), with its radiance (spot: the
    smooth cone attenuation towards the shading point, independent of the sampled point)."""
    if name == "spot_sphere_blend":  # the shading point is in the blend ring
        assert 0.2 < spot_attenuation_at(P_SPOT) < 0.8
    r = light_run(name)
    s, p = r["sample"], r["p"]
    good = s["pdf"] > 0
    geo = LIGHT_GEOMETRY[name]
    assert set(np.unique(s["light"][good])) <= set(geo)
    for li, (Le, on_light) in geo.items():
        sel = good & (s["light"] == li)
        assert sel.any()
        np.testing.assert_allclose(s["Le"][sel], np.broadcast_to(Le, (sel.sum(), 3)), rtol=1e-5)
        wi, dist = s["wi"][sel].astype(np.float64), s["dist"][sel].astype(np.float64)
        np.testing.assert_allclose(np.linalg.norm(wi, axis=1), 1, atol=1e-5)
        if on_light is None:
            assert np.all(at_infinity(dist))
        else:
            assert np.all((dist > 0) & np.isfinite(dist))
            q = p + wi * dist[:, None]
            hit = on_light(q)
            assert hit.all(), f"{(~hit).sum()} sampled points off the light, e.g. {q[~hit][:3]}"
    if name == "sun_10deg":
        assert np.all(s["wi"][good].astype(np.float64) @ SUN_N >= math.cos(SUN_HALF) - 1e-6)


def test_two_lights_selection_pmf():
    """Light selection is proportional to power (pi * L * area for these diffuse emitters); the
    sample pdf is the selection probability times the light's own solid-angle pdf."""
    r = light_run("two_lights")
    s, p = r["sample"], r["p"]
    assert np.all(s["pdf"] > 0)
    lum = lambda L: 0.2126 * L[0] + 0.7152 * L[1] + 0.0722 * L[2]
    power = np.array([lum((1.0, 1.0, 1.0)) * math.pi * 4 * math.pi * 0.4 ** 2,
                      lum(TWO_RECT["L"]) * math.pi * 4 * np.linalg.norm(np.cross(TWO_RECT["axis_u"], TWO_RECT["axis_v"]))])
    pmf = power / power.sum()
    n = len(s["pdf"])
    for li in (0, 1):
        sel = s["light"] == li
        frac = sel.mean()
        assert abs(frac - pmf[li]) < 5 * math.sqrt(pmf[li] * (1 - pmf[li]) / n), f"light {li}: chosen {frac:.4f}, pmf {pmf[li]:.4f}"
        if li == 0:
            d = np.linalg.norm(TWO_SPHERE_C - p)
            own = np.full(sel.sum(), 1 / (2 * math.pi * (1 - math.sqrt(1 - (0.4 / d) ** 2))))
        else:  # rectangles are sampled uniformly in the solid angle they subtend
            own = np.full(sel.sum(), 1 / rect_solid_angle(p, TWO_RECT))
        np.testing.assert_allclose(s["pdf"][sel], pmf[li] * own, rtol=2e-3)


def triangle_solid_angle(p, tri):
    """Van Oosterom and Strackee's formula, in float64."""
    a, b, d = (np.asarray(v, np.float64) - p for v in tri)
    la, lb, ld = (np.linalg.norm(x) for x in (a, b, d))
    num = abs(a @ np.cross(b, d))
    return 2 * math.atan2(num, la * lb * ld + (a @ b) * ld + (a @ d) * lb + (b @ d) * la)


def rect_solid_angle(p, rect):
    """Solid angle of a rectangle light from p: two triangles by Van Oosterom and Strackee's formula."""
    c, u, v = (np.asarray(rect[k], np.float64) for k in ("pos", "axis_u", "axis_v"))
    q = [c - u - v, c + u - v, c + u + v, c - u + v]

    return triangle_solid_angle(p, (q[0], q[1], q[2])) + triangle_solid_angle(p, (q[0], q[2], q[3]))


@pytest.mark.parametrize("case", ["rect", "rect_grazing"])
def test_rect_pdf_is_uniform_in_solid_angle(case):
    """Near rectangles: every sample's pdf is 1 / solid angle (computed here independently);
    the far one (below 1e-4 sr) keeps area sampling's r^2 / (cos A)."""
    r = light_run(case)
    s, p = r["sample"], r["p"]
    good = s["pdf"] > 0
    np.testing.assert_allclose(s["pdf"][good], 1 / rect_solid_angle(p, RECT), rtol=2e-3)
    far = light_run("rect_far")
    fs, fp = far["sample"], far["p"]
    ok = fs["pdf"] > 0
    assert rect_solid_angle(fp, RECT_FAR) < 1e-4
    wi, dist = fs["wi"][ok].astype(np.float64), fs["dist"][ok].astype(np.float64)
    area = 4 * np.linalg.norm(np.cross(RECT_FAR["axis_u"], RECT_FAR["axis_v"]))
    np.testing.assert_allclose(fs["pdf"][ok], dist ** 2 / (np.abs(wi @ np.asarray(RECT_FAR["n"])) * area), rtol=2e-3)


def test_triangle_pdf_is_uniform_in_solid_angle_near_its_plane():
    """From a point almost in an emissive triangle's plane (closer than a quarter of its longest
    edge) it is sampled by solid angle (spherical_triangle.h): every sample's pdf is 1 / solid
    angle, computed here independently. From farther off (P0, and the small triangles of the
    grid) area sampling's r^2 / (|cos| A), times the tree's pmf."""
    r = light_run("triangle_grazing")
    s, p = r["sample"], r["p"]
    good = s["pdf"] > 0
    assert good.mean() > 0.99
    np.testing.assert_allclose(s["pdf"][good], 1 / triangle_solid_angle(p, TRI), rtol=2e-3)
    off = light_run("triangle_both_from_behind")
    os_ = off["sample"]
    ok = os_["pdf"] > 0
    wi, dist = os_["wi"][ok].astype(np.float64), os_["dist"][ok].astype(np.float64)
    n = np.cross(TRI[1] - TRI[0], TRI[2] - TRI[0])
    area = 0.5 * np.linalg.norm(n)
    np.testing.assert_allclose(os_["pdf"][ok], dist ** 2 / (np.abs(wi @ n) / (2 * area) * area), rtol=2e-3)
    far = light_run("triangle_grid_tree")
    fs = far["sample"]
    ok = fs["pdf"] > 0
    wi, dist = fs["wi"][ok].astype(np.float64), fs["dist"][ok].astype(np.float64)
    q = far["p"] + wi * dist[:, None]
    on = np.stack([on_triangle_of(t)(q) for t in TRI_GRID], axis=1)  # each sample's triangle
    assert np.all(on.any(axis=1))
    idx = np.argmax(on, axis=1)
    tri = TRI_GRID[idx]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(nrm, axis=1)
    cos = np.abs(np.sum(wi * nrm, axis=1)) / (2 * area)
    pmf = np.asarray(far["scene"].light_selection_pmf(list(far["p"]), list(far["n"])), np.float64)
    np.testing.assert_allclose(fs["pdf"][ok], pmf[idx] * dist ** 2 / (cos * area), rtol=2e-3)


def test_spot_outside_cone_has_no_samples():
    spot = dict(type="SPOT", L=(5.0, 4.0, 3.0), pos=tuple(SPOT_POS), radius=0.2, n=tuple(SPOT_AXIS),
                spot_cos=SPOT_COS, spot_smooth=(1 - SPOT_COS) * SPOT_BLEND)
    scene = make_scene([spot])
    p = SPOT_POS + 2.5 * unit([math.sin(math.radians(40)), 0, -math.cos(math.radians(40))])
    s = scene.sample_lights(list(p), f32(np.random.default_rng(3).random((10_000, 3))))
    assert np.all(s["pdf"] == 0) and np.all(s["Le"] == 0)


def test_triangle_front_only_from_behind_has_no_samples():
    scene = make_scene(triangles=TRI, emission_sampling="FRONT")
    rng = np.random.default_rng(4)
    s = scene.sample_lights(list(P0), f32(rng.random((20_000, 3))))
    assert np.all(s["pdf"] == 0), f"{(s['pdf'] > 0).sum()} samples of the back of a front-only emitter"
    # and MIS must not count it either: no pdf towards points of the triangle
    b = rng.random((2000, 2))
    b = np.where(b.sum(1, keepdims=True) > 1, 1 - b, b)
    q = TRI[0] + b[:, :1] * (TRI[1] - TRI[0]) + b[:, 1:] * (TRI[2] - TRI[0])
    assert np.all(scene.light_pdf(list(P0), f32(unit(q - P0))) == 0)
    # while the same emitter with BOTH is sampled from there
    both = make_scene(triangles=TRI, emission_sampling="BOTH")
    assert np.all(both.light_pdf(list(P0), f32(unit(q - P0))) > 0)
