"""Thread scaling: wall time of the same unguided render with 1 and with all threads, interleaved,
repeated; the speed-up is wall(1) / wall(N) of the native render loop (the export, the same for
both, is left out). Results: bench/results/threads.md.

    build/venv313/bin/python bench/bench_threads.py [--spp 32] [--repeats 3]
"""
import argparse
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, bounce_sets, machine, md_table, run_cli, write_report  # noqa: E402

NCORES = os.cpu_count() or 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenes", nargs="+", default=["door_ajar", "cornell_box"])
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="vxpg_threads_")
    t0 = time.time()
    rows = []
    for scene in args.scenes:
        blend = os.path.join(ROOT, "sample_blends", scene + ".blend")
        wall = {1: [], NCORES: []}
        for rep in range(args.repeats):
            for n in wall:  # interleaved
                r = run_cli(blend, os.path.join(tmp, f"{scene}_{n}_{rep}.exr"), "VXPG", samples=args.spp,
                            resolution=(256, 256), seed=1, sets=bounce_sets(8) + ["use_guiding=0", f"threads={n}"])
                wall[n].append(r["wall_seconds"] - r.get("export_seconds", 0.0))
                print(scene, n, wall[n][-1], flush=True)
        w1, wn = np.median(wall[1]), np.median(wall[NCORES])
        rows.append([scene, args.spp, f"{w1:.2f}", f"{wn:.2f}", f"{w1 / wn:.2f}x", f"{w1 / wn / NCORES:.0%}"])
    info = machine()
    md = ["# Thread scaling\n",
          f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {info['cpu']} ({info['cores']} cores), load average "
          f"{'/'.join(f'{x:.2f}' for x in info['load'])}; {(time.time() - t0) / 60:.1f} min. Unguided VXPG, 256², "
          f"8 bounces, {args.spp} spp, medians of {args.repeats} interleaved runs; wall seconds of the render "
          "(export excluded). Rerun: `build/venv313/bin/python bench/bench_threads.py`.\n",
          md_table(["scene", "spp", "wall s, 1 thread", f"wall s, {NCORES} threads", "speed-up", "efficiency"], rows),
          ""]
    write_report("threads", md)


if __name__ == "__main__":
    main()
