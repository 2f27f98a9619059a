"""The up-front memory estimate (final_render.memory_estimate: the core's own per-pixel sizes,
the pass copies, Blender's result buffers, the denoiser, the exported scene) against the peak RSS a
render really adds, measured in a fresh process (peak reset through /proc/self/clear_refs)."""
import pytest

from helpers import run_child


@pytest.mark.parametrize("sample, width, height, guiding, prefilter", [
    ("door_ajar", 1920, 1080, False, None),
    ("door_ajar", 1920, 1080, True, None),
    ("interior", 960, 540, False, "FAST"),
])
def test_memory_estimate_within_20_percent_of_peak_rss(sample, width, height, guiding, prefilter):
    measured, estimate, denoised = run_child(f"""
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
    """)
    measured, estimate = int(measured), int(estimate)
    assert denoised == str(prefilter is not None)
    assert 0.8 * measured <= estimate <= 1.2 * measured, \
        f"estimate {estimate / 2**20:.0f} MiB vs measured peak {measured / 2**20:.0f} MiB"


def test_available_memory_follows_mem_available_and_the_address_space_limit():
    """The core's available_memory (every automatic limit's basis) is MemAvailable without a
    limit, and what is left under RLIMIT_AS with one (a farm's ulimit -v)."""
    free, mem_available, limited, headroom = run_child("""
        import resource
        import vxpg_core
        with open("/proc/meminfo") as f:
            mem_available = next(int(ln.split()[1]) * 1024 for ln in f if ln.startswith("MemAvailable:"))
        free = vxpg_core.available_memory()
        with open("/proc/self/statm") as f:
            mapped = int(f.read().split()[0]) * resource.getpagesize()
        headroom = 1 << 30
        resource.setrlimit(resource.RLIMIT_AS, (mapped + headroom, resource.RLIM_INFINITY))
        print("RESULT", free, mem_available, vxpg_core.available_memory(), headroom)
    """, blender=False)
    free, mem_available, limited, headroom = int(free), int(mem_available), int(limited), int(headroom)
    assert abs(free - mem_available) < 0.1 * mem_available
    assert 0.9 * headroom < limited <= headroom
