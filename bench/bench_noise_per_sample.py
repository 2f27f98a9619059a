"""Noise per sample against Cycles: relMSE at equal samples (unguided VXPG vs Cycles CPU, same
.blend, 8 bounces, box filter 1 px, 256², 4 seeds each) against a long unguided VXPG reference
(its two halves give the noise floor). What light sampling buys, independent of speed.
Results: bench/results/noise_per_sample.md (a --label names the row set, e.g. the build).

    build/venv313/bin/python bench/bench_noise_per_sample.py [--spp 128] [--ref-spp 2048] [--label X]
"""
import argparse
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import RESULTS, ROOT, bounce_sets, machine, md_table, read_combined, rel_mse, run_cli  # noqa: E402

SCENES = ["cornell_box", "door_ajar"]
RES = (256, 256)
BOX = ["filter_type=BOX", "filter_width=1.0"]


def render(blend, tmp, engine, spp, seed, tag):
    out = os.path.join(tmp, f"{tag}_{engine}_{seed}.exr")
    r = run_cli(blend, out, engine, samples=spp, resolution=RES, seed=seed,
                sets=bounce_sets(8) + BOX + ["use_guiding=0"])
    return read_combined(out), r


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, default=128)
    ap.add_argument("--ref-spp", type=int, default=2048)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--label", default="")
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="vxpg_noise_")
    t0 = time.time()
    rows = []
    for name in SCENES:
        blend = os.path.join(ROOT, "sample_blends", name + ".blend")
        halves = [render(blend, tmp, "VXPG", args.ref_spp // 2, 900 + k, f"{name}_ref")[0] for k in range(2)]
        ref = (halves[0] + halves[1]) / 2
        floor = rel_mse(halves[0], halves[1]) / 4  # of the reference: half the variance of one half
        res = {}
        for engine in ("VXPG", "CYCLES"):
            errs, cpu = [], []
            for seed in range(1, args.seeds + 1):
                img, r = render(blend, tmp, engine, args.spp, seed, name)
                errs.append(rel_mse(img, ref))
                cpu.append(r["cpu_seconds"])
            res[engine] = (float(np.mean(errs)), float(np.std(errs) / np.sqrt(len(errs))), float(np.mean(cpu)))
            print(name, engine, res[engine], flush=True)
        v, c = res["VXPG"], res["CYCLES"]
        rows.append([name, args.spp, f"{v[0]:.4g} ± {v[1]:.2g}", f"{c[0]:.4g} ± {c[1]:.2g}", f"{v[0] / c[0]:.2f}",
                     f"{v[2]:.2f} / {c[2]:.2f}", f"{v[0] * v[2] / (c[0] * c[2]):.2f}", f"{floor:.2g}"])
    info = machine()
    md = [f"# Noise per sample: VXPG vs Cycles{' (' + args.label + ')' if args.label else ''}\n",
          f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {info['cpu']} ({info['cores']} cores); "
          f"{(time.time() - t0) / 60:.1f} min. 256², 8 bounces, box filter 1 px, guiding off, {args.seeds} seeds per "
          f"engine; reference: unguided VXPG {args.ref_spp} spp (two halves; its own relMSE is in the last column). "
          "Rerun: `build/venv313/bin/python bench/bench_noise_per_sample.py`.\n",
          md_table(["scene", "spp", "VXPG relMSE", "Cycles relMSE", "VXPG / Cycles at equal spp",
                    "CPU-s VXPG / Cycles", "relMSE x CPU-s, VXPG / Cycles", "reference relMSE"], rows), ""]
    stem = "noise_per_sample" + (f"_{args.label}" if args.label else "")
    with open(os.path.join(RESULTS, stem + ".md"), "w") as f:
        f.write("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
