"""Shared benchmark plumbing: run the CLI in a subprocess (one process per render, so process CPU
time is the render's own), machine description, markdown tables. What the benchmarks share with
the tests (EXR reading, relMSE and FLIP, scene .blends) is tools/vxpg_testkit's, re-exported here
so that a benchmark and a test measure the same way."""
import glob
import json
import os
import platform
import shutil
import subprocess
import sys
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))

from vxpg_testkit.exr import read_combined  # noqa: E402
from vxpg_testkit.scenes import MILLION_TRIANGLES, make_blend  # noqa: E402
from vxpg_testkit.stats import flip_ldr, rel_mse  # noqa: E402

__all__ = ["ROOT", "PY", "CLI", "RESULTS", "run_cli", "machine", "bounce_sets", "write_report", "md_table",
           "read_combined", "MILLION_TRIANGLES", "make_blend", "flip_ldr", "rel_mse"]
PY = sys.executable
CLI = os.path.join(ROOT, "tools", "vxpg_render.py")
RESULTS = os.path.join(ROOT, "bench", "results")


def run_cli(blend, out, engine="VXPG", samples=None, resolution=None, seed=None, time_limit=None, sets=(),
            png=False, frames=None):
    cmd = [PY, CLI, blend, "--out", out, "--engine", engine, "--force"]  # benchmarks reuse their scratch names
    if frames is not None:
        cmd += ["--frames", frames]
    if samples is not None:
        cmd += ["--samples", str(samples)]
    if resolution:
        cmd += ["--resolution", str(resolution[0]), str(resolution[1])]
    if seed is not None:
        cmd += ["--seed", str(seed)]
    if time_limit is not None:
        cmd += ["--time-limit", str(time_limit)]
    for s in sets:
        cmd += ["--set", s]
    if not png:
        cmd.append("--no-png")
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    lines = [ln for ln in p.stdout.strip().splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        raise RuntimeError(f"render failed ({p.returncode}): {' '.join(cmd)}\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")
    return json.loads(lines[-1])


def machine():
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "load": os.getloadavg(), "python": platform.python_version()}


def bounce_sets(n):
    return [f"max_bounces={n}", f"diffuse_bounces={n}", f"glossy_bounces={n}", f"transmission_bounces={n}"]


def write_report(name, md):
    """bench/results/<name>.md from a list of markdown blocks, echoed to stdout."""
    os.makedirs(RESULTS, exist_ok=True)
    with open(os.path.join(RESULTS, name + ".md"), "w") as f:
        f.write("\n".join(md))
    print("\n".join(md))


def md_table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        out.append("| " + " | ".join(str(x) for x in r) + " |")
    return "\n".join(out)


def build_core_variant(out, cmake_settings, native=os.path.join(ROOT, "native")):
    """Build the native core from this checkout (or the `native` folder of another source tree)
    with extra scikit-build settings (e.g. "cmake.define.X=Y") into `out` (its own CMake build
    folder `out`_build, so the wheels' cache is left alone), with Embree found through the rpath:
    put `out` first on PYTHONPATH to use it. Returns the module's path."""
    shutil.rmtree(out, ignore_errors=True)
    dist = out + "_dist"
    shutil.rmtree(dist, ignore_errors=True)
    settings = [a for kv in cmake_settings for a in ("-C", kv)]
    subprocess.run([PY, "-m", "pip", "wheel", native, "--no-build-isolation", "--no-deps", "-q",
                    "-w", dist, "-C", f"build-dir={out}_build", *settings], check=True)
    with zipfile.ZipFile(glob.glob(os.path.join(dist, "*.whl"))[0]) as z:
        z.extractall(out)
    so = glob.glob(os.path.join(out, "vxpg_core", "_core*.so"))[0]
    patchelf = os.path.join(os.path.dirname(PY), "patchelf")
    subprocess.run([patchelf, "--force-rpath", "--set-rpath", os.path.join(ROOT, "build", "deps", "embree4", "lib"), so],
                   check=True)
    return so
