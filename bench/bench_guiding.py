"""Guiding benchmark: VXPG guided / VXPG unguided / Cycles / Cycles + path guiding (Open PGL) on
the same .blend at equal bounce settings and equal CPU time, >= 2 seeds, interleaved; relMSE,
trimmed relMSE, FLIP, relMSE x CPU-s, samples/CPU-s, per-sample gain; ablations; log-log plots.
Protocol: docs/benchmark-protocol.md. Results: bench/results/guiding.md (+ .json, .png).

    build/venv313/bin/python bench/bench_guiding.py [--quick] [--scene door_ajar]
"""
import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import (RESULTS, ROOT, bounce_sets, flip_ldr, machine, md_table, read_combined, rel_mse,  # noqa: E402
                    run_cli)

BOUNCES = 8
NCORES = os.cpu_count() or 1
METHODS = {
    "VXPG guided (PATH)": ("VXPG", ["use_guiding=1", "guiding_adaptive=0", "guiding_estimator=PATH"]),
    "VXPG guided (PAPER)": ("VXPG", ["use_guiding=1", "guiding_adaptive=0", "guiding_estimator=PAPER"]),
    "VXPG unguided": ("VXPG", ["use_guiding=0"]),
    "VXPG default (adaptive PATH)": ("VXPG", ["use_guiding=1", "guiding_adaptive=1", "guiding_estimator=PATH"]),
    "Cycles": ("CYCLES", []),
    "Cycles + guiding": ("CYCLES", ["cycles.use_guiding=1", "cycles.use_surface_guiding=1"]),
}
PAPER = ["use_guiding=1", "guiding_adaptive=0", "guiding_estimator=PAPER"]
PATH = ["use_guiding=1", "guiding_adaptive=0", "guiding_estimator=PATH"]
ABLATIONS = {
    "PATH, c fixed 0.5 (not learned)": ("VXPG", PATH + ["guiding_learn_bsdf_fraction=0", "guiding_bsdf_fraction=0.5"]),
    "PATH, region size 8": ("VXPG", PATH + ["guiding_region_size=8"]),
    "PATH, 32 voxels": ("VXPG", PATH + ["guiding_resolution=32"]),
}


