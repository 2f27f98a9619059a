"""Time to a clean image, the way artists render: denoising + adaptive sampling (+ guiding), VXPG
against Cycles with and without its path guiding, 8 bounces, box filter 1 px, at 480x270 by
default: at 1920x1080 a reference clean enough for FLIP 0.05 is out of reach on 2 cores (the two
halves of a 1200 CPU-s door_ajar reference, 162 spp each, are FLIP 0.18 apart; every denoised
render then scores about 0.16 against it, whatever its quality).

For each configuration and seed, renders with growing time limits (doubling) until the mean
LDR FLIP against a long unguided reference is at most the threshold; the time to threshold is
interpolated (log-log) between the last two budgets, in process CPU-seconds of the whole run
(export, render, denoise). The reference's two halves give the noise floor of the metric.
Results: bench/results/denoise.md (+ .json).

    build/venv313/bin/python bench/bench_denoise.py [--scenes door_ajar interior] [--ref-cpu 1200]
"""
import argparse
import json
import math
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import (RESULTS, ROOT, bounce_sets, flip_ldr, machine, md_table, read_combined,  # noqa: E402
                    rel_mse, run_cli, write_report)

NCORES = os.cpu_count() or 2
CONFIGS = {
    "VXPG denoise+adaptive+guiding": ("VXPG", ["use_denoising=1", "use_adaptive_sampling=1", "use_guiding=1"]),
    "VXPG denoise+adaptive": ("VXPG", ["use_denoising=1", "use_adaptive_sampling=1", "use_guiding=0"]),
    "Cycles denoise+adaptive": ("CYCLES", ["cycles.use_denoising=1", "cycles.use_adaptive_sampling=1",
                                           "cycles.denoiser=OPENIMAGEDENOISE"]),
    "Cycles denoise+adaptive+guiding": ("CYCLES", ["cycles.use_denoising=1", "cycles.use_adaptive_sampling=1",
                                                   "cycles.denoiser=OPENIMAGEDENOISE", "cycles.use_guiding=1",
                                                   "cycles.use_surface_guiding=1"]),
}
COMMON = bounce_sets(8) + ["filter_type=BOX", "filter_width=1.0"]


def reference(blend, scene, res, ref_cpu, cache):
    """Two unguided halves (seeds 77, 78) of ref_cpu CPU-seconds in all, cached under build/."""
    halves = []
    for seed in (77, 78):
        out = os.path.join(cache, f"ref_{scene}_{res[0]}x{res[1]}_{int(ref_cpu)}_{seed}.exr")
        meta = out + ".json"
        if not os.path.exists(meta):
            r = run_cli(blend, out, "VXPG", samples=1 << 20, resolution=res, seed=seed,
                        time_limit=ref_cpu / 2 / NCORES, sets=COMMON + ["use_guiding=0"])
            with open(meta, "w") as f:
                json.dump(r, f)
        with open(meta) as f:
            halves.append((read_combined(out), json.load(f)["spp"]))
    (a, na), (b, nb) = halves
    return (a * na + b * nb) / (na + nb), flip_ldr(a, b), na + nb


def time_to_threshold(blend, res, engine, sets, seed, ref, threshold, tmp, budgets):
    """[(budget wall s, cpu s, flip, spp)], and the interpolated CPU-seconds to the threshold."""
    points = []
    for wall in budgets:
        out = os.path.join(tmp, f"run_{engine}_{seed}_{wall}.exr")
        r = run_cli(blend, out, engine, samples=1 << 16, resolution=res, seed=seed, time_limit=wall,
                    sets=COMMON + sets)
        img = read_combined(out)
        f = flip_ldr(img, ref)
        points.append((wall, r["cpu_seconds"], f, r["spp"], rel_mse(img, ref)))
        if f <= threshold:
            break
    if points[-1][2] > threshold:
        return points, None
    if len(points) == 1:
        return points, points[0][1]
    (_, c0, f0, _, _), (_, c1, f1, _, _) = points[-2], points[-1]
    t = (math.log(threshold) - math.log(f0)) / (math.log(f1) - math.log(f0))
    return points, math.exp(math.log(c0) + t * (math.log(c1) - math.log(c0)))


def curve(points):
    """Seed-mean (CPU-s, FLIP) per time limit, in time-limit order."""
    by = {}
    for p in points:
        by.setdefault(p["limit"], []).append(p)
    return [(sum(p["cpu"] for p in v) / len(v), sum(p["flip"] for p in v) / len(v)) for _, v in sorted(by.items())]


def time_to(c, threshold):
    """CPU-s at which the seed-mean curve first reaches FLIP <= threshold (log-log between the
    two runs around it), or None."""
    for i, (cpu, f) in enumerate(c):
        if f <= threshold:
            if i == 0:
                return cpu
            (c0, f0), (c1, f1) = c[i - 1], c[i]
            t = (math.log(threshold) - math.log(f0)) / (math.log(f1) - math.log(f0))
            return math.exp(math.log(c0) + t * (math.log(c1) - math.log(c0)))
    return None


