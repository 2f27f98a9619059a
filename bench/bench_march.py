"""Does an x86-64-v3 (AVX2, FMA) build of the native core pay? Builds the module twice from this
checkout, with the default flags (x86-64, the wheels' baseline) and with -march=x86-64-v3, into
build/march/<variant>, and renders door_ajar and cornell_box with each (unguided, 8 bounces, 256²,
interleaved, 3 runs) through the CLI with PYTHONPATH pointing at the variant. Runtime dispatch
between two builds, as Cycles does for its kernels, is only worth its build time and wheel size if
this shows a gain. Results: bench/results/cpu_dispatch.md.

    build/venv313/bin/python bench/bench_march.py
"""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, bounce_sets, build_core_variant, machine, md_table, run_cli, write_report  # noqa: E402

VARIANTS = {"x86-64 (wheels)": "", "x86-64-v3": "-march=x86-64-v3"}
CASES = [("door_ajar", 128), ("cornell_box", 256)]


def build(name, flags):
    out = os.path.join(ROOT, "build", "march", name.split()[0])
    so = build_core_variant(out, [f"cmake.define.CMAKE_CXX_FLAGS={flags}"])
    return out, os.path.getsize(so)


def main():
    t0 = time.time()
    built = {name: build(name, flags) for name, flags in VARIANTS.items()}
    rates = {}
    for rep in range(3):
        for scene, spp in CASES:
            for name, (path, _) in built.items():
                os.environ["PYTHONPATH"] = path
                r = run_cli(os.path.join(ROOT, "sample_blends", scene + ".blend"),
                            os.path.join(ROOT, "build", "march", f"{scene}.exr"), samples=spp, resolution=(256, 256),
                            seed=rep, sets=bounce_sets(8) + ["use_guiding=0"])
                rates.setdefault((scene, name), []).append(r["spp"] / r["cpu_seconds"])
    os.environ.pop("PYTHONPATH", None)
    info = machine()
    base = list(VARIANTS)[0]
    rows = []
    for scene, _ in CASES:
        for name in VARIANTS:
            v = rates[(scene, name)]
            rows.append([scene, name, " / ".join(f"{x:.2f}" for x in v), f"{max(v):.2f}",
                         f"{max(v) / max(rates[(scene, base)]):.3f}x", f"{built[name][1] / 1e6:.1f} MB"])
    write_report("cpu_dispatch", [
        "# CPU dispatch: x86-64 vs x86-64-v3 build of the native core", "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M')} on {info['cpu']} ({info['cores']} cores), {time.time() - t0:.0f} s. "
        "Unguided, 8 bounces, 256², samples per CPU-second of the CLI process (3 interleaved runs, best "
        "compared). Rerun: `build/venv313/bin/python bench/bench_march.py`.", "",
        md_table(["scene", "build", "spp/CPU-s (runs)", "best", "vs x86-64", "module size"], rows), ""])


if __name__ == "__main__":
    main()
