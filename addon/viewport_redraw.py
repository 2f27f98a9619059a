"""Redraw the Rendered viewports when a new image is ready, not continuously.

view_draw never waits for the render thread, so something must ask Blender for the next draw.
Calling `RenderEngine.tag_redraw()` from every view_draw while rendering redraws the whole
window as fast as Blender can (under software OpenGL that takes a core from the renderer). One
`bpy.app.timers` poll (60 Hz) instead tags the Rendered 3D views only when a session has a
newer image than the one drawn, and unregisters itself when no session is rendering.
"""
from __future__ import annotations

import traceback
from typing import TYPE_CHECKING

import bpy

from .viewport import ViewportSession

if TYPE_CHECKING:
    from collections.abc import Iterator

INTERVAL = 1.0 / 60.0


def _rendered_view3d_areas() -> Iterator[bpy.types.Area]:
    wm = bpy.context.window_manager
    for window in (wm.windows if wm is not None else ()):
        for area in window.screen.areas:
            if area.type == 'VIEW_3D' and area.spaces.active.shading.type == 'RENDERED':
                yield area


def _poll() -> float | None:
    try:
        return _redraw_if_needed()
    except Exception:  # a dropped timer would freeze the viewport until the next interaction
        traceback.print_exc()
        return INTERVAL


def _redraw_if_needed() -> float | None:
    sessions = list(ViewportSession.live)
    if any(s.needs_redraw() for s in sessions):
        for area in _rendered_view3d_areas():
            area.tag_redraw()
    if any(s.is_rendering() or s.needs_redraw() for s in sessions):
        return INTERVAL
    return None  # nothing can change any more: the next view_update/view_draw re-arms the poll


def watch() -> None:
    """Make sure the poll runs (called from view_draw while the image can still change)."""
    if not bpy.app.timers.is_registered(_poll):
        bpy.app.timers.register(_poll, first_interval=INTERVAL)


def unregister() -> None:
    if bpy.app.timers.is_registered(_poll):
        bpy.app.timers.unregister(_poll)
