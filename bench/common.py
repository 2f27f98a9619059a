"""Shared benchmark plumbing: run the CLI in a subprocess (one process per render, so process CPU
time is the render's own), machine description, markdown tables."""
import json
import os
import platform
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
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


def read_combined(path):
    """Combined RGB of a multilayer EXR written by Blender, (H, W, 3) float32, top row first."""
    import OpenEXR
    import numpy as np
    with OpenEXR.File(path, separate_channels=True) as f:
        ch = {n: c for p in f.parts for n, c in p.channels.items()}
    return np.stack([np.asarray(ch[f"ViewLayer.Combined.{c}"].pixels) for c in "RGB"], axis=-1).astype(np.float32)


def rel_mse(img, ref, eps=0.01, trim=0.0):
    import numpy as np
    err = ((img - ref) ** 2 / (ref ** 2 + eps)).mean(axis=-1).ravel()
    if trim > 0:
        k = int(len(err) * (1 - trim))
        err = np.partition(err, k)[:k]
    return float(err.mean())


def flip_ldr(img, ref):
    """Mean LDR FLIP after the protocol's tone map sRGB(clip(0.18 / mean(ref) * x))."""
    import numpy as np
    import flip_evaluator
    s = 0.18 / max(float(ref.mean()), 1e-8)

    def tm(x):
        x = np.clip(x * s, 0, 1)
        return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055).astype(np.float32)
    return float(flip_evaluator.evaluate(tm(ref), tm(img), "LDR")[1])


# A ~1M-triangle object: Suzanne with Subdivision level 5 in front of the camera, one area light.
MILLION_TRIANGLES = """
bpy.ops.mesh.primitive_monkey_add(size=2.0, location=(0, 0, 0))
ob = bpy.context.active_object
mod = ob.modifiers.new('Subsurf', 'SUBSURF'); mod.levels = mod.render_levels = 5
m.light('Light', 'AREA', (0, -2, 3), energy=200.0, size=2.0)
m.camera((0, -5, 0), (0, 0, 0), lens=50)
"""


def make_blend(path, body):
    """Save a .blend built by `body` (Python run in a fresh bpy process with `bpy`, the add-on
    registered, `m` = tools/make_sample_blends.py and `scene` = its reset() scene)."""
    import subprocess
    code = (f"import bpy, sys\nsys.path.insert(0, {os.path.join(ROOT, 'tools')!r}); sys.path.insert(0, {ROOT!r})\n"
            "import addon; addon.register()\nimport make_sample_blends as m\nscene = m.reset()\n" + body +
            f"\nscene.render.engine = 'VXPG'\nbpy.ops.wm.save_as_mainfile(filepath={path!r})\n")
    subprocess.run([PY, "-c", code], check=True, capture_output=True)
