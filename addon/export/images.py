"""Blender images -> scene-linear float32 RGBA arrays for the native core (textures, HDRI worlds).

    cache = ImageCache(report)
    px = cache.get(image)            # numpy float32 (h, w, 4), rows bottom-up like Image.pixels
    px = image_pixels(image, report) # the same without caching

Pixels are read with one `Image.pixels.foreach_get` into a preallocated array (never per-pixel
Python). Float images (EXR, HDR, float generated images) hold scene-linear data in Blender already
(Blender linearises a float file by its colour space when it loads it; Cycles renders the same
values, tests/test_world.py), so they are returned as they are. Byte images are converted by their colour space: 'sRGB' with the exact sRGB
EOTF, data and linear Rec.709 spaces unchanged; any other space is approximated (by the sRGB curve
for display / log encodings, unchanged for other linear gamuts) with one warning per image.
Alpha is returned as stored (straight), 1 for alpha mode None. An image that cannot be read
(missing external file, empty buffer) becomes a 1x1 magenta texel, Cycles' missing-texture
colour, with a warning.
"""
from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import bpy
    import numpy.typing as npt

    from . import ExportReport

MISSING_RGBA = (1.0, 0.0, 1.0, 1.0)

# Byte-image colour spaces that need no conversion: data, and scene-linear Rec.709 under the names
# Blender's configurations (4.2 - 5.x) and older files use.
_LINEAR_EXACT = {"Non-Color", "Linear Rec.709", "Linear", "Raw", "scene_linear", "Linear sRGB", "Utility - Raw"}
_SRGB_EXACT = {"sRGB", "Utility - sRGB - Texture"}


def srgb_to_linear(c: npt.ArrayLike) -> np.ndarray:
    """The sRGB EOTF (IEC 61966-2-1), vectorised, in float64; returns float32."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((np.maximum(c, 0) + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(c: npt.ArrayLike) -> np.ndarray:
    """The sRGB OETF, vectorised (negative values stay linear, as the EOTF's inverse); float32."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * np.maximum(c, 0) ** (1 / 2.4) - 0.055).astype(np.float32)


def interpolates_srgb_codes(colorspace_settings: bpy.types.ColorManagedInputColorspaceSettings) -> bool:
    """Cycles keeps images in this colour space sRGB-encoded and decodes after interpolating
    (Image and Environment Texture alike)."""
    cs = colorspace_settings
    return cs.name in _SRGB_EXACT and not getattr(cs, "is_data", False)


# Byte images hold k / 255 exactly: decoding is a lookup of the 256 values (float64 EOTF).
_SRGB_LUT = srgb_to_linear(np.arange(256) / 255.0)


def _decode_bytes_srgb(px: np.ndarray) -> np.ndarray:
    """RGBA float32 (values k / 255) -> RGB through the sRGB EOTF table, alpha kept."""
    idx = np.multiply(px, 255.0, dtype=np.float32)
    idx += 0.5  # in [0.5, 255.5]: byte pixels are within [0, 1]
    out = _SRGB_LUT[idx.astype(np.uint8)]  # truncating x + 0.5 rounds
    out[..., 3] = px[..., 3]
    return out


def _is_linear_name(name: str) -> bool:
    n = name.lower()
    return n.startswith("linear") or n in {"acescg", "aces2065-1", "raw", "non-color", "scene_linear"}


def _missing(report: ExportReport, image: bpy.types.Image, why: str) -> np.ndarray:
    report.warn(("image", image.name), f"VXPG: image '{image.name}': {why}; using magenta")
    return np.array(MISSING_RGBA, dtype=np.float32).reshape(1, 1, 4)


def _describe_source(image: bpy.types.Image) -> str:
    if image.packed_file is not None:
        return "packed image"
    path = image.filepath_raw or image.filepath
    if not path:
        return "image"
    try:
        import bpy
        full = bpy.path.abspath(path, library=image.library)
    except Exception:  # outside Blender (never for real images)
        full = path
    if image.source in {'FILE', 'SEQUENCE', 'MOVIE', 'TILED'} and not os.path.exists(full):
        return f"file '{full}' not found"
    return f"file '{full}'"


def image_pixels(image: bpy.types.Image, report: ExportReport) -> np.ndarray:
    """Scene-linear float32 RGBA (h, w, 4), rows bottom-up. Never raises for unreadable images."""
    try:
        w, h = (int(x) for x in image.size)
        if w == 0 or h == 0:  # not loaded yet: reading pixels loads it
            image.pixels[0:4]
            w, h = (int(x) for x in image.size)
    except Exception as e:  # a broken data-block or unreadable file
        return _missing(report, image, f"cannot be read ({e})")
    if w <= 0 or h <= 0 or not image.has_data:
        return _missing(report, image, f"has no pixels ({_describe_source(image)})")
    if image.source == 'TILED':
        report.warn(("image_udim", image.name), f"VXPG: image '{image.name}': UDIM tiles are not supported; "
                    "using the first tile")
    elif image.source in {'MOVIE', 'SEQUENCE'}:
        report.warn(("image_anim", image.name), f"VXPG: image '{image.name}': movies and sequences are "
                    "not supported; using the currently loaded frame")
    ch = int(image.channels)
    flat = np.empty(w * h * ch, dtype=np.float32)
    try:
        image.pixels.foreach_get(flat)
    except Exception as e:
        return _missing(report, image, f"cannot be read ({e})")
    px = flat.reshape(h, w, ch)
    if ch != 4:  # grey (1), grey + alpha (2) or RGB (3) -> RGBA
        out = np.ones((h, w, 4), dtype=np.float32)
        if ch <= 2:
            out[..., :3] = px[..., :1]
            if ch == 2:
                out[..., 3] = px[..., 1]
        else:
            out[..., :3] = px[..., :3]
        px = out
    if not np.isfinite(px).all():  # the check is cheap, the repair is not
        np.nan_to_num(px, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
    if image.alpha_mode == 'NONE':  # Blender's "None": the alpha channel is ignored
        px[..., 3] = 1.0
    if image.is_float:
        return px  # Blender's float buffers are scene linear already
    cs = image.colorspace_settings
    name = cs.name
    if getattr(cs, "is_data", False) or name in _LINEAR_EXACT:
        return px
    if name not in _SRGB_EXACT:
        linear = _is_linear_name(name)
        report.warn(("image_cs", image.name, name),
                    f"VXPG: image '{image.name}': colour space '{name}' is approximated as "
                    f"{'Linear Rec.709 (no gamut conversion)' if linear else 'sRGB'}")
        if linear:
            return px
    return _decode_bytes_srgb(px)


def _key(image: bpy.types.Image) -> tuple[int, str, str, str, str]:
    orig = getattr(image, "original", None) or image
    return (orig.as_pointer(), image.name, image.filepath_raw, image.source, image.colorspace_settings.name)


class ImageCache:
    """Images converted once per export: key = original data-block pointer, name, path, source and
    colour space (an edit of any of them converts the image again)."""

    def __init__(self, report: ExportReport) -> None:
        self.report = report
        self._images: dict[tuple[int, str, str, str, str], np.ndarray] = {}

    def get(self, image: bpy.types.Image) -> np.ndarray:
        k = _key(image)
        px = self._images.get(k)
        if px is None:
            px = self._images[k] = image_pixels(image, self.report)
        return px

    def clear(self) -> None:
        self._images.clear()
