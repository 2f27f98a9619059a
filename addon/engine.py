"""The RenderEngine: thin, delegates to sessions. Blender creates short-lived instances just to
collect passes, so __init__ does no work."""
import traceback

import bpy

from . import passes
from .final_render import FinalRender


class VXPGRenderEngine(bpy.types.RenderEngine):
    bl_idname = "VXPG"
    bl_label = "VXPG"
    bl_use_preview = False
    bl_use_shading_nodes_custom = False  # we translate Cycles/EEVEE shader nodes
    bl_use_eevee_viewport = True         # Material Preview shading uses EEVEE

    def __init__(self, *args, **kwargs):  # this signature is required by Blender 5.x
        super().__init__(*args, **kwargs)

    def update(self, data, depsgraph):
        pass  # export happens in render(), per view layer

    def render(self, depsgraph):
        try:
            FinalRender(self, depsgraph).run()
        except Exception as e:  # Blender swallows exceptions from render(): report them instead
            msg = f"VXPG: {e}"
            traceback.print_exc()
            self.report({'ERROR'}, msg)
            self.error_set(msg)

    def update_render_passes(self, scene=None, renderlayer=None):
        passes.register_passes(self, scene, renderlayer)


def register():
    bpy.utils.register_class(VXPGRenderEngine)


def unregister():
    bpy.utils.unregister_class(VXPGRenderEngine)
