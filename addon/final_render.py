"""Final (F12 / batch) render session: export, progressive sample passes, passes to Blender."""
from __future__ import annotations

import os
import threading
import time
from typing import TYPE_CHECKING, Any

from . import denoise, passes
from .export import export_depsgraph
from .native import core
from .persistent import PersistentScene

if TYPE_CHECKING:
    import bpy
    import numpy as np
    import vxpg_core

    from .engine import VXPGRenderEngine
    from .export import ExportResult
    from .properties import VXPGRenderSettings

_cancel = threading.Event()


def request_cancel() -> None:
    """Ask the running final render to stop (like Esc); safe from any thread."""
    _cancel.set()


class CancelWatch:
    """A native CancelFlag set within ~50 ms of Esc (or request_cancel) while native phases run
    that cannot ask Blender themselves: the BVH build, the guide's set-up, the world bake. A
    thread polls engine.test_break(), which only reads Blender's break flag."""

    POLL = 0.05

    def __init__(self, engine: bpy.types.RenderEngine) -> None:
        self.engine = engine
        self.flag = core().CancelFlag()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="vxpg-cancel-watch", daemon=True)

    def _watch(self) -> None:
        while not self._done.wait(self.POLL):
            if _cancel.is_set() or self.engine.test_break():
                self.flag.set()
                return

    def __enter__(self) -> vxpg_core.CancelFlag:
        self._thread.start()
        return self.flag

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        self._thread.join()


# Last render's numbers, read by the CLI and the tests (one entry per view layer rendered).
LAST_STATS: list[dict[str, Any]] = []

FILTERS = {'BOX': 0, 'BLACKMAN_HARRIS': 1}
def resolution(scene: bpy.types.Scene) -> tuple[int, int]:
    r = scene.render
    return (int(r.resolution_x * r.resolution_percentage / 100),
            int(r.resolution_y * r.resolution_percentage / 100))


def border_window(scene: bpy.types.Scene, width: int, height: int) -> tuple[int, int, int, int] | None:
    """The render region (Ctrl-B) in pixels from the bottom left, (x, y, w, h), or None for the
    whole frame. Computed as Blender's pipeline does (border * size in float32, truncated), so
    the result is exactly the rectangle Blender expects from the engine."""
    import numpy as np
    r = scene.render
    if not r.use_border:
        return None
    f32 = np.float32
    x0, x1 = int(f32(r.border_min_x) * f32(width)), int(f32(r.border_max_x) * f32(width))
    y0, y1 = int(f32(r.border_min_y) * f32(height)), int(f32(r.border_max_y) * f32(height))
    if x1 <= x0 or y1 <= y0:
        raise RuntimeError("The render region is empty: draw a larger region (Ctrl-B) or turn Render Region off")
    if (x0, y0, x1, y1) == (0, 0, width, height):
        return None
    return x0, y0, x1 - x0, y1 - y0


def check_resolution(width: int, height: int, props: VXPGRenderSettings) -> None:
    if width <= 0 or height <= 0:
        raise RuntimeError(f"Invalid resolution {width}x{height}: both sides must be at least 1 pixel")


# The binding's averaged copies of the film (Renderer.passes: 19 floats, 9 more with guiding).
_PASS_COPY_FLOATS, _GUIDE_PASS_COPY_FLOATS = 19, 9
# Denoising: OIDN's scratch (its networks' activations) with our input and output copies, by
# prefilter, measured at High quality with OIDN 2.5 (bpy 5.3) at 960x540 and 1920x1080, which
# agree within 2 % per pixel (so it is per-pixel memory; tests/test_memory.py checks one).
_DENOISE_BYTES_PER_PIXEL = {'ACCURATE': 820, 'FAST': 540, 'NONE': 680}


def memory_estimate(width: int, height: int, scene: bpy.types.Scene, props: VXPGRenderSettings,
                    view_layer: bpy.types.ViewLayer, scn: vxpg_core.Scene | None = None) -> int:
    """Bytes a final render of width x height needs: the native film, adaptive sampling and
    guide (Renderer.bytes_per_pixel, from the core's own structures), the binding's averaged pass
    copies, Blender's render result (the engine's layer, the result it is merged into, a byte
    display buffer), the denoiser's buffers, and the exported scene if given (meshes, instances,
    textures, BVHs: Scene.memory_bytes). tests/test_memory.py holds it to measured peak RSS."""
    native = core().Renderer.bytes_per_pixel(settings_dict(scene, props))
    copies = 4 * (_PASS_COPY_FLOATS + (_GUIDE_PASS_COPY_FLOATS if props.use_guiding else 0))
    result = 2 * 4 * sum(p.channels for p in passes.enabled_passes(view_layer, scene)) + 4
    denoise = _DENOISE_BYTES_PER_PIXEL.get(props.denoising_prefilter, 820) if props.use_denoising else 0
    return width * height * (native + copies + result + denoise) + (scn.memory_bytes if scn is not None else 0)


