"""The RenderEngine: thin, delegates to sessions. Blender creates short-lived instances just to
collect passes, so __init__ does no work."""
from __future__ import annotations

import traceback
from typing import TYPE_CHECKING

import bpy

from . import passes, viewport_redraw
from .final_render import FinalRender
from .viewport import ViewportSession
from .viewport_draw import ViewportDraw

if TYPE_CHECKING:
    from .persistent import PersistentScene


class VXPGRenderEngine(bpy.types.RenderEngine):
    bl_idname = "VXPG"
    bl_label = "VXPG"
    bl_use_preview = False
    bl_use_shading_nodes_custom = False  # we translate Cycles/EEVEE shader nodes
    bl_use_eevee_viewport = True         # Material Preview shading uses EEVEE

    def __init__(self, *args: object, **kwargs: object) -> None:  # this signature is required by Blender 5.x
        super().__init__(*args, **kwargs)
        self._viewport: ViewportSession | None = None  # created at the first view_update (Rendered shading only)
        self._draw: ViewportDraw | None = None
        self._viewport_error: str | None = None
        # final renders with Persistent Data: the kept scene (persistent.py)
        self.persistent: PersistentScene | None = None

    def __del__(self) -> None:
        vp = getattr(self, "_viewport", None)
        if vp is not None:
            vp.free()  # joins the native render thread before the scene goes away

    def update(self, data: bpy.types.BlendData, depsgraph: bpy.types.Depsgraph) -> None:
        pass  # export happens in render(), per view layer

    def render(self, depsgraph: bpy.types.Depsgraph) -> None:
        try:
            FinalRender(self, depsgraph).run()
        except Exception as e:  # Blender swallows exceptions from render(): report them instead
            msg = f"VXPG: {e}"
            traceback.print_exc()
            self.report({'ERROR'}, msg)
            self.error_set(msg)

    # -- viewport: thin shims around ViewportSession (sync, thread) and ViewportDraw (gpu) ------
    def view_update(self, context: bpy.types.Context, depsgraph: bpy.types.Depsgraph) -> None:
        try:
            if self._viewport is None:
                self._viewport = ViewportSession(depsgraph.scene.vxpg.threads)
            self._viewport.update(depsgraph, depsgraph.updates)
            self._viewport_error = None
            for w in self._viewport.sync.report.warnings:
                self.report({'WARNING'}, w)
            self._viewport.sync.report.warnings.clear()
        except Exception as e:  # never let an export error take the viewport (or Blender) down
            traceback.print_exc()
            self._viewport_error = f"VXPG: {e}"
            self.report({'ERROR'}, self._viewport_error)

    def view_draw(self, context: bpy.types.Context, depsgraph: bpy.types.Depsgraph) -> None:
        vp = self._viewport
        if vp is None:
            return
        try:
            vp.set_view_from_region(context.region, context.region_data, context.space_data, depsgraph.scene)
            frame = vp.frame()
            if self._draw is None:
                self._draw = ViewportDraw()
            self._draw.draw(self, depsgraph.scene, (context.region.width, context.region.height), frame,
                            vp.window(frame))
            vp.mark_drawn(frame)
            self.update_stats("", self._viewport_error or vp.stats_text())
            if vp.is_rendering():
                viewport_redraw.watch()  # redraws when the next pass is published (view_draw never waits)
        except Exception as e:
            traceback.print_exc()
            self.update_stats("", f"VXPG: {e}")

    def update_render_passes(self, scene: bpy.types.Scene | None = None,
                             renderlayer: bpy.types.ViewLayer | None = None) -> None:
        passes.register_passes(self, scene, renderlayer)


def register() -> None:
    bpy.utils.register_class(VXPGRenderEngine)


def unregister() -> None:
    viewport_redraw.unregister()
    bpy.utils.unregister_class(VXPGRenderEngine)
