"""Viewport convergence with and without guiding: does a guided Rendered viewport get less noisy
in the same time? door_ajar through the scene camera at 256x144, 8 bounces, box filter 1 px,
ViewportSession (the object view_update / view_draw drive) on all cores; the image is sampled
when a new frame is published and compared, at 2, 4 and 8 s after the start, against a long
unguided viewport run of the same view (its two halves give the reference's noise floor).
Equal time here is wall time with all cores (what the artist waits); the process CPU-seconds of
each run are reported next to it. Results: bench/results/viewport_guiding.md.

    build/venv313/bin/python bench/bench_viewport_guiding.py [--ref-seconds 60]
"""
import argparse
import os
import sys
import time

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from common import RESULTS, ROOT, machine, md_table, rel_mse  # noqa: E402

sys.path.insert(0, ROOT)
import addon  # noqa: E402
from addon.viewport import ViewportSession  # noqa: E402

W, H, BOUNCES = 256, 144, 8
CHECKPOINTS = (2.0, 4.0, 8.0)
CONFIGS = {
    "unguided": dict(use_guiding=False),
    "default (adaptive PATH)": dict(use_guiding=True, guiding_adaptive=True, guiding_estimator='PATH'),
    "PATH, always guided": dict(use_guiding=True, guiding_adaptive=False, guiding_estimator='PATH'),
    "PAPER, always guided": dict(use_guiding=True, guiding_adaptive=False, guiding_estimator='PAPER'),
}


def session(config, seed):
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", "door_ajar.blend"))
    scene = bpy.context.scene
    scene.render.engine = 'VXPG'
    p = scene.vxpg
    p.max_bounces = p.diffuse_bounces = p.glossy_bounces = p.transmission_bounces = BOUNCES
    p.filter_type = 'BOX'
    p.filter_width = 1.0
    p.viewport_samples = 0
    p.seed = seed
    for k, v in config.items():
        setattr(p, k, v)
    dg = bpy.context.evaluated_depsgraph_get()
    s = ViewportSession()
    s.update(dg)
    s.set_view_from_scene_camera(dg, W, H)
    return s


def run(config, seed, seconds, checkpoints):
    """Frames of the current job at the checkpoints: [(t, cpu_s, samples, rgb)]."""
    s = session(config, seed)
    t0, c0 = time.perf_counter(), time.process_time()
    out, k = [], 0
    last = None
    while k < len(checkpoints):
        f = s.frame()
        if f is not None and not f.preview and (last is None or f.version != last.version):
            last = f
            f_img = np.asarray(f.pixels)[..., :3].astype(np.float64).copy()
            last_img = f_img
        t = time.perf_counter() - t0
        if t >= checkpoints[k] and last is not None:
            out.append((t, time.process_time() - c0, last.samples, last_img))
            k += 1
        time.sleep(0.002)
    st = s.status()
    s.free()
    return out, st


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ref-seconds", type=float, default=60.0)
    args = ap.parse_args()
    addon.register()
    t_start = time.time()
    halves = []
    for seed in (901, 902):
        (res,), _ = run(CONFIGS["unguided"], seed, args.ref_seconds / 2, (args.ref_seconds / 2,))
        halves.append(res)
    ref = (halves[0][3] * halves[0][2] + halves[1][3] * halves[1][2]) / (halves[0][2] + halves[1][2])
    floor = rel_mse(halves[0][3], halves[1][3]) / 2
    rows = []
    for seed in (1, 2):
        for name, cfg in CONFIGS.items():  # interleaved
            frames, _ = run(cfg, seed, CHECKPOINTS[-1], CHECKPOINTS)
            for t, cpu, spp, img in frames:
                rows.append({"config": name, "seed": seed, "t": t, "cpu": cpu, "spp": spp,
                             "relmse": rel_mse(img, ref)})
            print(rows[-3:], flush=True)
    body = []
    for cp_i, cp in enumerate(CHECKPOINTS):
        base = np.mean([r["relmse"] for r in rows if r["config"] == "unguided"][cp_i::len(CHECKPOINTS)])
        for name in CONFIGS:
            rs = [r for r in rows if r["config"] == name][cp_i::len(CHECKPOINTS)]
            e = np.mean([r["relmse"] for r in rs])
            body.append([name, f"{cp:.0f}", f"{np.mean([r['cpu'] for r in rs]):.1f}",
                         f"{np.mean([r['spp'] for r in rs]):.0f}", f"{e:.4g}", f"{e / base:.2f}x"])
    info = machine()
    md = ["# Viewport convergence with guiding (door_ajar)\n",
          f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {info['cpu']} ({info['cores']} cores); "
          f"{(time.time() - t_start) / 60:.1f} min. {W}x{H} through the scene camera, {BOUNCES} bounces, box filter "
          "1 px, ViewportSession on all cores, seeds 1 and 2 interleaved, means over seeds; relMSE of the latest "
          f"full-resolution frame at each wall-clock checkpoint against an unguided viewport run of "
          f"{halves[0][2] + halves[1][2]} samples (noise floor {floor:.3g}). "
          "Rerun: `build/venv313/bin/python bench/bench_viewport_guiding.py`.\n",
          md_table(["configuration", "wall s", "CPU-s", "samples", "relMSE", "vs unguided"], body), ""]
    with open(os.path.join(RESULTS, "viewport_guiding.md"), "w") as f:
        f.write("\n".join(md))
    print("\n".join(md))
    os._exit(0)


if __name__ == "__main__":
    main()
