"""Open Image Denoise cost per 1920x1080 frame for each input/prefilter/quality setting, through
addon/denoise.py and the library Blender ships (best of 2; the cost does not depend on the image,
so the frame is synthetic). Results: bench/results/oidn.md.

    build/venv313/bin/python bench/bench_oidn.py
"""
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, machine, md_table, write_report  # noqa: E402

CASES = [("RGB", "NONE", "HIGH"), ("RGB_ALBEDO_NORMAL", "FAST", "HIGH"), ("RGB_ALBEDO_NORMAL", "ACCURATE", "HIGH"),
         ("RGB_ALBEDO_NORMAL", "ACCURATE", "BALANCED"), ("RGB_ALBEDO_NORMAL", "FAST", "FAST")]


def main():
    import bpy  # noqa: F401  (Blender's library folder)
    sys.path.insert(0, ROOT)
    from addon import denoise
    h, w = 1080, 1920
    rng = np.random.default_rng(0)
    color = rng.random((h, w, 4), dtype=np.float32)
    albedo = rng.random((h, w, 3), dtype=np.float32)
    normal = rng.random((h, w, 3), dtype=np.float32) * 2 - 1
    denoise.denoise(color[:64, :64])  # load the library and create the device
    rows = []
    for inputs, prefilter, quality in CASES:
        best = None
        for _ in range(2):
            t, c = time.perf_counter(), time.process_time()
            denoise.denoise(color, albedo if inputs != "RGB" else None,
                            normal if inputs == "RGB_ALBEDO_NORMAL" else None, prefilter, quality)
            r = (time.perf_counter() - t, time.process_time() - c)
            best = r if best is None or r[0] < best[0] else best
        rows.append([inputs, prefilter, quality, f"{best[0]:.2f}", f"{best[1]:.2f}"])
    m = machine()
    write_report("oidn", ["# Open Image Denoise per 1920x1080 frame", "",
                          f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {m['cpu']} ({m['cores']} cores); library "
                          f"`{os.path.relpath(denoise.load().path, ROOT)}`. Rerun: "
                          "`build/venv313/bin/python bench/bench_oidn.py`.", "",
                          md_table(["input passes", "prefilter", "quality", "wall s", "CPU s"], rows), ""])


if __name__ == "__main__":
    main()
