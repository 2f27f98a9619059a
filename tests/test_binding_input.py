"""The binding's parsers under random input: material, graph, light, camera and settings dicts and
mesh arrays of every shape and type, built from the keys the parsers read with hostile values
(NaN, inf, huge, wrong types, wrong lengths, out-of-range indices). Each must either be taken or
refused with a Python exception; whatever is taken must then commit and render a few pixels.
A crash here kills the test process (the native fuzz targets cover the core below the binding)."""
import math

import numpy as np
import pytest

import vxpg_core

CASES = 2000
ODD = [0, 1, -1, 2, 3, 7, 255, 256, 300, 32767, 32768, 70000, -70000, 2 ** 31, 2 ** 63, 0.5, -0.0, 1e20, -1e20,
       1e38, 1e39, math.nan, math.inf, -math.inf, 1e-45, "", "x", "POINT", None, True, [], [1, 2], [0.5, 0.5, 0.5],
       [math.nan] * 3, [1e39] * 4, {}, {"ref": 0}, {"ref": 1}, {"ref": 99}, {"ref": -5}, {"ref": "a"}, b"\x00"]
CLOSURE_KEYS = ["kind", "weight", "base", "metallic", "roughness", "ior", "transmission", "multiscatter",
                "specular_tint", "coat_weight", "coat_roughness", "coat_ior", "coat_tint", "anisotropic",
                "aniso_rotation", "tangent"]
KINDS = ["principled", "diffuse", "glossy", "glass"]
OPS = list(vxpg_core._core.graph_modes()["ops"])
LIGHT_KEYS = ["type", "L", "pos", "axis_u", "axis_v", "n", "radius", "cos_spread", "spot_cos", "spot_smooth",
              "visible_camera"]
LIGHT_TYPES = ["POINT", "SPOT", "SUN", "RECT", "ELLIPSE", "AREA"]
ALLOWED = (ValueError, TypeError, RuntimeError, KeyError, IndexError, OverflowError)


def odd(rng):
    return ODD[rng.integers(len(ODD))]


ODD_RATE = [0.0]  # per case: 0 (a well-formed scene) or 8 % of values odd


def value(rng, good):
    """A sane value (good()) or, at this case's rate, an odd one."""
    return odd(rng) if rng.random() < ODD_RATE[0] else good()


def closure(rng, nodes):
    d = {"kind": value(rng, lambda: KINDS[rng.integers(len(KINDS))])}
    for k in rng.choice(CLOSURE_KEYS[1:], rng.integers(0, 6), replace=False):
        d[k] = value(rng, lambda: [float(x) for x in rng.random(3)] if k.endswith(("base", "tint")) else
                     bool(rng.random() < 0.5) if k == "multiscatter" else
                     {"ref": int(rng.integers(0, nodes))} if nodes and rng.random() < 0.2 else float(rng.random()))
    return d


def graph(rng):
    nodes = []
    for i in range(int(rng.integers(0, 12))):
        n = {"op": value(rng, lambda: OPS[rng.integers(len(OPS))])}
        if rng.random() < 0.7:
            n["in"] = value(rng, lambda: [int(x) for x in rng.integers(-1, i + (2 if rng.random() < 0.1 else 0),
                                                                        rng.integers(0, 6))])
        if rng.random() < 0.7:
            n["p"] = value(rng, lambda: [float(x) for x in rng.standard_normal(rng.integers(0, 13))])
        if rng.random() < 0.5:
            n["mode"] = value(rng, lambda: int(rng.integers(-3, 70000) if rng.random() < 0.3 else rng.integers(0, 8)))
        n["tex"] = value(rng, lambda: 0)
        nodes.append(n)
    return {"nodes": nodes, "luts": value(rng, lambda: [[float(x) for x in rng.random(4 * rng.integers(2, 6))]])}


def material(rng):
    g = graph(rng) if rng.random() < 0.6 else None
    nodes = len(g["nodes"]) if g else 0
    side = {"closures": [closure(rng, nodes) for _ in range(rng.integers(0, 3))]}
    for k in ("emission", "transparency", "normal"):
        if nodes and rng.random() < 0.3:
            side[k] = value(rng, lambda: {"ref": int(rng.integers(0, nodes))})
    d = {"front": value(rng, lambda: side)}
    if rng.random() < 0.3:
        d["back"] = value(rng, lambda: side)
    if g is not None:
        d["graph"] = value(rng, lambda: g)
    if rng.random() < 0.2:
        d["emission_sampling"] = value(rng, lambda: "FRONT")
    return d


