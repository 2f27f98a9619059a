"""Persistent Data: per-frame time of a 24-frame animation of a ~1M-triangle scene (Suzanne at
subdivision level 5, static, and a small box moving across it), with and without
render.use_persistent_data, in one run, interleaved. Each frame renders 4 samples at 480x270 so
that export and BVH work dominate. Results: bench/results/persistent.md.

    build/venv313/bin/python bench/bench_persistent.py [--frames 24] [--reps 2]
"""
import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import MILLION_TRIANGLES, make_blend, machine, md_table, run_cli, write_report  # noqa: E402


def make_animated_blend(path, frames):
    make_blend(path, MILLION_TRIANGLES + f"""
white = m.material('White', color=(0.8, 0.8, 0.8))
mover = m.box('Mover', (-0.2, -1.6, -0.2), (0.2, -1.2, 0.2), white)
mover.location.x = -1.5; mover.keyframe_insert('location', frame=1)
mover.location.x = 1.5; mover.keyframe_insert('location', frame={frames})
scene.frame_start, scene.frame_end = 1, {frames}
""")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--reps", type=int, default=2)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="vxpg_persistent_")
    blend = os.path.join(tmp, "animated_1m.blend")
    make_animated_blend(blend, args.frames)
    t0 = time.time()
    runs = {False: [], True: []}
    for rep in range(args.reps):
        for persistent in (False, True):  # interleaved
            r = run_cli(blend, os.path.join(tmp, f"f_{persistent}_{rep}.exr"), "VXPG", samples=4,
                        resolution=(480, 270), seed=rep,
                        sets=["use_guiding=0", f"render.use_persistent_data={int(persistent)}"],
                        frames=f"1-{args.frames}")
            runs[persistent].append(r)
    rows = []
    for persistent, rs in runs.items():
        frames = [f for r in rs for f in r["frames"]]
        later = [f for f in frames if f["frame"] > 1]
        first = [f for f in frames if f["frame"] == 1]
        rows.append(["on" if persistent else "off", rs[0]["frames"][0]["triangles"],
                     f"{statistics.median(f['scene_seconds'] for f in first):.3f}",
                     f"{statistics.median(f['scene_seconds'] for f in later):.3f}",
                     f"{statistics.median(f['wall_seconds'] for f in later):.3f}",
                     f"{statistics.median(r['wall_seconds'] for r in rs):.1f}"])
    m = machine()
    md = ["# Persistent Data: per-frame time of an animation", "",
          f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {m['cpu']} ({m['cores']} cores), load average "
          f"{m['load'][0]:.2f}/{m['load'][1]:.2f}/{m['load'][2]:.2f}; {(time.time() - t0) / 60:.1f} min. "
          f"Rerun: `build/venv313/bin/python bench/bench_persistent.py`.", "",
          f"{args.frames} frames, Suzanne with Subdivision level 5 (static) and a moving box, 4 samples at 480x270, "
          f"unguided; medians over {args.reps} runs per setting, interleaved. Export = depsgraph to native scene "
          "incl. BVH build (`scene_seconds`); frame = the whole F12 of one frame (export, render, writing the EXR).", "",
          md_table(["Persistent Data", "triangles", "export s, frame 1", "export s, later frames",
                    "frame s, later frames", f"all {args.frames} frames s"], rows), ""]
    write_report("persistent", md)


if __name__ == "__main__":
    main()
