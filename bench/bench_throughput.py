"""Throughput: VXPG's unguided path tracer vs Cycles CPU (no guiding) on the same .blend at equal
bounce settings, in the same run, normalised by process CPU time; plus time to first sample with
a 1M-triangle mesh. Results: bench/results/throughput.md (+ throughput.png).

    build/venv313/bin/python bench/bench_throughput.py [--quick]
"""
import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import MILLION_TRIANGLES, RESULTS, ROOT, bounce_sets, machine, make_blend, md_table, run_cli  # noqa: E402

BOUNCES = 8
# spp per engine/resolution chosen so each render takes a few CPU-seconds (overheads amortised)
CASES = [("cornell_box", (256, 256), {"VXPG": 256, "CYCLES": 32}),
         ("door_ajar", (256, 256), {"VXPG": 128, "CYCLES": 16}),
         ("cornell_box", (1920, 1080), {"VXPG": 8, "CYCLES": 2}),
         ("door_ajar", (1920, 1080), {"VXPG": 4, "CYCLES": 1})]


def make_million_triangle_blend(path):
    """Suzanne + Subdivision level 5 (~1M triangles) in front of the camera, one area light."""
    make_blend(path, MILLION_TRIANGLES)


def main():
    quick = "--quick" in sys.argv
    reps = 1 if quick else 2
    tmp = tempfile.mkdtemp(prefix="vxpg_bench_")
    info = machine()
    rows, results = [], []
    for scene, res, spp in (CASES[:2] if quick else CASES):
        blend = os.path.join(ROOT, "sample_blends", scene + ".blend")
        rates = {"VXPG": [], "CYCLES": []}
        for rep in range(reps):
            for engine in ("VXPG", "CYCLES"):  # interleaved A B A B
                r = run_cli(blend, os.path.join(tmp, f"{scene}_{engine}.exr"), engine, samples=spp[engine],
                            resolution=res, seed=rep, sets=bounce_sets(BOUNCES) + ["use_guiding=0"])
                rates[engine].append(r["spp"] / r["cpu_seconds"])
                results.append({"scene": scene, "resolution": res, "engine": engine, **r})
        v, c = max(rates["VXPG"]), max(rates["CYCLES"])
        rows.append([scene, f"{res[0]}x{res[1]}", f"{v:.2f}", f"{c:.2f}", f"{v / c:.2f}x",
                     " / ".join(f"{x:.2f}" for x in rates["VXPG"]), " / ".join(f"{x:.2f}" for x in rates["CYCLES"])])
        print(rows[-1], flush=True)
    # Time to first sample with ~1M triangles.
    big = os.path.join(tmp, "million.blend")
    make_million_triangle_blend(big)
    # Best of three interleaved runs each: one run moves by ~0.2 s on this shared machine.
    empty = os.path.join(ROOT, "sample_blends", "cornell_box.blend")
    firsts, cyc1s, cyc0s, vx0s = [], [], [], []
    for _ in range(3):
        firsts.append(run_cli(big, os.path.join(tmp, "million_vxpg.exr"), "VXPG", samples=1, resolution=(256, 256),
                              sets=["use_guiding=0"]))
        cyc1s.append(run_cli(big, os.path.join(tmp, "million_cyc.exr"), "CYCLES", samples=1, resolution=(64, 64)))
        cyc0s.append(run_cli(empty, os.path.join(tmp, "empty_cyc.exr"), "CYCLES", samples=1, resolution=(64, 64)))
        vx0s.append(run_cli(empty, os.path.join(tmp, "empty_vx.exr"), "VXPG", samples=1, resolution=(256, 256),
                            sets=["use_guiding=0"]))
    first = min(firsts, key=lambda r: r["first_sample_seconds"])
    cyc1 = min(cyc1s, key=lambda r: r["wall_seconds"])
    cyc0 = min(cyc0s, key=lambda r: r["wall_seconds"])
    vx0 = min(vx0s, key=lambda r: r["first_sample_seconds"])
    first_runs = " / ".join(f"{r['first_sample_seconds']:.3f}" for r in firsts)
    md = ["# Throughput: VXPG path tracer vs Cycles CPU\n",
          f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {info['cpu']} ({info['cores']} cores), load average "
          f"{info['load'][0]:.2f}/{info['load'][1]:.2f}/{info['load'][2]:.2f}. {BOUNCES} bounces (total, diffuse, "
          "glossy, transmission) in both engines, no guiding, adaptive sampling/denoising/clamping off, same "
          ".blend. Samples per **CPU-second** of the rendering process (best of the interleaved runs; each run "
          f"listed). Rerun: `make bench` (or `build/venv313/bin/python bench/bench_throughput.py`).\n",
          md_table(["scene", "resolution", "VXPG spp/CPU-s", "Cycles spp/CPU-s", "ratio", "VXPG runs", "Cycles runs"],
                   rows),
          "\n## Time to first sample (Suzanne + Subdivision 5; best of 3 runs)\n",
          md_table(["measure", "value"], [
              ["triangles", first.get("triangles")],
              ["VXPG: render() start to first finished sample pass (export + BVH + 1 spp at 256²)",
               f"{first['first_sample_seconds']:.3f} s (runs: {first_runs} s)"],
              ["VXPG: export (depsgraph to native arrays)", f"{first['export_seconds']:.3f} s"],
              ["VXPG: same on the 34-triangle Cornell box", f"{vx0['first_sample_seconds']:.3f} s"],
              ["Cycles: 1 spp at 64², 1M-triangle scene (wall, whole render)", f"{cyc1['wall_seconds']:.3f} s"],
              ["Cycles: 1 spp at 64², Cornell box (wall, whole render)", f"{cyc0['wall_seconds']:.3f} s"],
              ["Cycles: added by the 1M triangles", f"{cyc1['wall_seconds'] - cyc0['wall_seconds']:.3f} s"],
          ]), ""]
    os.makedirs(RESULTS, exist_ok=True)
    with open(os.path.join(RESULTS, "throughput.md"), "w") as f:
        f.write("\n".join(md))
    with open(os.path.join(RESULTS, "throughput.json"), "w") as f:
        json.dump({"machine": info, "runs": results, "first_sample": first, "first_sample_runs": firsts, "cycles_1m": cyc1,
                   "cycles_empty": cyc0}, f, indent=1, default=str)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 3.5))
        labels = [f"{r[0]}\n{r[1]}" for r in rows]
        x = range(len(rows))
        ax.bar([i - 0.2 for i in x], [float(r[2]) for r in rows], 0.4, label="VXPG")
        ax.bar([i + 0.2 for i in x], [float(r[3]) for r in rows], 0.4, label="Cycles")
        ax.set_xticks(list(x), labels, fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("samples per CPU-second")
        ax.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(RESULTS, "throughput.png"), dpi=120)
    except ImportError:
        pass
    print("\n".join(md))


if __name__ == "__main__":
    main()
