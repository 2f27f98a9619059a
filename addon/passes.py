"""The one table of render passes: used by update_render_passes and by the pixel writer."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import bpy
    import numpy as np


@dataclass(frozen=True)
class Pass:
    name: str       # Blender pass name (also the key of the native pass dict)
    channels: int
    chan_id: str
    type: str       # 'COLOR' | 'VECTOR' | 'VALUE'
    enabled_by: str  # "" = always; "vl.<prop>" view layer flag; "vxpg.<prop>" our view-layer flag;
    #                  "scene.<prop>" our render setting (scene.vxpg)


PASSES = (
    Pass("Combined", 4, "RGBA", 'COLOR', ""),
    Pass("Noisy Image", 4, "RGBA", 'COLOR', "scene.use_denoising"),  # Combined before denoising
    Pass("Depth", 1, "Z", 'VALUE', "vl.use_pass_z"),
    Pass("Normal", 3, "XYZ", 'VECTOR', "vl.use_pass_normal"),
    Pass("Position", 3, "XYZ", 'VECTOR', "vl.use_pass_position"),
    Pass("Object Index", 1, "X", 'VALUE', "vl.use_pass_object_index"),
    Pass("Denoising Albedo", 3, "RGB", 'COLOR', "vxpg.use_pass_denoising_data"),
    Pass("Denoising Normal", 3, "XYZ", 'VECTOR', "vxpg.use_pass_denoising_data"),
    Pass("Sample Count", 1, "X", 'VALUE', "vxpg.use_pass_sample_count"),
    # Guiding debug passes (what the guide learned).
    Pass("VXPG Superpixel", 3, "RGB", 'COLOR', "vxpg.use_pass_guiding_debug"),
    Pass("VXPG Supervoxel", 3, "RGB", 'COLOR', "vxpg.use_pass_guiding_debug"),
    Pass("VXPG Voxel Importance", 1, "X", 'VALUE', "vxpg.use_pass_guiding_debug"),
    Pass("VXPG Guide PDF", 1, "X", 'VALUE', "vxpg.use_pass_guiding_debug"),
    Pass("VXPG Guided Acceptance", 1, "X", 'VALUE', "vxpg.use_pass_guiding_debug"),
)


def enabled(p: Pass, view_layer: bpy.types.ViewLayer | None, scene: bpy.types.Scene | None = None) -> bool:
    if not p.enabled_by:
        return True
    owner, prop = p.enabled_by.split(".")
    target = {"vl": view_layer, "vxpg": getattr(view_layer, "vxpg", None),
              "scene": getattr(scene, "vxpg", None)}[owner]
    return bool(getattr(target, prop, False))


def enabled_passes(view_layer: bpy.types.ViewLayer | None, scene: bpy.types.Scene | None = None) -> list[Pass]:
    return [p for p in PASSES if enabled(p, view_layer, scene)]


def register_passes(engine: bpy.types.RenderEngine, scene: bpy.types.Scene | None,
                    view_layer: bpy.types.ViewLayer | None) -> None:
    for p in enabled_passes(view_layer, scene):
        engine.register_pass(scene, view_layer, p.name, p.channels, p.chan_id, p.type)


def write_passes(render_layer: bpy.types.RenderLayer, native_passes: dict[str, np.ndarray]) -> None:
    """Fill every pass of a RenderResult layer from the native arrays (rows bottom-up)."""
    by_name = {p.name: p for p in PASSES}
    for rp in render_layer.passes:
        arr = native_passes.get(rp.name)
        if arr is None or rp.name not in by_name:
            continue
        if arr.shape[-1] != rp.channels:
            continue
        rp.rect.foreach_set(arr.reshape(-1))
