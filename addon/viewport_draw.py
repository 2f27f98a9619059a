"""Thin GPU shim for RenderEngine.view_draw: upload the latest viewport frame and draw it.

Shader choice: the documented Python-engine template (bpy.types.RenderEngine example) is
blend_set('ALPHA_PREMULT') -> bind_display_space_shader(scene) -> gpu_extras.presets.draw_texture_2d
-> unbind_display_space_shader() -> blend_set('NONE').  draw_texture_2d binds the builtin 'IMAGE'
shader itself (batch.draw(shader)), but in Blender 4.x/5.x bind_display_space_shader binds that very
same builtin (GPU_SHADER_3D_IMAGE, rna_render.cc) and no OCIO code: the viewport's float
colour buffer is display-transformed (OCIO) as a whole when it reaches the screen
(gpu_viewport_draw_colormanaged).  So draw_texture_2d loses nothing, and it must keep
is_scene_linear_with_rec709_srgb_target=False, or the image would be transformed twice.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

    import bpy
    import numpy.typing as npt

    from .viewport import Frame
    from .viewport_denoise import DenoisedFrame

HALF_MAX = 65504.0


def to_half_range(pixels: npt.ArrayLike) -> np.ndarray:
    """float32 (h, w, 4) -> new contiguous float32 copy, NaN -> 0, +-inf/out-of-range -> +-HALF_MAX."""
    out = np.nan_to_num(np.asarray(pixels, dtype=np.float32), copy=True,
                        nan=0.0, posinf=HALF_MAX, neginf=-HALF_MAX)
    np.clip(out, -HALF_MAX, HALF_MAX, out=out)
    return np.ascontiguousarray(out, dtype=np.float32)


class ViewportDraw:
    """Holds the GPU texture between draws; re-creates it only when the frame size or frame version changes."""

    def __init__(self, gpu_module: Any = None, presets_module: Any = None) -> None:
        # None -> the real `gpu` / `gpu_extras.presets`, imported lazily at the first draw
        # (they cannot be imported in background mode); tests pass stand-ins with the same calls.
        self._gpu = gpu_module
        self._presets = presets_module
        self._texture: Any = None  # a gpu.types.GPUTexture
        self._key: tuple[int, int, int, bool] | None = None  # (width, height, version, denoised) of the texture

    def _modules(self) -> tuple[Any, Any]:
        if self._gpu is None:
            import gpu
            self._gpu = gpu
        if self._presets is None:
            from gpu_extras import presets
            self._presets = presets
        return self._gpu, self._presets

    def _upload(self, gpu: Any, frame: Frame | DenoisedFrame) -> None:
        w, h = int(frame.width), int(frame.height)
        key = (w, h, frame.version, bool(getattr(frame, "denoised", False)))
        if self._texture is not None and key == self._key:
            return
        data = to_half_range(frame.pixels).reshape(-1)
        if data.size != w * h * 4:
            raise ValueError(f"frame pixels have {data.size} floats, expected {w}x{h}x4")
        # Buffer wraps the contiguous numpy memory (buffer protocol); GPUTexture copies it.
        buf = gpu.types.Buffer('FLOAT', w * h * 4, data)
        self._texture = gpu.types.GPUTexture((w, h), format='RGBA16F', data=buf)
        self._key = key

    def draw(self, engine: bpy.types.RenderEngine, scene: bpy.types.Scene, region_size: tuple[int, int],
             frame: Frame | DenoisedFrame | None, window: Sequence[int] | None = None) -> None:
        """Draw `frame` stretched over (0, 0)-region_size, or over `window` (x, y, w, h in region
        pixels: the render region); a None frame draws nothing."""
        if frame is None or frame.width <= 0 or frame.height <= 0:
            return
        gpu, presets = self._modules()
        self._upload(gpu, frame)
        region_w, region_h = region_size
        gpu.state.blend_set('ALPHA_PREMULT')
        engine.bind_display_space_shader(scene)
        try:
            if window is None:
                presets.draw_texture_2d(self._texture, (0, 0), region_w, region_h)
            else:
                presets.draw_texture_2d(self._texture, (window[0], window[1]), window[2], window[3])
        finally:
            engine.unbind_display_space_shader()
            gpu.state.blend_set('NONE')

    def free(self) -> None:
        """Drop the texture (the GPU memory goes with the last reference)."""
        self._texture = None
        self._key = None
