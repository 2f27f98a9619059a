"""Russian roulette by efficiency: relMSE x CPU-s of the roulette rules (`russian_roulette`,
`russian_roulette_depth`) at equal CPU time, unguided, 8 bounces, box filter 1 px, 256², seeds
1 and 2 interleaved, against a long reference rendered with roulette off. Results:
bench/results/roulette.md.

    build/venv313/bin/python bench/bench_roulette.py [--budget 20] [--ref-spp 1024] [--scenes ...]
"""
import argparse
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, bounce_sets, machine, md_table, read_combined, rel_mse, run_cli, write_report  # noqa: E402

NCORES = os.cpu_count() or 1
RES = (256, 256)
BASE = ["filter_type=BOX", "filter_width=1.0", "use_guiding=0"]
RULES = {
    "Cycles, from bounce 2 (default)": ["russian_roulette=CYCLES", "russian_roulette_depth=2"],
    "Cycles, from bounce 4": ["russian_roulette=CYCLES", "russian_roulette_depth=4"],
    "Throughput (Mitsuba), from bounce 2": ["russian_roulette=THROUGHPUT", "russian_roulette_depth=2"],
    "Throughput (Mitsuba), from bounce 5": ["russian_roulette=THROUGHPUT", "russian_roulette_depth=5"],
    "off": ["russian_roulette_depth=1024"],
}


def render(blend, tmp, tag, sets, seed, spp=None, budget=None):
    out = os.path.join(tmp, f"{tag}_{seed}.exr")
    r = run_cli(blend, out, "VXPG", samples=spp or 1 << 20, resolution=RES, seed=seed,
                time_limit=None if budget is None else budget / NCORES, sets=bounce_sets(8) + BASE + sets)
    return read_combined(out), r


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=float, default=20.0, help="CPU-seconds per render")
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--scenes", nargs="+", default=["door_ajar", "cornell_box", "interior"])
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="vxpg_rr_")
    t0 = time.time()
    rows = []
    for scene in args.scenes:
        blend = os.path.join(ROOT, "sample_blends", scene + ".blend")
        halves = [render(blend, tmp, f"{scene}_ref", RULES["off"], 900 + k, spp=args.ref_spp // 2)[0] for k in range(2)]
        ref = 0.5 * (halves[0] + halves[1])
        floor = rel_mse(halves[0], halves[1]) / 4
        res = {name: [] for name in RULES}
        for seed in (1, 2):
            for name, sets in RULES.items():  # interleaved
                img, r = render(blend, tmp, f"{scene}_{len(res[name])}_{abs(hash(name))}", sets, seed,
                                budget=args.budget)
                e = rel_mse(img, ref)
                res[name].append((e, r["cpu_seconds"], r["spp"]))
                print(scene, name, seed, e, r["cpu_seconds"], r["spp"], flush=True)
        base = np.mean([e * c for e, c, _ in res[next(iter(RULES))]])
        for name, runs in res.items():
            eff = np.mean([e * c for e, c, _ in runs])
            rows.append([scene, name, f"{np.mean([s / c for _, c, s in runs]):.2f}", f"{np.mean([e for e, _, _ in runs]):.4g}",
                         f"{eff:.4g}", f"{eff / base:.2f}x"])
        rows.append([scene, f"(reference {args.ref_spp} spp, roulette off: relMSE floor {floor:.2g})", "", "", "", ""])
    info = machine()
    md = ["# Russian roulette rules: efficiency\n",
          f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {info['cpu']} ({info['cores']} cores), load average "
          f"{'/'.join(f'{x:.2f}' for x in info['load'])}; {(time.time() - t0) / 60:.1f} min. Unguided VXPG, 256², 8 "
          f"bounces, box filter 1 px, {args.budget:g} CPU-s per render (wall limit = budget / cores), seeds 1 and 2 "
          "interleaved; relMSE against a roulette-off reference. Lower relMSE x CPU-s is better; the last column is "
          "relative to Cycles' rule from bounce 2. Rerun: `build/venv313/bin/python bench/bench_roulette.py`.\n",
          md_table(["scene", "rule", "spp/CPU-s", "relMSE", "relMSE x CPU-s", "vs Cycles' rule"], rows), ""]
    write_report("roulette", md)


if __name__ == "__main__":
    main()
