"""One table over the per-scene guiding benchmarks (bench_guiding.py's JSON files): relMSE x CPU-s
of every method relative to unguided VXPG, per scene and CPU-time budget (means over seeds).
Results: bench/results/guiding_summary.md.

    build/venv313/bin/python bench/summarize_guiding.py
"""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import RESULTS, md_table, write_report  # noqa: E402

SCENES = {"door_ajar": "guiding.json", "interior": "guiding_interior.json", "studio": "guiding_studio.json",
          "cornell_box": "guiding_cornell_box.json", "glossy_spheres": "guiding_glossy_spheres.json"}


def main():
    rows, methods = [], None
    for scene, fn in SCENES.items():
        path = os.path.join(RESULTS, fn)
        if not os.path.exists(path):
            continue
        d = json.load(open(path))
        budgets = sorted({r["budget"] for r in d["rows"]})
        methods = methods or list(dict.fromkeys(r["method"] for r in d["rows"]))
        for b in budgets:
            eff = {m: np.mean([r["eff"] for r in d["rows"] if r["method"] == m and r["budget"] == b]) for m in methods}
            base = eff["VXPG unguided"]
            rows.append([scene, b, f"{base:.4g}"] + [f"{eff[m] / base:.2f}x" for m in methods if m != "VXPG unguided"])
    md = ["# Guiding benchmark: all sample scenes\n",
          "relMSE x CPU-s relative to unguided VXPG (lower is better; means over seeds 1 and 2), from the per-scene "
          "reports `guiding*.md` (256², 8 bounces, box filter 1 px, equal CPU time; machine and date in each). "
          "Rerun: `bench/bench_guiding.py --scene S` per scene, then `bench/summarize_guiding.py`.\n",
          md_table(["scene", "CPU-s", "unguided relMSE x CPU-s"] + [m for m in methods if m != "VXPG unguided"], rows),
          ""]
    write_report("guiding_summary", md)


if __name__ == "__main__":
    main()
