"""Blender images -> native image textures, each exported once per render and shared.

8-bit images stay 8-bit natively with a 256-entry table to scene-linear (a 4K texture costs
64 MB, not 256 MB); float images (EXR/HDR) are exported as float32, which Blender already holds
in scene-linear. Two paths:
  - unedited PNG / BMP / TGA files (external or packed) are decoded natively, on all cores, after
    the materials are translated (index() reserves the slot, finish() fills it): Blender never
    loads them, so neither its decode time nor its copy of the pixels is paid;
  - everything else (JPEG, EXR, 16-bit, generated or painted images, and any file the native
    decoder refuses) is read through Image.pixels with one foreach_get.
"""
from __future__ import annotations

import os
from typing import TYPE_CHECKING

import bpy
import numpy as np

from ..native import core

from .images import (_LINEAR_EXACT, _SRGB_EXACT, _SRGB_LUT, MISSING_RGBA, _is_linear_name, interpolates_srgb_codes,
                     linear_to_srgb)

if TYPE_CHECKING:
    import builtins
    from collections.abc import Sequence

    import vxpg_core

    from . import ExportReport



def decode_table(colorspace: str) -> tuple[np.ndarray, bool, bool]:
    """(256-entry byte -> table, approximated?, sRGB-encoded?) for an 8-bit image in this colour
    space, with the same colour-space rules as images.py (HDRI worlds).

    Like Cycles, sRGB images keep their sRGB codes (k/255) through interpolation and are decoded
    to linear after the lookup (sRGB-encoded = True); data and linear images interpolate k/255;
    other spaces (approximated: Blender's OCIO is not exposed to Python) are converted to linear
    first, as Cycles converts them on load."""
    codes = (np.arange(256) / 255.0).astype(np.float32)
    if colorspace in _LINEAR_EXACT:
        return codes, False, False
    if colorspace in _SRGB_EXACT:
        return codes, False, True
    if _is_linear_name(colorspace):
        return codes, True, False
    return _SRGB_LUT, True, False


# Premultiplied 8-bit images: Blender's Image.pixels returns them unpremultiplied. Cycles up to 5.0
# renders the file's premultiplied bytes; from 5.1 on it takes Blender's unpremultiplied bytes as
# they are (both measured: tests/test_textures.py::test_image_alpha_order_matches_cycles).
PREMUL_BYTES_AS_FILE = bpy.app.version < (5, 1, 0)


def default_texture_limit() -> int:
    """Half of the memory this process may still take: the limit when the scene sets none."""
    return core().available_memory() // 2


def texture_limit(scene: bpy.types.Scene) -> int:
    """The scene's texture memory limit in bytes (Max Texture Memory, 0 = automatic)."""
    gib = float(getattr(scene.vxpg, "max_texture_memory", 0.0))
    return int(gib * 2 ** 30) if gib > 0 else default_texture_limit()


