"""Runs inside a real Blender GUI (under Xvfb): Rendered shading in a full-window 3D view.

    blender FILE.blend --python gui_viewport.py -- OUT_DIR SAMPLES

Drives the session from a bpy.app.timers state machine, as a user would act between frames:
  1. maximise the 3D view, switch it to Rendered shading (perspective user view);
  2. "drag": change the view rotation 12 times at ~15 Hz, recording after each change how long
     until the engine showed a new image and whether it was the navigation-resolution preview;
  3. camera view, fit the camera frame, wait for SAMPLES full-resolution samples;
  4. screenshot the X screen (xwd | convert), write result.json (region and camera-frame
     rectangles in screen pixels, the measured rate, the header text) and quit.
Errors are written to result.json too; the log is checked for tracebacks by the test.
"""
import json
import math
import os
import subprocess
import sys
import time
import traceback

import bpy
from bpy_extras.view3d_utils import location_3d_to_region_2d
from mathutils import Quaternion

OUT, WANT = sys.argv[sys.argv.index("--") + 1], int(sys.argv[sys.argv.index("--") + 2])
res = {"ok": False, "drag": []}
st = {"phase": "start", "t": time.perf_counter(), "drag_i": 0}


def viewport_module():
    return next(m for n, m in sys.modules.items() if n.endswith(".addon.viewport"))


def session():
    live = list(viewport_module().ViewportSession.live)
    return live[0] if live else None


def view3d():
    win = bpy.context.window_manager.windows[0]
    area = max((a for a in win.screen.areas if a.type == 'VIEW_3D'), key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == 'WINDOW')
    return win, area, region, area.spaces.active


def shoot(png):
    subprocess.run(f"xwd -root -silent | convert xwd:- {png}", shell=True, check=True, timeout=60)


def finish(error=None):
    if error:
        res["error"] = error
    with open(os.path.join(OUT, "result.json"), "w") as f:
        json.dump(res, f, indent=1)
    bpy.context.preferences.view.use_save_prompt = False
    bpy.ops.wm.quit_blender()
    return None


class View:
    """What a phase acts on this tick: the clock and the (maximised) 3D view."""

    def __init__(self):
        self.now = time.perf_counter()
        self.win, self.area, self.region, self.space = view3d()

    def override(self):
        return bpy.context.temp_override(window=self.win, area=self.area, region=self.region)


def go(phase, delay):
    st["phase"], st["t"] = phase, time.perf_counter()
    return delay


def phase_start(v):
    with v.override():
        bpy.ops.screen.screen_full_area(use_hide_panels=True)
    return go("shade", 0.5)


def phase_shade(v):
    v.space.overlay.show_overlays = False  # the image only (grid and outlines would bias the comparison)
    v.space.shading.type = 'RENDERED'
    v.space.region_3d.view_perspective = 'PERSP'
    res["region"] = [v.region.width, v.region.height]
    return go("warm", 0.2)


def phase_warm(v):  # first image of the initial view (scene export, first passes)
    s = session()
    if s is None or s.frame() is None or s.frame().preview:
        if v.now - st["t"] > 120:
            return finish("no viewport image within 120 s of switching to Rendered shading")
        return 0.1
    res["first_image_seconds"] = v.now - st["t"]
    return go("drag", 0.05)


def phase_drag(v):  # one view change per tick; the previous change's response is measured first
    s = session()
    if st["drag_i"] > 0:  # the view change restarted the render and its preview is on screen
        f = s.frame()
        res["drag"].append({"job_changed": s._job > st["job_before"] and f.job == s._job,
                            "preview": bool(f.preview), "size": [f.width, f.height],
                            "latency_s": s.status()["first_frame_seconds"]})  # native: job start -> preview
    if st["drag_i"] >= 12:
        return go("camera", 0.05)
    st["drag_i"] += 1
    st["job_before"] = s._job
    rv3d = v.space.region_3d
    rv3d.view_rotation = Quaternion((0, 0, 1), math.radians(2.0)) @ rv3d.view_rotation
    v.area.tag_redraw()
    return 1.0 / 15


def phase_camera(v):
    v.space.region_3d.view_perspective = 'CAMERA'
    with v.override():
        bpy.ops.view3d.view_center_camera()
    return go("converge", 0.3)


def phase_converge(v):
    s = session()
    f = s.frame()
    if f is None or f.preview or f.samples < WANT or f.job != s._job:
        if v.now - st["t"] > 240:
            return finish(f"fewer than {WANT} viewport samples after 240 s")
        return 0.2
    stv = s.status()
    res["samples"] = f.samples
    res["render_size"] = [f.width, f.height]
    res["pixel_samples_per_second"] = stv["samples_per_second"] * f.width * f.height
    res["passes_per_second"] = stv["samples_per_second"]
    res["seconds_to_samples"] = v.now - st["t"]
    res["header"] = s.stats_text()
    s.renderer.set_paused(True)  # hold the image still for the screenshot
    return go("shoot", 0.5)  # let Blender draw the final image


def phase_shoot(v):
    scene = bpy.context.scene
    cam = scene.camera
    corners = [cam.matrix_world @ c for c in cam.data.view_frame(scene=scene)]
    pts = [location_3d_to_region_2d(v.region, v.space.region_3d, c) for c in corners]
    xs, ys = [p.x for p in pts], [p.y for p in pts]
    # Region coordinates are bottom-up inside the window; the window sits at the screen origin
    # (no window manager under Xvfb). Screen rows are top-down.
    res["window"] = [v.win.x, v.win.y, v.win.width, v.win.height]
    res["region_origin"] = [v.region.x, v.region.y]
    res["camera_frame_region"] = [min(xs), min(ys), max(xs), max(ys)]
    res["screenshot"] = os.path.join(OUT, "viewport.png")
    shoot(res["screenshot"])
    # A second shot with overlays: the header text (samples, rate) as the user sees it.
    ov = v.space.overlay
    ov.show_overlays = True
    for name in ("show_floor", "show_axis_x", "show_axis_y", "show_cursor", "show_object_origins",
                 "show_outline_selected", "show_extras", "show_relationship_lines"):
        if hasattr(ov, name):
            setattr(ov, name, False)
    ov.show_text = True
    ov.show_stats = False
    v.area.tag_redraw()
    return go("shoot_overlay", 0.5)


def phase_shoot_overlay(v):
    res["screenshot_header"] = os.path.join(OUT, "viewport_header.png")
    shoot(res["screenshot_header"])
    res["ok"] = True
    return finish()


PHASES = {"start": phase_start, "shade": phase_shade, "warm": phase_warm, "drag": phase_drag,
          "camera": phase_camera, "converge": phase_converge, "shoot": phase_shoot,
          "shoot_overlay": phase_shoot_overlay}


def step():
    """The timer: run the current phase; its return value is the delay to the next tick."""
    try:
        return PHASES[st["phase"]](View())
    except Exception:
        return finish(traceback.format_exc())


bpy.app.timers.register(step, first_interval=1.0)