def check_memory(width: int, height: int, scene: bpy.types.Scene, props: VXPGRenderSettings,
                 view_layer: bpy.types.ViewLayer, scn: vxpg_core.Scene | None = None) -> int:
    """Refuse (RuntimeError) a render whose memory estimate exceeds Max Film Memory, or whose part
    still to allocate (all but the exported scene, which is in memory already) exceeds 80 % of
    what the process may still take; returns the estimate."""
    rest = memory_estimate(width, height, scene, props, view_layer)
    need = rest + (scn.memory_bytes if scn is not None else 0)
    cap, avail = props.max_film_memory * 2 ** 30, 0.8 * core().available_memory()
    if need > cap or rest > avail:
        what = "film, guide, textures and BVHs" if scn is not None else "film and guide"
        raise RuntimeError(f"Resolution {width}x{height} needs about {need / 2**30:.1f} GiB of memory ({what}; "
                           f"{rest / 2**30:.1f} GiB still to allocate), more than allowed: Max Film Memory "
                           f"{cap / 2**30:.1f} GiB, available {avail / 2**30:.1f} GiB; lower the resolution or "
                           "render with a border")
    return need


def settings_dict(scene: bpy.types.Scene, props: VXPGRenderSettings) -> dict[str, Any]:
    seed = props.seed + (scene.frame_current if props.use_animated_seed else 0)
    return {"max_bounces": props.max_bounces, "diffuse_bounces": props.diffuse_bounces,
            "glossy_bounces": props.glossy_bounces, "transmission_bounces": props.transmission_bounces,
            "film_transparent": bool(scene.render.film_transparent), "seed": int(seed) & 0x7FFFFFFF,
            "sampling_pattern": props.sampling_pattern,
            "russian_roulette": props.russian_roulette, "russian_roulette_depth": props.russian_roulette_depth,
            "filter_type": FILTERS[props.filter_type], "filter_width": float(props.filter_width),
            "guiding": bool(props.use_guiding), "guiding_resolution": props.guiding_resolution,
            "guiding_fit_to_primary": bool(props.guiding_fit_to_primary),
            "guiding_superpixel_size": props.guiding_superpixel_size, "guiding_supervoxels": props.guiding_supervoxels,
            "guiding_fuzzy": bool(props.guiding_fuzzy), "guiding_mode": props.guiding_mode,
            "guiding_second_bounce": bool(props.guiding_second_bounce), "guiding_mis": props.guiding_mis,
            "guiding_global_only": bool(props.guiding_global_only), "guiding_estimator": props.guiding_estimator,
            "guiding_bsdf_fraction": float(props.guiding_bsdf_fraction),
            "guiding_learn_bsdf_fraction": bool(props.guiding_learn_bsdf_fraction),
            "guiding_region_size": props.guiding_region_size, "guiding_adaptive": bool(props.guiding_adaptive),
            "guiding_primary_tables": props.guiding_primary_tables,
            "use_adaptive_sampling": bool(props.use_adaptive_sampling),
            "adaptive_threshold": float(props.adaptive_threshold), "adaptive_min_samples": props.adaptive_min_samples}


def adaptive_summary(sample_count: np.ndarray, renderer: vxpg_core.Renderer) -> dict[str, Any]:
    """Samples per pixel of an adaptive render: mean, min, max, and the minimum it started from."""
    c = sample_count.reshape(-1)
    return {"mean": float(c.mean()), "min": int(c.min()), "max": int(c.max()),
            "min_samples": renderer.adaptive_min_samples, "converged": bool(renderer.converged)}


def guide_summary(g: dict[str, Any]) -> str:
    """' | guiding kept: guided 21 %, accepted 90 %' for the status line; the adaptive trial's
    outcome first ('guiding off: no gain' when it chose unguided passes)."""
    decision = g.get("adaptive_decision", "OFF")
    if decision == "UNGUIDED":
        return " | guiding off: no gain in this frame"
    head = {"GUIDED": " | guiding kept", "TRIAL": " | guiding on trial"}.get(decision, " | guiding")
    if g.get("estimator") != "PATH":
        return head
    att = g.get("guided_attempts_per_bounce", [])
    acc = g.get("acceptance_per_bounce", [])
    tried = sum(att)
    accepted = sum(a * r for a, r in zip(att, acc)) / tried if tried else 0.0
    return f"{head}: guided {100 * g['guided_fraction']:.0f} %, accepted {100 * accepted:.0f} %"


