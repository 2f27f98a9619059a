"""Where a path's time goes: a perf profile of the unguided renderer, the "before" of issue-10 work
and the way to measure its "after". Builds the native core from this checkout with -O3 -g and
symbols kept (VXPG_NOSTRIP) into build/profile (its own CMake build folder: the wheels' cache is
left alone), renders door_ajar and cornell_box at 256², 8 bounces, on one thread under
`perf record`, and reports the render's own time (the core, Embree, libm; Python start-up, bpy and
the export left out) by library and by function (inlined callees count in their caller).
Results: bench/results/profile.md.

    build/venv313/bin/python bench/bench_profile.py
"""
import os
import re
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import PY, ROOT, build_core_variant, machine, md_table, write_report  # noqa: E402

OUT = os.path.join(ROOT, "build", "profile")
CASES = [("door_ajar", 24), ("cornell_box", 48)]
CORE, EMBREE, LIBM = "_core.cpython-313-x86_64-linux-gnu.so", "libembree4.so.4", "libm.so.6"
# What the numbers say for issue 10's targets (kept with the tables so a rerun shows the same text).
READING = """## Reading

- Embree's traversal is 27-31 % of the render time (24-25 % of the instructions,
  `bench/results/instructions.md`): packet or wavefront traversal can speed up only that part.
  Camera rays, the coherent ones a packet would batch, are 22 % (door_ajar) and 42 % (cornell_box)
  of the rays `rtcIntersect1` traces, so even a 2x faster traversal for them would save under 2 %
  and 4 % of a path: not built.
- The Sobol-Burley sampler (`Rng::uniform`, sobol.h: hashing per 2D group for the first 24
  dimensions) is the largest cost of our own, 7-8 % of the time and 15-16 % of the instructions;
  vector arithmetic (math.h, inlined everywhere) 17-19 % of the instructions; the rest is spread
  over shading, light sampling and the film, none above 10 %.
- `surface_at` (hit -> shading point) 5-7 %, `lobe_sample` 6-7 % (the cosine-hemisphere draw),
  `sample_light` ~5 %; on the Cornell box the spherical rectangle sampling of the area light
  (`spherical_rect_*` and `acos`) ~8 %."""

CHILD = """
import sys, time
sys.path.insert(0, {tools!r}); sys.path.insert(0, {root!r})
import bpy, addon
addon.register()
from vxpg_testkit.scenes import exported_sample
import vxpg_core
scn, settings = exported_sample({scene!r}, 256, 256, bounces=8)
r = vxpg_core.Renderer(scn, settings, 1)
t = time.process_time()
st = r.render({spp}, threads=1)
dt = time.process_time() - t
print("RESULT", st["samples_done"] / dt, st["rays"] / st["paths"])
addon.unregister()
"""


def build():
    build_core_variant(OUT, ["cmake.define.VXPG_NOSTRIP=ON", "cmake.build-type=RelWithDebInfo",
                             "cmake.define.CMAKE_CXX_FLAGS_RELWITHDEBINFO=-O3 -g -DNDEBUG"])


def report_rows(data, sort, dsos=None):
    cmd = ["perf", "report", "-i", data, "--no-children", "--sort", sort, "--stdio", "-g", "none"]
    if dsos:
        cmd += ["--dsos", dsos]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    rows = []
    for ln in out.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+(?:\[\.\]\s+)?(.*?)\s*(?:-\s+-\s*)?$", ln)
        if m and not ln.startswith("#"):
            rows.append((float(m.group(1)), m.group(2).strip()))
    return rows


def profile(scene, spp):
    data = os.path.join(OUT, f"{scene}.perf")
    env = dict(os.environ, PYTHONPATH=OUT)
    code = CHILD.format(tools=os.path.join(ROOT, "tools"), root=ROOT, scene=scene, spp=spp)
    r = subprocess.run(["perf", "record", "-g", "-F", "1999", "-o", data, PY, "-c", code], capture_output=True,
                       text=True, env=env, cwd=ROOT)
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("RESULT")), None)
    if line is None:
        raise SystemExit(r.stdout[-2000:] + r.stderr[-3000:])
    spp_cpu, rays = (float(x) for x in line.split()[1:])
    dso = {n: p for p, n in report_rows(data, "dso")}
    parts = {"our code (_core)": dso.get(CORE, 0), "Embree (BVH traversal)": dso.get(EMBREE, 0),
             "libm (sincos, acos)": dso.get(LIBM, 0)}
    total = sum(parts.values())
    funcs = [(p, n) for p, n in report_rows(data, "symbol", f"{CORE},{LIBM}") if not n.startswith("0x")][:14]
    return spp_cpu, rays, total, {k: v / total for k, v in parts.items()}, [(n, p / total) for p, n in funcs]


def main():
    t0 = time.time()
    build()
    info = machine()
    md = ["# Profile: where the unguided renderer's time goes", "",
          f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {info['cpu']} ({info['cores']} cores). Core built -O3 -g with symbols (same flags as the wheels otherwise), one render "
          "thread, 256², 8 bounces, `perf record -F 1999`. Shares are of the render's own samples (the core, "
          "Embree, libm); inlined functions count in their callers. Rerun: "
          "`build/venv313/bin/python bench/bench_profile.py`.", ""]
    for scene, spp in CASES:
        spp_cpu, rays, total, parts, funcs = profile(scene, spp)
        md += [f"## {scene} ({spp} spp: {spp_cpu:.2f} spp per CPU-second on one thread, {rays:.2f} path rays per "
               f"path; render work {total:.0f} % of the process's samples)", "",
               md_table(["where", "share of render work"], [[k, f"{100 * v:.0f} %"] for k, v in parts.items()]), "",
               md_table(["function", "share of render work"], [[f"`{re.split(r'[(<]', n)[0]}`", f"{100 * v:.1f} %"]
                                                               for n, v in funcs]), ""]
    md += [READING, "", f"({time.time() - t0:.0f} s including the build; spp per CPU-second here is under perf.)"]
    write_report("profile", md)


if __name__ == "__main__":
    main()
