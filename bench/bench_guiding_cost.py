"""Work weights of the adaptive guiding trial (native/cpp/guiding/adaptive.h).

The trial compares guided and unguided passes by relative variance × work, with work *counted*
(rays, guide queries, learning records) so that the decision is deterministic. This script
measures what those counts cost: it renders each sample scene unguided, with the PATH estimator
and with the PAPER estimator (non-adaptive), on one thread, and fits
    CPU-seconds = a·rays + b·guide_evals + c·records
by least squares per estimator (unguided renders shared). The weights b/a and c/a are the
constants kPath*/kPaper* in renderer.cpp. Writes bench/results/guiding_cost.md.

    build/venv313/bin/python bench/bench_guiding_cost.py [--passes 24] [--width 160]
"""
import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "bench"))

import bpy  # noqa: E402

import addon  # noqa: E402
import vxpg_core  # noqa: E402
from addon.export import export_depsgraph  # noqa: E402
from addon.final_render import settings_dict  # noqa: E402
from common import RESULTS, machine  # noqa: E402  (puts tools/ on sys.path)
from vxpg_testkit.scenes import open_sample  # noqa: E402

SCENES = ["door_ajar", "interior", "studio", "cornell_box", "glossy_spheres"]


def exported(name, width, bounces):
    scene = open_sample(name)
    p = scene.vxpg
    p.max_bounces = p.diffuse_bounces = p.glossy_bounces = bounces
    p.use_guiding = False
    p.guiding_adaptive = False
    p.filter_type = 'BOX'
    p.filter_width = 1.0
    height = max(1, width * scene.render.resolution_y // scene.render.resolution_x)
    ex = export_depsgraph(bpy.context.evaluated_depsgraph_get(), width, height)
    return ex, settings_dict(scene, p)


def measure(ex, base, passes, **over):
    s = dict(base)
    s.update(over)
    r = vxpg_core.Renderer(ex.scene, s, 1)
    st = r.render(passes, 0.0, 1, None)
    return [st["rays"], st["guide_evals"], st["guide_records"]], st["cpu_seconds"]


def fit(pairs):
    """pairs: [(unguided, guided)] measurements of the same scene. The ray cost a_s is the scene's
    own (textures, BVH depth); guide work costs the same everywhere: fit
        t_guided - a_s rays_guided = b evals + c records
    over the scenes. Returns (b, c, median a_s, relative errors of the predicted guided times)."""
    a_s = np.array([u[1] / u[0][0] for u, _ in pairs])
    X = np.array([[g[0][1], g[0][2]] for _, g in pairs], dtype=np.float64)
    y = np.array([g[1] - a * g[0][0] for (_, g), a in zip(pairs, a_s)])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    coef = np.maximum(coef, 0)
    pred = np.array([a * g[0][0] for (_, g), a in zip(pairs, a_s)]) + X @ coef
    t = np.array([g[1] for _, g in pairs])
    return coef[0], coef[1], float(np.median(a_s)), np.abs(pred - t) / t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--passes", type=int, default=64)
    ap.add_argument("--width", type=int, default=160)
    args = ap.parse_args()
    addon.register()
    t0 = time.time()
    rows = {"PATH": [], "PAPER": []}
    table = []
    for name in SCENES:
        for bounces in (1, 8):
            ex, base = exported(name, args.width, bounces)
            un = measure(ex, base, args.passes)
            line = [f"{name} {bounces}b", un]
            for est in ("PATH", "PAPER"):
                g = measure(ex, base, args.passes, guiding=True, guiding_estimator=est)
                rows[est].append((un, g))
                line.append(g)
            table.append(line)
            print(line, flush=True)
    out = ["# Work weights of the adaptive guiding trial", "",
           f"`bench/bench_guiding_cost.py --passes {args.passes} --width {args.width}`, one thread, "
           f"{machine()}; {time.time() - t0:.0f} s.", "",
           "CPU-seconds of a guided render fitted as a_s·rays + b·guide_evals + c·records, a_s the "
           "scene's own cost per ray (from its unguided render), b and c shared by all scenes (least squares "
           "over the scenes at 1 and 8 bounces, per estimator). The trial counts work as "
           "rays + (b·evals + c·records) / a with a the median a_s: a scene whose rays cost more than the "
           "median sees guide work overpriced (the trial leans to unguided there).", "",
           "| estimator | median a_s (µs per ray) | b (µs per query) | c (µs per record) | b / a | c / a | "
           "median fit error | max fit error |",
           "|---|---|---|---|---|---|---|---|"]
    for est, rs in rows.items():
        b, c, a, err = fit(rs)
        out.append(f"| {est} | {a * 1e6:.3f} | {b * 1e6:.3f} | {c * 1e6:.3f} | {b / a:.3f} | {c / a:.3f} | "
                   f"{np.median(err) * 100:.1f} % | {err.max() * 100:.1f} % |")
    out += ["", "| scene | unguided rays / CPU-s | PATH rays, queries, records / CPU-s | PAPER rays, queries, records "
            "/ CPU-s |", "|---|---|---|---|"]
    for name, un, pa, pp in table:
        def cell(m):
            (r, e, c), t = m
            return f"{r / 1e6:.2f}M, {e / 1e6:.2f}M, {c / 1e6:.2f}M / {t:.2f} s"
        out.append(f"| {name} | {un[0][0] / 1e6:.2f}M / {un[1]:.2f} s | {cell(pa)} | {cell(pp)} |")
    with open(os.path.join(RESULTS, "guiding_cost.md"), "w") as f:
        f.write("\n".join(out) + "\n")
    print("\n".join(out))
    os._exit(0)


if __name__ == "__main__":
    main()