class FinalRender:
    """One render() call of the engine for one view layer."""

    UPDATE_INTERVAL = 1.0  # seconds between intermediate result uploads

    def __init__(self, engine: VXPGRenderEngine, depsgraph: bpy.types.Depsgraph) -> None:
        self.engine = engine
        self.depsgraph = depsgraph
        self.scene = depsgraph.scene
        self.props = self.scene.vxpg
        self.view_layer = depsgraph.view_layer_eval
        self.warnings: list[str] = []  # warnings of the render itself (the export's are in its report)
        self.memory_estimate: int | None = None  # bytes (memory_estimate), set once the scene is exported

    def _denoise(self, native_passes: dict[str, np.ndarray]) -> float | None:
        """Replace Combined by its denoised image, keeping the raw one as Noisy Image; returns the
        seconds taken, or None (with a warning, the noisy image kept) when denoising failed."""
        props = self.props
        noisy = native_passes["Combined"]
        native_passes["Noisy Image"] = noisy
        self.engine.update_stats("", "Denoising")
        t = time.perf_counter()
        try:
            native_passes["Combined"] = denoise.denoise_passes(
                native_passes, props.denoising_input_passes, props.denoising_prefilter, props.denoising_quality,
                props.threads)
        except denoise.DenoiseError as e:
            self.warnings.append(f"Denoising skipped: {e}")
            self.engine.report({'WARNING'}, f"VXPG: Denoising skipped: {e}")
            print(f"VXPG: Denoising skipped: {e}")
            return None
        return time.perf_counter() - t

    def _export(self, width: int, height: int,
                cancel: vxpg_core.CancelFlag) -> tuple[ExportResult, vxpg_core.GuideCache | None]:
        """(ExportResult, GuideCache or None): with Persistent Data the engine's kept scene,
        updated with what changed since its last frame; otherwise a fresh export."""
        engine = self.engine
        if not self.scene.render.use_persistent_data:
            engine.persistent = None  # free what an earlier persistent render kept
            return export_depsgraph(self.depsgraph, width, height, engine, cancel=cancel), None
        if getattr(engine, "persistent", None) is None:
            engine.persistent = PersistentScene()
        store = engine.persistent
        return store.export(self.depsgraph, width, height, engine, cancel=cancel), store.guide_cache

    def _prepare(self, width: int, height: int, window: tuple[int, int, int, int] | None,
                 flag: vxpg_core.CancelFlag
                 ) -> tuple[ExportResult, vxpg_core.Renderer, vxpg_core.GuideCache | None] | None:
        """(ExportResult, Renderer, GuideCache or None), or None when Esc stopped the export, BVH
        build, world bake or the guide's set-up (the stats then say cancelled; there is no image)."""
        engine, props = self.engine, self.props
        engine.update_stats("", "Exporting scene")
        try:
            exported, cache = self._export(width, height, flag)
            for w in exported.report.warnings:
                engine.report({'WARNING'}, w)
                print(w)
            self.memory_estimate = check_memory(width if window is None else window[2],
                                                height if window is None else window[3], self.scene, props,
                                                self.view_layer, exported.scene)
            engine.update_stats("", "Preparing guide" if props.use_guiding else "Preparing")
            renderer = core().Renderer(exported.scene, settings_dict(self.scene, props), props.threads, window,
                                       cache, flag)
            return exported, renderer, cache
        except core().Cancelled as e:
            engine.persistent = None  # a half-built scene is not kept for the next frame
            engine.update_stats("", f"Cancelled ({e})")
            LAST_STATS.append({"view_layer": self.view_layer.name, "spp": 0, "cancelled": True,
                               "cancelled_in": str(e), "warnings": [], "first_sample_seconds": None,
                               "export_seconds": None, "scene_seconds": None, "triangles": None,
                               "denoise_seconds": None})
            return None

    def _render_passes(self, renderer: vxpg_core.Renderer, result: bpy.types.RenderResult, t0: float,
                       pixels: int) -> tuple[float | None, bool]:
        """Sample passes until the sample count, the time limit (counted from t0), convergence
        or Esc; uploads the image about once a second. Returns (first-sample seconds, cancelled)."""
        engine, props = self.engine, self.props
        samples, time_limit = props.samples, props.time_limit
        first_sample = None
        last_upload = time.perf_counter()

        def progress(done: int, total: int, frac: float) -> bool:
            elapsed = time.perf_counter() - t0
            rate = done * pixels / max(elapsed, 1e-9) / 1e6
            engine.update_stats("", f"Sample {done}/{total} | {elapsed:.1f} s | {rate:.2f} Msamples/s")
            engine.update_progress(min(1.0, (done + frac) / max(total, 1)))
            return not (engine.test_break() or _cancel.is_set())

        chunk = 1
        while renderer.samples_done < samples and not renderer.converged:
            remaining = 0.0
            if time_limit > 0:
                remaining = time_limit - (time.perf_counter() - t0)
                if remaining <= 0 and renderer.samples_done > 0:
                    break
                remaining = max(remaining, 1e-3)
            target = min(samples, renderer.samples_done + chunk)
            c0 = time.perf_counter()
            st = renderer.render(target, remaining, props.threads, progress)
            if st["callback_error"]:
                raise RuntimeError(f"progress callback failed: {st['callback_error']}")
            if first_sample is None and renderer.samples_done > 0:
                first_sample = time.perf_counter() - t0
            if st["cancelled"]:
                return first_sample, True
            if renderer.samples_done < target:
                break  # the time limit (or adaptive convergence) stopped the native loop in this chunk
            # Grow chunks until one takes about a second, so uploads stay cheap and regular.
            if time.perf_counter() - c0 < self.UPDATE_INTERVAL / 2:
                chunk *= 2
            if time.perf_counter() - last_upload > self.UPDATE_INTERVAL and renderer.samples_done < samples:
                passes.write_passes(result.layers[0], renderer.passes())
                engine.update_result(result)
                last_upload = time.perf_counter()
        return first_sample, False

    def run(self) -> dict[str, Any] | None:
        engine, props = self.engine, self.props
        _cancel.clear()
        t0 = time.perf_counter()
        cpu0 = time.process_time()
        width, height = resolution(self.scene)
        window = border_window(self.scene, width, height)
        out_w, out_h = (window[2], window[3]) if window else (width, height)
        check_resolution(out_w, out_h, props)
        check_memory(out_w, out_h, self.scene, props, self.view_layer)  # before exporting anything
        # Esc reaches the native phases that cannot call back (BVH build, guide set-up and
        # rebuilds, the world bake) through the watcher's flag, for the whole render.
        with CancelWatch(engine) as flag:
            prepared = self._prepare(width, height, window, flag)
            if prepared is None:
                return None
            exported, renderer, cache = prepared
            # Blender's result covers the render region only (it pastes it into the full frame
            # itself unless Crop to Render Region is on), so the engine writes from (0, 0).
            result = engine.begin_result(0, 0, out_w, out_h, layer=self.view_layer.name)
            layer = result.layers[0]
            first_sample, cancelled = self._render_passes(renderer, result, t0, out_w * out_h)
        native_passes = renderer.passes()
        denoise_seconds = self._denoise(native_passes) if props.use_denoising and renderer.samples_done else None
        passes.write_passes(layer, native_passes)
        engine.end_result(result)  # a cancelled render keeps its partial image
        wall = time.perf_counter() - t0
        spp = renderer.samples_done
        stats = {"view_layer": self.view_layer.name, "spp": spp, "wall_seconds": wall,
                 "cpu_seconds": time.process_time() - cpu0, "resolution": [width, height],
                 "border": list(window) if window else None,
                 "first_sample_seconds": first_sample, "cancelled": cancelled,
                 "denoise_seconds": denoise_seconds, "memory_estimate": self.memory_estimate,
                 "memory_native": renderer.memory_bytes, "memory_scene": exported.scene.memory_bytes,
                 "warnings": list(exported.report.warnings) + self.warnings, **{k: v for k, v in exported.stats.items()
                                                                 if k != "camera"}}
        done = f"Done: {spp} samples in {wall:.2f} s" + (" (cancelled)" if cancelled else "")
        if denoise_seconds is not None:
            done += f" | denoised in {denoise_seconds:.2f} s"
        if cache is not None:  # persistent data: renders so far that reused the guide's geometry
            stats["persistent"]["guide_cache_hits"] = cache.hits
        if props.use_adaptive_sampling:
            stats["adaptive"] = adaptive_summary(native_passes["Sample Count"], renderer)
        if renderer.guiding:
            stats["guide"] = renderer.guide_stats()
            done += guide_summary(stats["guide"])
        LAST_STATS.append(stats)
        engine.update_stats("", done)
        if os.environ.get("VXPG_VERBOSE"):
            print("VXPG:", stats)
        return stats