def reference(blend, res, tmp, spp):
    """Long unguided VXPG render (two halves: their relMSE is the reference's noise floor)."""
    halves = []
    for seed in (1001, 1002):
        out = os.path.join(tmp, f"ref_{seed}.exr")
        r = run_cli(blend, out, "VXPG", samples=spp // 2, resolution=res, seed=seed,
                    sets=bounce_sets(BOUNCES) + ["use_guiding=0"])
        halves.append((read_combined(out), r))
    ref = 0.5 * (halves[0][0] + halves[1][0])
    floor = rel_mse(halves[0][0], halves[1][0]) / 4  # error of the mean of two halves vs truth (approx.)
    cyc_out = os.path.join(tmp, "ref_cycles.exr")
    run_cli(blend, cyc_out, "CYCLES", samples=max(64, spp // 16), resolution=res, seed=7, sets=bounce_sets(BOUNCES))
    cyc = read_combined(cyc_out)
    return ref, {"spp": spp, "noise_floor_relmse": floor, "cpu_seconds": sum(h[1]["cpu_seconds"] for h in halves),
                 "mean": ref.reshape(-1, 3).mean(0).tolist(), "cycles_mean": cyc.reshape(-1, 3).mean(0).tolist(),
                 "cycles_spp": max(64, spp // 16)}


def run(blend, res, tmp, name, engine, sets, seed, budget_cpu=None, spp=None):
    out = os.path.join(tmp, f"{name.replace(' ', '_')}_{seed}_{budget_cpu}_{spp}.exr")
    tl = None if budget_cpu is None else budget_cpu / NCORES  # wall limit: all cores render
    r = run_cli(blend, out, engine, samples=spp if spp else 1 << 20, resolution=res, seed=seed, time_limit=tl,
                sets=bounce_sets(BOUNCES) + sets)
    return read_combined(out), r


def metrics(img, ref, r):
    e = rel_mse(img, ref)
    return {"relmse": e, "trimmed": rel_mse(img, ref, trim=0.001), "flip": flip_ldr(img, ref),
            "cpu_seconds": r["cpu_seconds"], "spp": r["spp"], "eff": e * r["cpu_seconds"],
            "spp_per_cpu_s": r["spp"] / max(r["cpu_seconds"], 1e-9),
            "guide": {k: v for k, v in (r.get("guide") or {}).items()
                      if k in ("estimator", "guided_fraction", "acceptance_per_bounce", "injections",
                               "injections_per_pass", "region_tables", "populated_voxels",
                               "adaptive_decision")}}


def guide_table(rows):
    """Guide statistics of the guided runs at the 30 CPU-s budget (seed 1), with the cost of a sample
    relative to an unguided one of the same run."""
    ung = [r for r in rows if r["method"] == "VXPG unguided" and r["budget"] == 30]
    base = np.mean([r["spp_per_cpu_s"] for r in ung]) if ung else float("nan")
    out = []
    for r in rows:
        g = r.get("guide") or {}
        if r["budget"] != 30 or r["seed"] != 1 or not g:
            continue
        acc = g.get("acceptance_per_bounce") or []
        per_pass = g.get("injections_per_pass") or []
        out.append([r["method"], f"{base / r['spp_per_cpu_s']:.2f}x",
                    f"{100 * g['guided_fraction']:.0f} %" if "guided_fraction" in g else "-",
                    " / ".join(f"{100 * a:.0f}" for a in acc[:4]) if acc else "-",
                    f"{np.mean(per_pass):.0f}" if per_pass else "-", g.get("adaptive_decision", "-")])
    return md_table(["method", "cost per sample vs unguided", "guided continuations", "acceptance % at vertex 0/1/2/3",
                     "records (PATH) / injections (PAPER) per guided pass", "adaptive trial"], out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="door_ajar")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--ref-spp", type=int, default=0, help="reference spp (default 4096, 1024 with --quick)")
    ap.add_argument("--no-ablations", action="store_true")
    ap.add_argument("--bounces", type=int, default=8, help="bounce limit in every renderer (default 8)")
    args = ap.parse_args()
    global BOUNCES
    BOUNCES = args.bounces
    blend = os.path.join(ROOT, "sample_blends", args.scene + ".blend")
    tmp = tempfile.mkdtemp(prefix="vxpg_guiding_")
    info = machine()
    res = (256, 256)
    budgets = [10, 30] if args.quick else [10, 30, 60]
    seeds = [1, 2]
    t_start = time.time()
    ref, ref_info = reference(blend, res, tmp, args.ref_spp or (1024 if args.quick else 4096))
    print("reference", ref_info, flush=True)
    rows = []
    crops = {}
    for budget in budgets:
        for seed in seeds:
            for name, (engine, sets) in METHODS.items():  # interleaved A B C D A B C D
                img, r = run(blend, res, tmp, name, engine, sets, seed, budget_cpu=budget)
                rows.append({"method": name, "budget": budget, "seed": seed, "resolution": res, **metrics(img, ref, r)})
                if budget == 30 and seed == 1:
                    crops[name] = img
                print(rows[-1], flush=True)
    # Per-sample quality at fixed spp (what guiding buys, ignoring its cost).
    per_sample = []
    for spp in (16, 64):
        for name in ("VXPG guided (PATH)", "VXPG guided (PAPER)", "VXPG unguided"):
            engine, sets = METHODS[name]
            img, r = run(blend, res, tmp, name, engine, sets, 11, spp=spp)
            m = metrics(img, ref, r)
            per_sample.append({"method": name, "spp": spp, "relmse": m["relmse"], "relmse_x_spp": m["relmse"] * spp,
                               "flip": m["flip"]})
            print(per_sample[-1], flush=True)
    # Ablations at the 30 s budget.
    abl = []
    for seed in ([] if args.no_ablations else seeds):
        for name, (engine, sets) in ABLATIONS.items():
            img, r = run(blend, res, tmp, name, engine, sets, seed, budget_cpu=30)
            abl.append({"method": name, "budget": 30, "seed": seed, **metrics(img, ref, r)})
            print(abl[-1], flush=True)
    # One 1920x1080 row (30 CPU-s, one seed); its reference is an unguided render of 16x the budget.
    hd = []
    if not args.quick:
        hres = (1920, 1080)
        href_out = os.path.join(tmp, "ref_hd.exr")
        run_cli(blend, href_out, "VXPG", samples=1 << 20, resolution=hres, seed=77, time_limit=480 / NCORES,
                sets=bounce_sets(BOUNCES) + ["use_guiding=0"])
        href = read_combined(href_out)
        for name, (engine, sets) in METHODS.items():
            img, r = run(blend, hres, tmp, name, engine, sets, 3, budget_cpu=30)
            hd.append({"method": name, "budget": 30, "resolution": hres, **metrics(img, href, r)})
            print(hd[-1], flush=True)
    save_montage(args.scene + ("" if BOUNCES == 8 else f"_{BOUNCES}bounce"), ref, crops)
    write_report(args, info, ref_info, rows, per_sample, abl, hd, time.time() - t_start)


def save_montage(scene, ref, crops):
    """Side-by-side tone-mapped images at the 30 CPU-s budget (seed 1) and the reference."""
    from PIL import Image, ImageDraw
    s = 0.18 / max(float(ref.mean()), 1e-8)

    def tm(x):
        x = np.clip(x * s, 0, 1)
        return (255 * np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)).astype(np.uint8)
    tiles = [("reference", ref)] + list(crops.items())
    h, w = ref.shape[:2]
    canvas = Image.new("RGB", (w * len(tiles), h + 14), "white")
    d = ImageDraw.Draw(canvas)
    for i, (name, img) in enumerate(tiles):
        canvas.paste(Image.fromarray(tm(img)), (i * w, 14))
        d.text((i * w + 2, 1), name, fill="black")
    os.makedirs(RESULTS, exist_ok=True)
    canvas.save(os.path.join(RESULTS, f"guiding_{scene}_30s.png"))


def summarize(rows, key):
    out = {}
    for r in rows:
        out.setdefault((r["method"], r.get("budget")), []).append(r[key])
    return {k: float(np.mean(v)) for k, v in out.items()}


def write_report(args, info, ref_info, rows, per_sample, abl, hd, seconds):
    os.makedirs(RESULTS, exist_ok=True)
    stem = "guiding" if args.scene == "door_ajar" else f"guiding_{args.scene}"
    if BOUNCES != 8:
        stem += f"_{BOUNCES}bounce"
    hdr = ["method", "CPU-s budget", "spp (mean)", "spp/CPU-s", "relMSE", "trimmed relMSE", "FLIP", "relMSE x CPU-s",
           "vs unguided"]
    body = []
    for budget in sorted({r["budget"] for r in rows}):
        ung = np.mean([r["eff"] for r in rows if r["method"] == "VXPG unguided" and r["budget"] == budget])
        for name in METHODS:
            rs = [r for r in rows if r["method"] == name and r["budget"] == budget]
            if not rs:
                continue
            body.append([name, budget, f"{np.mean([r['spp'] for r in rs]):.0f}",
                         f"{np.mean([r['spp_per_cpu_s'] for r in rs]):.2f}",
                         f"{np.mean([r['relmse'] for r in rs]):.4g}", f"{np.mean([r['trimmed'] for r in rs]):.4g}",
                         f"{np.mean([r['flip'] for r in rs]):.4f}", f"{np.mean([r['eff'] for r in rs]):.4g}",
                         f"{np.mean([r['eff'] for r in rs]) / ung:.2f}x"])
    md = [f"# Guiding benchmark: {args.scene}\n",
          f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {info['cpu']} ({info['cores']} cores), load average "
          f"{info['load'][0]:.2f}/{info['load'][1]:.2f}/{info['load'][2]:.2f}; {seconds / 60:.1f} min in all. "
          f"256², {BOUNCES} bounces in every renderer, equal CPU-time budgets (wall limit = budget / cores; the "
          f"measured process CPU-seconds are what the efficiency column uses), seeds 1 and 2 interleaved, "
          "means over seeds. Rerun: `build/venv313/bin/python bench/bench_guiding.py`.\n",
          f"Reference: unguided VXPG, {ref_info['spp']} spp (two halves; estimated relMSE noise floor "
          f"{ref_info['noise_floor_relmse']:.3g}); image mean {np.round(ref_info['mean'], 4).tolist()} vs Cycles "
          f"{ref_info['cycles_spp']} spp {np.round(ref_info['cycles_mean'], 4).tolist()}.\n",
          md_table(hdr, body),
          "\n## Guide statistics (30 CPU-s, seed 1)\n",
          guide_table(rows),
          "\n## Per-sample quality (fixed spp, seed 11)\n",
          md_table(["method", "spp", "relMSE", "relMSE x spp", "FLIP"],
                   [[p["method"], p["spp"], f"{p['relmse']:.4g}", f"{p['relmse_x_spp']:.4g}", f"{p['flip']:.4f}"]
                    for p in per_sample]),
          "\n## Ablations (30 CPU-s, mean of 2 seeds)\n" if abl else "",
          md_table(["variant", "spp", "relMSE", "trimmed", "FLIP", "relMSE x CPU-s"],
                   [[n, f"{np.mean([a['spp'] for a in abl if a['method'] == n]):.0f}",
                     f"{np.mean([a['relmse'] for a in abl if a['method'] == n]):.4g}",
                     f"{np.mean([a['trimmed'] for a in abl if a['method'] == n]):.4g}",
                     f"{np.mean([a['flip'] for a in abl if a['method'] == n]):.4f}",
                     f"{np.mean([a['eff'] for a in abl if a['method'] == n]):.4g}"] for n in ABLATIONS if abl]) if abl else ""]
    if hd:
        md += ["\n## 1920x1080 (30 CPU-s, one seed; reference: unguided, 480 CPU-s)\n",
               md_table(["method", "spp", "relMSE", "trimmed", "FLIP", "relMSE x CPU-s"],
                        [[h["method"], h["spp"], f"{h['relmse']:.4g}", f"{h['trimmed']:.4g}", f"{h['flip']:.4f}",
                          f"{h['eff']:.4g}"] for h in hd])]
    md.append("")
    with open(os.path.join(RESULTS, stem + ".md"), "w") as f:
        f.write("\n".join(md))
    with open(os.path.join(RESULTS, stem + ".json"), "w") as f:
        json.dump({"machine": info, "reference": ref_info, "rows": rows, "per_sample": per_sample,
                   "ablations": abl, "hd": hd}, f, indent=1, default=str)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for name in METHODS:
        rs = sorted((r for r in rows if r["method"] == name), key=lambda r: r["cpu_seconds"])
        ax.loglog([r["cpu_seconds"] for r in rs], [r["relmse"] for r in rs], "o-", label=name)
    ax.set_xlabel("CPU-seconds")
    ax.set_ylabel("relMSE")
    ax.set_title(f"{args.scene}, 256², {BOUNCES} bounces")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(RESULTS, stem + "_convergence.png"), dpi=120)
    print("\n".join(md))


if __name__ == "__main__":
    main()
