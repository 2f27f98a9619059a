"""Viewport (Rendered shading) session: incremental scene sync + a native background render thread.

Plain class, independent of the `gpu` module, so headless tests drive it through
bpy.app.handlers.depsgraph_update_post exactly as RenderEngine.view_update would:

    session.update(depsgraph, depsgraph.updates)   # view_update
    session.set_view(camera_dict)                  # view_draw: region matrices (or the scene camera)
    frame = session.frame()                        # view_draw: latest finished image, never waits

Every change stops the native thread (it stops within one 16x16 tile), applies the edit to the
dynamic scene and starts a new progressive job: one reduced-resolution unguided pass first (fast
feedback), then full-resolution passes (guided when guiding is on) up to the viewport sample limit.
"""
from __future__ import annotations

import time
import weakref
from typing import TYPE_CHECKING, Any

from .export import camera as export_camera
from .export.sync import SceneSync
from .final_render import settings_dict
from .native import core
from .viewport_denoise import DenoiseOptions, ViewportDenoiser

if TYPE_CHECKING:
    from collections.abc import Iterable

    import bpy

    from .export.sync import SyncChanges
    from .properties import VXPGRenderSettings
    from .viewport_denoise import DenoisedFrame


class Frame:
    """The latest image: width, height, version, samples, preview, pixels ((h, w, 4) float32)."""

    def __init__(self, d: dict[str, Any]) -> None:
        self.width, self.height = d["width"], d["height"]
        self.version, self.samples, self.preview = d["version"], d["samples"], d["preview"]
        self.job = d["job"]
        self.pixels = d["pixels"]
        self.albedo, self.normal = d.get("albedo"), d.get("normal")  # with denoising guides only
    denoised = False