class TextureTable:
    """bpy Image -> native image id (one export per image and alpha mode)."""


    NATIVE_FORMATS = ('.png', '.bmp', '.tga')

    def __init__(self, scn: vxpg_core.Scene, report: ExportReport, threads: int = 0,
                 limit_bytes: int | None = None) -> None:
        self._scn = scn
        self._report = report
        self._limit = limit_bytes if limit_bytes is not None else default_texture_limit()
        self._ids: dict[int, int] = {}  # image key -> native image id
        # (id, image, owner, source) decoded natively by finish()
        self._pending: list[tuple[int, bpy.types.Image, str, str | builtins.bytes]] = []
        self._threads = threads
        self.native_decoded = 0  # images decoded by the native loader (statistics, tests)

    @staticmethod
    def _key(image: bpy.types.Image) -> int:
        return image.original.as_pointer() if image.original else image.as_pointer()

    def forget(self, image: bpy.types.Image) -> None:
        """The next use of this image exports it again (its pixels changed)."""
        self._ids.pop(self._key(image), None)

    def index(self, image: bpy.types.Image, owner: str) -> int:
        key = self._key(image)
        tid = self._ids.get(key)
        if tid is None:
            source = self._native_source(image)
            if source is not None:  # a placeholder until finish() decodes it
                tid = self._scn.add_image(np.zeros((1, 1, 4), np.uint8), [0.0] * 256)
                self._pending.append((tid, image, owner, source))
            else:
                tid = self._export(image, owner)
            self._ids[key] = tid
        return tid

    def _native_source(self, image: bpy.types.Image) -> str | builtins.bytes | None:
        """A file path or the packed file's bytes if the native decoder may load this image."""
        try:
            # (is_float would load the image: only ask it of images Blender has loaded anyway)
            if image.is_dirty or image.source != 'FILE' or (image.has_data and image.is_float):
                return None
            if image.alpha_mode == 'PREMUL':  # Blender unpremultiplies these bytes (see PREMUL_BYTES_AS_FILE)
                return None
            if image.packed_file is not None:
                return bytes(image.packed_file.data)
            path = bpy.path.abspath(image.filepath, library=image.library)
            if os.path.splitext(path)[1].lower() in self.NATIVE_FORMATS and os.path.isfile(path):
                return path
        except (AttributeError, ReferenceError, RuntimeError):
            pass
        return None

    def finish(self) -> None:
        """Decode the reserved images in parallel; refused ones go through Blender instead."""
        if not self._pending:
            return
        pending, self._pending = self._pending, []
        luts: list[list[float]] = []
        opaque: list[bool] = []
        encoded: list[bool] = []
        for tid, image, owner, source in pending:
            lut, approx, srgb = decode_table(image.colorspace_settings.name)
            encoded.append(srgb)
            if approx:
                self._report.warn(("image-cs", image.name), f"VXPG: image '{image.name}': colour space "
                                  f"'{image.colorspace_settings.name}' is approximated")
            luts.append(lut.tolist())
            opaque.append(image.alpha_mode == 'NONE')
        errors = self._scn.load_images([p[0] for p in pending], [p[3] for p in pending], luts, opaque,
                                       encoded, self._threads, max_texel_bytes=self._remaining())
        for (tid, image, owner, source), err in zip(pending, errors):
            if err is None:
                self.native_decoded += 1
            elif err[1]:  # over a limit: Blender's loader would allocate it all the same
                self._missing(image, owner, f"is refused: {err[0]}", into=tid)
            else:  # e.g. a 16-bit PNG (Blender decodes it as float) or a file stb cannot read
                if err[0] != "16-bit image":
                    self._report.warn(("image-native", image.name), f"VXPG: image '{image.name}': {err[0]}; "
                                      "loading it through Blender instead")
                self._export(image, owner, into=tid)

    def _remaining(self) -> int:
        return max(0, self._limit - self._scn.image_bytes)

    @property
    def bytes(self) -> int:
        """Native texel memory (export statistics)."""
        return self._scn.image_bytes

    def _add(self, px: np.ndarray, lut: Sequence[float] | None = None, quantize: bool = False,
             into: int | None = None, srgb_encoded: bool = False) -> int:
        args = (px, lut if lut is not None else [], quantize, srgb_encoded)
        if into is not None:
            self._scn.set_image(into, *args)
            return into
        return self._scn.add_image(*args)

    def _missing(self, image: bpy.types.Image, owner: str, why: str, into: int | None = None) -> int:
        self._report.warn(("image", image.name), f"VXPG: image '{image.name}' (used by '{owner}') {why}; "
                          "rendering it magenta")
        px = np.array(MISSING_RGBA, dtype=np.float32).reshape(1, 1, 4)
        return self._add(px, into=into)

    def _export(self, image: bpy.types.Image, owner: str, into: int | None = None) -> int:
        loaded = image.has_data  # Blender keeps what we load: free it again after the copy
        try:
            w, h = image.size[0], image.size[1]  # loads the image if it is not loaded yet
        except Exception as e:  # missing file, unreadable data
            return self._missing(image, owner, f"could not be loaded ({e})", into)
        try:
            return self._copy(image, owner, w, h, into)
        finally:
            if not loaded and image.has_data:
                image.buffers_free()

    def _copy(self, image: bpy.types.Image, owner: str, w: int, h: int, into: int | None) -> int:
        if w == 0 or h == 0 or not image.has_data:
            return self._missing(image, owner, "has no pixels (missing file?)", into)
        texel = 4 if not image.is_float else 16  # stored as 8-bit or float32 RGBA
        if w * h * texel > self._remaining():
            return self._missing(image, owner, f"is refused: its {w * h * texel / 2 ** 20:.0f} MiB of texels would "
                                 f"exceed the texture memory limit ({self._limit / 2 ** 20:.0f} MiB)", into)
        n = w * h * image.channels
        buf = np.empty(n, dtype=np.float32)
        image.pixels.foreach_get(buf)
        px = buf.reshape(h, w, image.channels)
        if image.channels != 4:  # grey / RGB images -> RGBA
            rgba = np.ones((h, w, 4), dtype=np.float32)
            rgba[..., :3] = px[..., :1] if image.channels == 1 else px[..., :3]
            px = rgba
        if image.alpha_mode == 'NONE':
            px[..., 3] = 1.0
        cs = image.colorspace_settings.name
        if image.alpha_mode == 'PREMUL' and not image.is_float and PREMUL_BYTES_AS_FILE:
            px[..., :3] *= px[..., 3:4]  # back to the file's premultiplied bytes (Image.pixels unpremultiplies)
        if image.is_float:  # Blender linearised it by its colour space when loading it
            px = np.ascontiguousarray(px, dtype=np.float32)
            if interpolates_srgb_codes(image.colorspace_settings):  # e.g. a 16-bit PNG
                px[..., :3] = linear_to_srgb(px[..., :3])
                return self._add(px, into=into, srgb_encoded=True)
            return self._add(px, into=into)
        lut, approx, srgb = decode_table(cs)
        if approx:
            self._report.warn(("image-cs", image.name), f"VXPG: image '{image.name}': colour space '{cs}' is "
                              "approximated")
        # Byte images read back as k / 255: the binding stores them as 8-bit again.
        return self._add(np.ascontiguousarray(px), lut.tolist(), True, into, srgb)