def light(rng):
    d = {"type": LIGHT_TYPES[rng.integers(len(LIGHT_TYPES) - 1)]} if not ODD_RATE[0] else {}
    for k in rng.choice(LIGHT_KEYS, rng.integers(0, len(LIGHT_KEYS)), replace=False):
        d[k] = value(rng, lambda: LIGHT_TYPES[rng.integers(len(LIGHT_TYPES))] if k == "type" else
                     [float(x) for x in rng.standard_normal(3)] if k in ("L", "pos", "axis_u", "axis_v", "n") else
                     bool(rng.random() < 0.5) if k == "visible_camera" else float(rng.random()))
    return d


def mesh_arrays(rng):
    nv, nt = int(rng.integers(0, 12)), int(rng.integers(0, 12))
    P = rng.standard_normal((nv, 3)).astype(np.float32)
    if nv and rng.random() < 0.3:
        P[rng.integers(0, nv, 2)] = rng.choice([np.nan, np.inf, 1e38])
    tri = rng.integers(0, nv + 3, (nt, 3)).astype(np.uint32)
    kw = {}
    if rng.random() < 0.4:
        kw["uvs"] = rng.random((int(rng.integers(0, 3 * nt + 4)), 2)).astype(np.float32)
    if rng.random() < 0.4:
        kw["material_slots"] = rng.integers(-3, 5, int(rng.integers(0, nt + 3))).astype(np.int32)
    if rng.random() < 0.2:
        P = P.astype(np.float64)  # wrong dtype: refused
    return P, tri, kw


def attempt(fn, *a, **kw):
    try:
        return fn(*a, **kw)
    except ALLOWED:
        return None


@pytest.mark.parametrize("seed", range(4))
def test_random_binding_input_is_taken_or_refused(seed):
    rng = np.random.default_rng(seed)
    taken = refused = rendered = 0
    for case in range(CASES // 4):
        ODD_RATE[0] = 0.08 if case % 2 else 0.0
        scn = vxpg_core.Scene()
        lut = [i / 255 for i in range(256)]
        scn.add_image(np.full((2, 2, 4), 128, np.uint8), lut)
        mats = [m for m in (attempt(scn.add_material, material(rng)) for _ in range(2)) if m is not None]
        taken += len(mats)
        refused += 2 - len(mats)
        P, tri, kw = mesh_arrays(rng)
        mid = attempt(scn.add_mesh, P, tri, **kw)
        if mid is not None:
            hi = max(len(mats), 1) + (2 if ODD_RATE[0] else 0)  # no material: commit adds a default (id 0)
            slots = [int(x) for x in rng.integers(-1 if ODD_RATE[0] else 0, hi, 2)]
            attempt(scn.add_instance, mid, np.eye(4, dtype=np.float32), slots)
        attempt(scn.add_light, light(rng))
        cam = {"cam_to_world": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 4], [0, 0, 0, 1]],
               "inv_proj": np.linalg.inv(np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1.002, -0.2002],
                                                   [0, 0, -1, 0]])).tolist(), "width": 4, "height": 4}
        if rng.random() < 0.3:
            cam[str(rng.choice(["width", "height", "clip_start", "ortho", "inv_proj"]))] = odd(rng)
        attempt(scn.set_camera, cam)
        if attempt(scn.commit) is None:  # commit returns None when it succeeds, too
            pass
        settings = {"max_bounces": 2, "guiding": bool(rng.random() < 0.5), "guiding_resolution": 8}
        if rng.random() < 0.4:
            settings[str(rng.choice(["max_bounces", "seed", "filter_width", "guiding_resolution", "filter_type",
                                     "adaptive_threshold", "bogus_key"]))] = odd(rng)
        r = attempt(vxpg_core.Renderer, scn, settings, 1)
        if r is not None and attempt(r.render, 1, 0.0, 1, None) is not None:
            rendered += 1
    # every path was exercised: materials taken and refused, scenes rendered
    assert taken > 0 and refused > 0 and rendered > CASES // 16, (taken, refused, rendered)
