"""Instructions per path: a noise-free measure of the unguided renderer's cost for issue-10 work.
Wall and CPU times on a shared 2-core machine move by +-10 % between runs; the instructions the
render executes (valgrind's callgrind, only inside Renderer::render_tile, Embree included) move by
none, so a change of a few percent is visible in one run. Not a substitute for time: a cache miss
or a division counts as one instruction; bench_throughput.py is the timing.

Builds the native core of this checkout (and, with --base REV, of that revision in a temporary
git worktree) -O3 -g with symbols into build/instr/, renders door_ajar and cornell_box at 64x64,
8 bounces, on one thread under callgrind and reports instructions per path, Embree's share and the
largest costs by source file and function (inlined code counts where its source is).
Results: bench/results/instructions.md.

    build/venv313/bin/python bench/bench_instructions.py [--base 62879ee] [--reuse]
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import PY, ROOT, build_core_variant, machine, md_table, write_report  # noqa: E402

OUT = os.path.join(ROOT, "build", "instr")
CASES = [("door_ajar", 4), ("cornell_box", 8)]
SYMBOLS = ["cmake.define.VXPG_NOSTRIP=ON", "cmake.build-type=RelWithDebInfo",
           "cmake.define.CMAKE_CXX_FLAGS_RELWITHDEBINFO=-O3 -g -DNDEBUG"]
CHILD = """
import sys
sys.path.insert(0, {tools!r}); sys.path.insert(0, {root!r})
import bpy, addon
addon.register()
from vxpg_testkit.scenes import exported_sample
import vxpg_core
scn, settings = exported_sample({scene!r}, 64, 64, bounces=8)
st = vxpg_core.Renderer(scn, settings, 1).render({spp}, threads=1)
print("RESULT", st["paths"], st["rays"])
"""


def build(name, src):
    """The core of source tree `src` (a checkout's root), symbolized, into build/instr/<name>
    (with --reuse: the one built there before)."""
    if "--reuse" in sys.argv and os.path.isdir(os.path.join(OUT, name, "vxpg_core")):
        return os.path.join(OUT, name)
    deps = os.path.join(ROOT, "build", "deps")
    build_core_variant(os.path.join(OUT, name), SYMBOLS + [
        f"cmake.define.EMBREE4_ROOT={deps}/embree4", f"cmake.define.STB_INCLUDE_DIR={deps}/stb/include"],
        native=os.path.join(src, "native"))
    return os.path.join(OUT, name)


def measure(module_dir, scene, spp):
    data = os.path.join(OUT, f"{os.path.basename(module_dir)}_{scene}.callgrind")
    code = CHILD.format(tools=os.path.join(ROOT, "tools"), root=ROOT, scene=scene, spp=spp)
    r = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={data}",
                        "--toggle-collect=vxpg::Renderer::render_tile*", PY, "-c", code],
                       capture_output=True, text=True, cwd=ROOT, env=dict(os.environ, PYTHONPATH=module_dir))
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("RESULT")), None)
    collected = re.search(r"Collected : (\d+)", r.stderr)
    if line is None or collected is None:
        raise SystemExit(r.stdout[-2000:] + r.stderr[-3000:])
    paths, rays = (int(x) for x in line.split()[1:])
    return int(collected.group(1)), paths, rays, self_costs(data)


def self_costs(data):
    """(instructions, 'file:function [object]') of every function, exclusive of its callees."""
    ann = subprocess.run(["callgrind_annotate", "--inclusive=no", "--threshold=100", "--auto=no", data],
                         capture_output=True, text=True, check=True).stdout
    rows = []
    for ln in ann.split("file:function", 1)[-1].splitlines()[2:]:
        m = re.match(r"\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.*)", ln)
        if not m:
            break  # the end of the function table
        rows.append((int(m.group(1).replace(",", "")), m.group(2)))
    return rows


def where(name):
    """The source file of a row of callgrind_annotate (code inlined from a header counts there;
    Embree's stripped code as one name)."""
    if "libembree4" in name:
        return "Embree (traversal)"
    if "libm.so" in name:
        return "libm"
    return os.path.basename(name.partition(":")[0])


def main():
    t0 = time.time()
    base = sys.argv[sys.argv.index("--base") + 1] if "--base" in sys.argv else None
    variants = [("current", build("current", ROOT))]
    if base:
        tmp = tempfile.mkdtemp(prefix="vxpg_base_")
        subprocess.run(["git", "worktree", "add", "-q", "--detach", tmp, base], cwd=ROOT, check=True)
        try:
            variants.insert(0, (f"base {base}", build("base", tmp)))
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", tmp], cwd=ROOT, check=True)
            shutil.rmtree(tmp, ignore_errors=True)
    info = machine()
    md = ["# Instructions per path of the unguided renderer", "",
          f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {info['cpu']} ({info['cores']} cores). valgrind callgrind, "
          "instructions inside `Renderer::render_tile` (path tracing, Embree, film), one thread, 64², 8 bounces, "
          "box filter; the core built -O3 -g with symbols. Rerun: "
          f"`build/venv313/bin/python bench/bench_instructions.py{' --base ' + base if base else ''}`.", ""]
    summary, details = [], []
    for scene, spp in CASES:
        ref = None
        for label, mod in variants:
            total, paths, rays, rows = measure(mod, scene, spp)
            embree = sum(n for n, name in rows if "libembree4" in name)
            per_path = total / paths
            ref = ref or per_path
            summary.append([scene, label, f"{paths}", f"{rays / paths:.2f}", f"{per_path:,.0f}",
                            f"{100 * embree / total:.0f} %", f"{per_path / ref:.3f}"])
            if label == "current":
                merged = {}
                for n, name in rows:
                    merged[where(name)] = merged.get(where(name), 0) + n
                top = sorted(merged.items(), key=lambda kv: -kv[1])[:16]
                details += [f"## {scene}: instructions by source file (current)", "",
                            md_table(["source file (inlined code counts where it is written)",
                                      "instructions per path", "share"],
                                     [[k, f"{v / paths:,.0f}", f"{100 * v / total:.1f} %"] for k, v in top]), ""]
    md += [md_table(["scene", "core", "paths", "path rays per path", "instructions per path", "Embree",
                     "vs first row"], summary), ""] + details
    md.append(f"({time.time() - t0:.0f} s including the builds.)")
    write_report("instructions", md)


if __name__ == "__main__":
    main()
