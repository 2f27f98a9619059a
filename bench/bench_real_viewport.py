"""Rendered viewport in a real Blender window: Debian's Blender 4.3 under Xvfb (Mesa llvmpipe),
door_ajar.blend, the 3D view maximised to the 1280x800 screen, guiding on (the file's settings).

    build/venv313/bin/python bench/bench_real_viewport.py [--reps 3] [--samples 16] [--screen 1280x800]
                                                          [--zip A.zip --zip B.zip]

Needs `make test-blender`'s chroot (tools/blender_chroot.sh ensure) and `make extension`. Each run
installs the zip into a fresh user directory, runs tests_blender/gui_viewport.py (a 12-step drag,
then camera view until --samples samples) and reads its result.json: pixel samples per second of
the full-resolution passes (as the header shows them), seconds to reach --samples, and the
navigation preview latency during the drag. Several --zip arguments compare builds in one run,
interleaved. Results: bench/results/viewport_real_blender.md.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, machine, md_table, write_report  # noqa: E402

CHROOT = os.path.join(ROOT, "tools", "blender_chroot.sh")
SCRATCH = os.path.join(ROOT, "build", "bench-real-viewport")

RUN = r'''
set -e
d=/scratch/$2; rm -rf $d && mkdir -p $d
export BLENDER_USER_RESOURCES=$d/user
blender --command extension install-file -r user_default -e $1 >$d/install.log 2>&1
bash /vxpg/tests_blender/gui_session.sh 79 $d $3 $4 || true
'''


def one(zip_path, tag, samples, screen):
    name = tag + ".zip"
    shutil.copy(zip_path, os.path.join(SCRATCH, name))
    env = dict(os.environ, VXPG_SCRATCH=SCRATCH)
    subprocess.run([CHROOT, "run", "bash", "-c", RUN, "run", f"/scratch/{name}", tag, str(samples), screen], env=env,
                   check=True, timeout=900)
    with open(os.path.join(SCRATCH, tag, "result.json")) as f:
        res = json.load(f)
    if not res.get("ok"):
        raise RuntimeError(f"{tag}: {res.get('error')}")
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--screen", default="1280x800", help="Xvfb screen = the maximised 3D view's region")
    ap.add_argument("--zip", action="append", help="extension zips to compare (default: dist/vxpg-0.1.0.zip)")
    args = ap.parse_args()
    zips = args.zip or [os.path.join(ROOT, "dist", "vxpg-0.1.0.zip")]
    os.makedirs(SCRATCH, exist_ok=True)
    runs = {z: [] for z in zips}
    for rep in range(args.reps):
        for k, z in enumerate(zips):
            runs[z].append(one(z, f"run{k}_{rep}", args.samples, args.screen))
    rows = []
    for z, rs in runs.items():
        rate = [r["pixel_samples_per_second"] / 1e6 for r in rs]
        secs = [r["seconds_to_samples"] for r in rs]
        lat = [d["latency_s"] * 1e3 for r in rs for d in r["drag"]]
        prev = all(d["preview"] for r in rs for d in r["drag"])
        rows.append([os.path.basename(z), f"{rs[0]['render_size'][0]}x{rs[0]['render_size'][1]}",
                     f"{np.median(rate):.2f} ({min(rate):.2f}-{max(rate):.2f})", f"{np.median(secs):.1f}",
                     f"{np.median(lat):.1f} (max {max(lat):.1f})", "yes" if prev else "NO",
                     f"{np.median([r['first_image_seconds'] for r in rs]):.2f}"])
    md = ["# Rendered viewport in a real Blender (Debian 4.3.2, Xvfb + llvmpipe)", "",
          f"Machine: {machine()['cpu']}, {machine()['cores']} cores. door_ajar.blend, 3D view maximised to the "
          f"{args.screen} screen, guiding on, "
          f"{args.reps} runs per build, interleaved; medians (range). Rerun: "
          "`build/venv313/bin/python bench/bench_real_viewport.py`.", "",
          md_table(["build", "region", "Msamples/s (full-res passes)", f"s to {args.samples} samples",
                    "drag: change -> preview (ms)", "every drag step a preview", "first image after Rendered (s)"],
                   rows), ""]
    write_report("viewport_real_blender" + ("" if args.screen == "1280x800" else "_" + args.screen), md)


if __name__ == "__main__":
    main()
