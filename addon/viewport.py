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
import time
import weakref

from .export import camera as export_camera
from .export.sync import SceneSync
from .final_render import settings_dict
from .native import core


class Frame:
    """The latest image: width, height, version, samples, preview, pixels ((h, w, 4) float32)."""

    def __init__(self, d):
        self.width, self.height = d["width"], d["height"]
        self.version, self.samples, self.preview = d["version"], d["samples"], d["preview"]
        self.job = d["job"]
        self.pixels = d["pixels"]


class ViewportSession:
    live = weakref.WeakSet()  # sessions alive now (the redraw poll, the real-Blender tests)

    def __init__(self, threads=0):
        self.sync = SceneSync()
        self.renderer = core().InteractiveRenderer(threads)
        self.view = None
        self._settings = None
        self._limits = (4, 1024)
        self._frame = None
        self._job = 0
        self._change_time = None
        self._drawn_version = 0
        self.errors = []
        ViewportSession.live.add(self)

    # -- inputs --------------------------------------------------------------------------------
    def update(self, depsgraph, updates=None):
        """view_update: sync the edits (full export the first time) and restart if anything changed."""
        scene = depsgraph.scene
        props = scene.vxpg
        first = self.sync.scn is None
        self.renderer.stop()  # edits need the scene to themselves
        t = time.perf_counter()
        ch = self.sync.full(depsgraph) if first else self.sync.update(depsgraph, updates or ())
        settings = settings_dict(scene, props)
        limits = (int(props.viewport_pixel_size), int(props.viewport_samples))
        self.renderer.set_paused(bool(props.viewport_pause))
        if ch.any or settings != self._settings or limits != self._limits or not self._running():
            self._settings, self._limits = settings, limits
            self._restart(t)
        return ch

    def set_view(self, camera):
        """view_draw: the view to render (a native camera dict); restarts only when it changed."""
        if camera == self.view:
            return False
        t = time.perf_counter()
        self.renderer.stop()
        self.view = camera
        self._restart(t)
        return True

    def set_view_from_region(self, region, rv3d, space):
        return self.set_view(export_camera.region_camera_dict(region, rv3d, space))

    def set_view_from_scene_camera(self, depsgraph, width, height):
        return self.set_view(export_camera.camera_dict(depsgraph, width, height, self.sync.report))

    # -- outputs -------------------------------------------------------------------------------
    def frame(self):
        """Latest finished image (a Frame) or None; copies only when a newer one exists. After a
        change the previous image stays on screen until the new job's first one arrives."""
        d = self.renderer.frame(self._frame.version if self._frame is not None else 0)
        if d is not None:
            self._frame = Frame(d)
        return self._frame

    def status(self):
        st = self.renderer.status()
        if st["error"] and st["error"] not in self.errors:
            self.errors.append(st["error"])
        return st

    def stats_text(self):
        """The viewport header line: samples so far of the limit and the measured pixel-sample
        rate (full-resolution passes), or that the navigation preview is showing."""
        st = self.status()
        f = self._frame
        if st["error"]:
            return f"VXPG: {st['error']}"
        if f is None or f.job != self._job:
            return "Rendering"
        if f.preview:
            return "Navigating (preview)"
        limit = self._limits[1]
        rate = st["samples_per_second"] * f.width * f.height * 1e-6
        text = f"Sample {f.samples}/{limit}" if limit > 0 else f"Sample {f.samples}"
        return f"{text} | {rate:.2f} Msamples/s"

    def needs_redraw(self):
        """True when a newer image than the last one drawn is waiting (the redraw poll)."""
        return self.renderer.status()["version"] > self._drawn_version

    def mark_drawn(self, frame):
        if frame is not None:
            self._drawn_version = max(self._drawn_version, frame.version)

    def is_rendering(self):
        """True while the image can still change (view_draw keeps requesting redraws)."""
        st = self.renderer.status()
        return st["running"] or (self._frame is None or self._frame.version < st["version"])

    def wait(self, samples=None, timeout=60.0):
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
    def change_time(self):
        """perf_counter() when the last restart was requested (latency measurements)."""
        return self._change_time

    def free(self):
        self.renderer.stop()
        self._frame = None
        ViewportSession.live.discard(self)

    # -- internals -----------------------------------------------------------------------------
    def _running(self):
        return self.renderer.status()["running"]

    def _restart(self, t_change):
        self._change_time = t_change
        if self.view is None or self.sync.scn is None or self._settings is None:
            return
        pixel_size, samples = self._limits
        self._job = self.renderer.start(self.sync.scn, self._settings, self.view, pixel_size, samples)
