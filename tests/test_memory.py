"""The up-front memory estimate (final_render.memory_estimate: the core's own per-pixel sizes,
the pass copies, Blender's result buffers, the denoiser, the exported scene) against the peak RSS a
render really adds, measured in a fresh process (peak reset through /proc/self/clear_refs)."""
import os
import subprocess
import sys
import textwrap

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.parametrize("sample, width, height, guiding, prefilter", [
    ("door_ajar", 1920, 1080, False, None),
    ("door_ajar", 1920, 1080, True, None),
    ("interior", 960, 540, False, "FAST"),
])
def test_memory_estimate_within_20_percent_of_peak_rss(sample, width, height, guiding, prefilter):
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {os.path.join(ROOT, 'tests')!r}); sys.path.insert(0, {ROOT!r})
        import bpy, addon
        addon.register()
        from helpers import open_sample
        from addon import final_render

        def status(key):
            with open("/proc/self/status") as f:
                return next(int(ln.split()[1]) * 1024 for ln in f if ln.startswith(key))

        scene = open_sample({sample!r})
        scene.render.resolution_x, scene.render.resolution_y = {width}, {height}
        scene.render.resolution_percentage = 100
        scene.vxpg.samples = 1
        scene.vxpg.use_guiding = {guiding}
        scene.vxpg.use_denoising = {prefilter is not None}
        if {prefilter!r}:
            scene.vxpg.denoising_prefilter = {prefilter!r}
        bpy.context.evaluated_depsgraph_get()
        base = status("VmRSS:")
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")  # the peak (VmHWM) starts again from here
        bpy.ops.render.render()
        st = final_render.LAST_STATS[-1]
        print("RESULT", status("VmHWM:") - base, st["memory_estimate"], st["denoise_seconds"] is not None)
        addon.unregister()
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("RESULT")), None)
    assert line, r.stdout[-2000:] + r.stderr[-3000:]
    measured, estimate, denoised = line.split()[1:]
    measured, estimate = int(measured), int(estimate)
    assert denoised == str(prefilter is not None)
    assert 0.8 * measured <= estimate <= 1.2 * measured, \
        f"estimate {estimate / 2**20:.0f} MiB vs measured peak {measured / 2**20:.0f} MiB"
