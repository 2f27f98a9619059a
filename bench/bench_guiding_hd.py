"""The 1920x1080 row of the guiding benchmark: every method of bench_guiding.py at 30 CPU-s on one
seed, against an unguided reference of 480 CPU-s (its two halves give the noise floor), box filter
1 px, 8 bounces. Results: bench/results/guiding_hd.md.

    build/venv313/bin/python bench/bench_guiding_hd.py [--scene door_ajar] [--budget 30]
"""
import argparse
import os
import sys
import tempfile
import time


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_guiding import METHODS, NCORES, metrics, run  # noqa: E402
from common import RESULTS, ROOT, bounce_sets, machine, md_table, read_combined, rel_mse, run_cli  # noqa: E402

RES = (1920, 1080)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="door_ajar")
    ap.add_argument("--budget", type=float, default=30.0)
    ap.add_argument("--ref-cpu", type=float, default=480.0)
    args = ap.parse_args()
    blend = os.path.join(ROOT, "sample_blends", args.scene + ".blend")
    tmp = tempfile.mkdtemp(prefix="vxpg_guiding_hd_")
    t0 = time.time()
    halves = []
    for seed in (77, 78):
        out = os.path.join(tmp, f"ref_{seed}.exr")
        r = run_cli(blend, out, "VXPG", samples=1 << 20, resolution=RES, seed=seed,
                    time_limit=args.ref_cpu / 2 / NCORES, sets=bounce_sets(8) + ["use_guiding=0"])
        halves.append((read_combined(out), r["spp"]))
    ref = (halves[0][0] * halves[0][1] + halves[1][0] * halves[1][1]) / (halves[0][1] + halves[1][1])
    floor = rel_mse(halves[0][0], halves[1][0]) / 2
    rows = []
    for name, (engine, sets) in METHODS.items():
        img, r = run(blend, RES, tmp, name, engine, sets, 3, budget_cpu=args.budget)
        m = metrics(img, ref, r)
        rows.append([name, m["spp"], f"{m['cpu_seconds']:.1f}", f"{m['relmse']:.4g}", f"{m['trimmed']:.4g}",
                     f"{m['flip']:.4f}", f"{m['eff']:.4g}", (m["guide"] or {}).get("adaptive_decision", "-")])
        print(rows[-1], flush=True)
    ung = next(float(r[6]) for r in rows if r[0] == "VXPG unguided")
    for r in rows:
        r.insert(7, f"{float(r[6]) / ung:.2f}x")
    info = machine()
    md = [f"# Guiding benchmark at 1920x1080: {args.scene}\n",
          f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {info['cpu']} ({info['cores']} cores); "
          f"{(time.time() - t0) / 60:.1f} min. 8 bounces, box filter 1 px, {args.budget:.0f} CPU-s per method "
          f"(wall limit = budget / cores), seed 3; reference: unguided, {halves[0][1] + halves[1][1]} spp in "
          f"{args.ref_cpu:.0f} CPU-s (noise floor relMSE {floor:.3g}: relMSE values near it mean little). "
          "Rerun: `build/venv313/bin/python bench/bench_guiding_hd.py`.\n",
          md_table(["method", "spp", "CPU-s", "relMSE", "trimmed", "FLIP", "relMSE x CPU-s", "vs unguided",
                    "adaptive trial"], rows), ""]
    with open(os.path.join(RESULTS, f"guiding_hd{'' if args.scene == 'door_ajar' else '_' + args.scene}.md"),
              "w") as f:
        f.write("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