class ViewportSession:
    # sessions alive now (the redraw poll, the real-Blender tests)
    live: weakref.WeakSet[ViewportSession] = weakref.WeakSet()

    def __init__(self, threads: int = 0) -> None:
        self.sync = SceneSync()
        self.renderer = core().InteractiveRenderer(threads)
        self.view: dict[str, Any] | None = None  # the native camera dict of the view
        self._settings: dict[str, Any] | None = None
        self._limits = (4, 1024)
        self._frame: Frame | None = None
        self._job = 0
        self._change_time: float | None = None
        self._drawn_version = 0
        self._drawn_denoised = 0
        self._denoise: DenoiseOptions | None = None  # DenoiseOptions while viewport denoising is on
        self._denoiser: ViewportDenoiser | None = None  # created at the first use
        # job -> render region [x, y, w, h] of its view (None: whole view)
        self._windows: dict[int, list[int] | None] = {}
        self._empty_view = False  # the render region is empty: nothing to show
        self.errors: list[str] = []
        ViewportSession.live.add(self)

    # -- inputs --------------------------------------------------------------------------------
    def update(self, depsgraph: bpy.types.Depsgraph,
               updates: Iterable[bpy.types.DepsgraphUpdate] | None = None) -> SyncChanges:
        """view_update: sync the edits (full export the first time) and restart if anything changed."""
        scene = depsgraph.scene
        props = scene.vxpg
        first = self.sync.scn is None
        self.renderer.stop()  # edits need the scene to themselves
        t = time.perf_counter()
        ch = self.sync.full(depsgraph) if first else self.sync.update(depsgraph, updates or ())
        settings = settings_dict(scene, props)
        limits = (int(props.viewport_pixel_size), int(props.viewport_samples))
        denoise = denoise_options(props)
        self.renderer.set_paused(bool(props.viewport_pause))
        aux_changed = (denoise is not None and denoise.aux) != (self._denoise is not None and self._denoise.aux)
        if denoise != self._denoise and self._denoiser is not None:
            self._denoiser.reset_error()  # a settings change retries a denoiser that failed
        self._denoise = denoise
        if ch.any or settings != self._settings or limits != self._limits or aux_changed or not self._running():
            self._settings, self._limits = settings, limits
            self._restart(t)
        return ch

    def set_view(self, camera: dict[str, Any]) -> bool:
        """view_draw: the view to render (a native camera dict); restarts only when it changed."""
        if camera == self.view:
            return False
        t = time.perf_counter()
        self.renderer.stop()
        self.view = camera
        self._restart(t)
        return True

    def set_view_from_region(self, region: bpy.types.Region, rv3d: bpy.types.RegionView3D,
                             space: bpy.types.SpaceView3D, scene: bpy.types.Scene | None = None) -> bool:
        return self.set_view(export_camera.region_camera_dict(region, rv3d, space, scene))

    def window(self, frame: Frame | DenoisedFrame | None) -> list[int] | None:
        """Where `frame` goes in the region: (x, y, w, h), or None for the whole region."""
        return self._windows.get(frame.job) if frame is not None else None

    def set_view_from_scene_camera(self, depsgraph: bpy.types.Depsgraph, width: int, height: int) -> bool:
        return self.set_view(export_camera.camera_dict(depsgraph, width, height, self.sync.report))

    # -- outputs -------------------------------------------------------------------------------
    def frame(self) -> Frame | DenoisedFrame | None:
        """Latest image to show (a Frame) or None; copies only when a newer one exists. After a
        change the previous image stays on screen until the new job's first one arrives. With
        viewport denoising: the newest denoised image of the current job once there is one."""
        if self._empty_view:
            return None
        d = self.renderer.frame(self._frame.version if self._frame is not None else 0)
        if d is not None:
            self._frame = Frame(d)
        if self._denoise is None:
            return self._frame
        den = self._denoiser_for_job()
        den.submit(self._frame, self._denoise)
        return den.result() or self._frame

    def _active_denoiser(self) -> ViewportDenoiser | None:
        """The denoiser while viewport denoising is on and one was started, else None."""
        return self._denoiser if self._denoise is not None else None

    def _denoiser_for_job(self) -> ViewportDenoiser:
        if self._denoiser is None:
            self._denoiser = ViewportDenoiser()
        self._denoiser.set_job(self._job)
        return self._denoiser

    def status(self) -> dict[str, Any]:
        st = self.renderer.status()
        if st["error"] and st["error"] not in self.errors:
            self.errors.append(st["error"])
        return st

    def stats_text(self) -> str:
        """The viewport header line: samples so far of the limit and the measured pixel-sample
        rate (full-resolution passes), or that the navigation preview is showing."""
        st = self.status()
        f = self._frame
        if st["error"]:
            return f"VXPG: {st['error']}"
        den_note = ""
        den = self._active_denoiser()
        if den is not None:
            if den.error:
                den_note = f" | {den.error}"
            else:
                shown = den.result()
                if shown is not None and shown.job == self._job:
                    den_note = f" | Denoised at {shown.samples}"
        if f is None or f.job != self._job:
            return "Rendering"
        if f.preview:
            return "Navigating (preview)"
        limit = self._limits[1]
        rate = st["samples_per_second"] * f.width * f.height * 1e-6
        text = f"Sample {f.samples}/{limit}" if limit > 0 else f"Sample {f.samples}"
        return f"{text} | {rate:.2f} Msamples/s{den_note}"

    def needs_redraw(self) -> bool:
        """True when a newer image than the last one drawn is waiting (the redraw poll)."""
        if self.renderer.status()["version"] > self._drawn_version:
            return True
        den = self._active_denoiser()
        shown = den.result() if den is not None else None
        return shown is not None and shown.version > self._drawn_denoised

    def mark_drawn(self, frame: Frame | DenoisedFrame | None) -> None:
        if frame is not None:
            self._drawn_version = max(self._drawn_version, frame.version)
            if frame.denoised:
                self._drawn_denoised = max(self._drawn_denoised, frame.version)

    def is_rendering(self) -> bool:
        """True while the image can still change (view_draw keeps requesting redraws)."""
        st = self.renderer.status()
        den = self._active_denoiser()
        denoising = den is not None and den.busy()
        return st["running"] or denoising or (self._frame is None or self._frame.version < st["version"])

    def wait_denoised(self, samples: int = 1, timeout: float = 60.0) -> Frame | DenoisedFrame | None:
        """Tests: block until a denoised image of the current job with at least `samples`
        samples is shown (or the denoiser failed); returns what frame() returns."""
        end = time.perf_counter() + timeout
        while time.perf_counter() < end:
            f = self.frame()
            if (f is not None and f.denoised and f.job == self._job and f.samples >= samples) or \
                    (self._denoiser is not None and self._denoiser.error):
                return f
            time.sleep(0.002)
        return self.frame()

    def wait(self, samples: int | None = None, timeout: float = 60.0) -> Frame | DenoisedFrame | None:
        """Tests and benchmarks: block until the current job has an image (with at least `samples`
        full-resolution samples if given) or has ended; returns the latest Frame or None."""
        end = time.perf_counter() + timeout
        while True:
            f = self.frame()
            if f is not None and f.job == self._job and (samples is None or f.samples >= samples):
                return f
            st = self.status()
            if st["job"] == self._job and not st["running"] and (f is None or f.version >= st["version"]):
                return f
            if time.perf_counter() > end:
                return f
            time.sleep(0.0005)

    @property
    def change_time(self) -> float | None:
        """perf_counter() when the last restart was requested (latency measurements)."""
        return self._change_time

    def free(self) -> None:
        self.renderer.stop()
        if self._denoiser is not None:
            self._denoiser.free()
            self._denoiser = None
        self._frame = None
        ViewportSession.live.discard(self)

    # -- internals -----------------------------------------------------------------------------
    def _running(self) -> bool:
        return self.renderer.status()["running"]

    def _restart(self, t_change: float) -> None:
        self._change_time = t_change
        if self.view is None or self.sync.scn is None or self._settings is None:
            return
        pixel_size, samples = self._limits
        aux = self._denoise is not None and self._denoise.aux
        window = self.view.get("window")
        self._empty_view = window is not None and (window[2] <= 0 or window[3] <= 0)
        if self._empty_view:
            self.renderer.stop()  # the render region is outside the view: show nothing
            self._frame = None
            return
        self._job = self.renderer.start(self.sync.scn, self._settings, self.view, pixel_size, samples, aux)
        self._windows = {j: w for j, w in self._windows.items() if j >= self._job - 4}
        self._windows[self._job] = window


def denoise_options(props: VXPGRenderSettings) -> DenoiseOptions | None:
    """The viewport's DenoiseOptions from the render settings, or None when it is off."""
    if not props.use_viewport_denoising:
        return None
    return DenoiseOptions(props.denoising_input_passes, props.denoising_prefilter, props.denoising_quality,
                          props.viewport_denoising_start_sample, props.threads)