def scene_report(scene, data, threshold, res):
    curves = {name: curve(pts) for name, pts in data["runs"].items()}
    # The lowest FLIP every configuration reached: a threshold all can be timed at.
    common = math.ceil(max(min(f for _, f in c) for c in curves.values()) * 1000) / 1000
    cyc = [n for n in curves if n.startswith("Cycles")]
    rows = []
    for th in (threshold, common):
        times = {n: time_to(c, th) for n, c in curves.items()}
        best_cycles = min([times[n] for n in cyc if times[n] is not None], default=None)
        base = times.get("Cycles denoise+adaptive")
        for name, t in times.items():
            rows.append([f"{th:.3f}" + (" (issue)" if th == threshold else " (reached by all)"), name,
                         f"{t:.1f}" if t is not None else "not reached",
                         f"{t / base:.2f}x" if t and base else "-",
                         f"{t / best_cycles:.2f}x" if t and best_cycles else "-"])
    limits = sorted({p["limit"] for pts in data["runs"].values() for p in pts})
    eq = [[name] + [f"{f:.4f}" for _, f in c] for name, c in curves.items()]
    detail = [[name, p["seed"], f"{p['limit']:g}", f"{p['cpu']:.1f}", p["spp"], f"{p['flip']:.4f}", f"{p['relmse']:.4g}"]
              for name, pts in data["runs"].items() for p in pts]
    return [f"## {scene}, {res[0]}x{res[1]}, 8 bounces",
            f"Reference: unguided VXPG, {data['ref_spp']} spp over two seeds; FLIP between its halves (noise "
            f"floor of each half): {data['floor']:.4f}.", "",
            md_table(["FLIP threshold", "configuration", "CPU-s to threshold (seed means)", "vs Cycles denoise+adaptive",
                      "vs best Cycles"], rows), "",
            "Mean FLIP of the seeds at equal time limits (wall s):", "",
            md_table(["configuration"] + [f"{t:g} s" for t in limits], eq), "",
            "<details><summary>every run</summary>", "",
            md_table(["configuration", "seed", "time limit (wall s)", "CPU-s", "spp", "FLIP", "relMSE"], detail),
            "", "</details>", ""]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", nargs="+", default=["door_ajar", "interior"])
    ap.add_argument("--res", type=int, nargs=2, default=[480, 270])
    ap.add_argument("--ref-cpu", type=float, default=800.0)
    ap.add_argument("--threshold", type=float, default=0.05)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--budgets", type=float, nargs="+", default=[1, 2, 4, 8, 16, 32])
    ap.add_argument("--summarize-only", action="store_true", help="rewrite the report from denoise.json")
    args = ap.parse_args()
    res = tuple(args.res)
    json_path = os.path.join(RESULTS, "denoise.json")
    t_start = time.time()
    if args.summarize_only:
        with open(json_path) as f:
            results = json.load(f)
    else:
        results = measure(args, res)
        with open(json_path, "w") as f:
            json.dump(results, f, indent=1)
    md = []
    for scene, data in results["scenes"].items():
        md += scene_report(scene, data, args.threshold, res)
    m = results["machine"]
    head = ["# Time to a clean image: denoise + adaptive sampling (+ guiding)", "",
            f"Resolution {res[0]}x{res[1]}, not the 1920x1080 asked for: a 1080p reference of 1200 CPU-s "
            "(door_ajar, 2 x 162 spp) has halves FLIP 0.18 apart, so no render can be judged against 0.05 there; "
            "the reference here gets 16x the samples per pixel for the same CPU time.", "",
            f"Measured {results['when']} on {m['cpu']} ({m['cores']} cores), load average "
            f"{m['load'][0]:.2f}/{m['load'][1]:.2f}/{m['load'][2]:.2f}; {results['minutes']:.0f} min. "
            f"Rerun: `build/venv313/bin/python bench/bench_denoise.py` (`--summarize-only` rewrites this from "
            "`denoise.json`).",
            "Each configuration renders with time limits doubling from "
            f"{args.budgets[0]:g} s until the mean LDR FLIP (sRGB after exposing the reference's mean to 0.18) "
            f"against the reference is <= {args.threshold}; CPU-seconds are the render's (export, render, "
            "denoise), seed means, interpolated log-log between the two runs around the threshold. Where the "
            "issue's threshold is below what the reference's own noise allows, the table also times the lowest "
            "FLIP that every configuration reached. Cycles: CPU, OIDN, adaptive sampling at its default "
            "threshold 0.01, same bounces, box filter 1 px; VXPG: its defaults (threshold 0.01, adaptive "
            "guiding). Target: VXPG <= 0.5x Cycles' time.", ""]
    write_report("denoise", head + md)
    del t_start


def measure(args, res):
    cache = os.path.join(ROOT, "build", "bench_cache")
    os.makedirs(cache, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="vxpg_denoise_")
    t0 = time.time()
    out = {"scenes": {}, "machine": machine(), "when": time.strftime('%Y-%m-%d %H:%M')}
    for scene in args.scenes:
        blend = os.path.join(ROOT, "sample_blends", scene + ".blend")
        ref, floor, ref_spp = reference(blend, scene, res, args.ref_cpu, cache)
        runs = {}
        for name, (engine, sets) in CONFIGS.items():
            for seed in args.seeds:
                points, _ = time_to_threshold(blend, res, engine, sets, seed, ref, args.threshold, tmp, args.budgets)
                runs.setdefault(name, []).extend(
                    {"seed": seed, "limit": p[0], "cpu": p[1], "flip": p[2], "spp": p[3], "relmse": p[4]} for p in points)
        out["scenes"][scene] = {"ref_spp": ref_spp, "floor": floor, "runs": runs}
    out["minutes"] = (time.time() - t0) / 60
    return out


if __name__ == "__main__":
    main()
