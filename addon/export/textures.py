"""Blender images -> native image textures, each exported once per render and shared.

8-bit images stay 8-bit natively with a 256-entry table to scene-linear (a 4K texture costs
64 MB, not 256 MB); float images (EXR/HDR) are exported as float32, which Blender already holds
in scene-linear. Pixels are read with one foreach_get (no per-pixel Python).
"""
import numpy as np

from .images import _LINEAR_EXACT, _SRGB_EXACT, _is_linear_name, srgb_to_linear



def decode_table(colorspace):
    """(256-entry byte -> linear table, approximated?) for an 8-bit image in this colour space,
    with the same colour-space rules as images.py (HDRI worlds)."""
    codes = np.arange(256) / 255.0
    if colorspace in _LINEAR_EXACT:
        return codes.astype(np.float32), False
    if colorspace in _SRGB_EXACT:
        return srgb_to_linear(codes), False
    # Other gamuts / display / log spaces need Blender's OCIO, which its Python API does not expose.
    if _is_linear_name(colorspace):
        return codes.astype(np.float32), True
    return srgb_to_linear(codes), True


class TextureTable:
    """bpy Image -> native image id (one export per image and alpha mode)."""

    MISSING = (1.0, 0.0, 1.0, 1.0)  # Cycles' missing-texture magenta

    def __init__(self, scn, report):
        self._scn = scn
        self._report = report
        self._ids = {}
        self.bytes = 0  # native texel memory, for the export statistics

    @staticmethod
    def _key(image):
        return image.original.as_pointer() if image.original else image.as_pointer()

    def forget(self, image):
        """The next use of this image exports it again (its pixels changed)."""
        self._ids.pop(self._key(image), None)

    def index(self, image, owner):
        key = self._key(image)
        tid = self._ids.get(key)
        if tid is None:
            tid = self._ids[key] = self._export(image, owner)
        return tid

    def _missing(self, image, owner, why):
        self._report.warn(("image", image.name), f"VXPG: image '{image.name}' (used by '{owner}') {why}; "
                          "rendering it magenta")
        px = np.array(self.MISSING, dtype=np.float32).reshape(1, 1, 4)
        return self._scn.add_image(px)

    def _export(self, image, owner):
        try:
            w, h = image.size[0], image.size[1]
            if w == 0 or h == 0:  # not loaded yet: reading pixels loads it
                image.pixels[0:4]
                w, h = image.size[0], image.size[1]
        except Exception as e:  # missing file, unreadable data
            return self._missing(image, owner, f"could not be loaded ({e})")
        if w == 0 or h == 0 or not image.has_data:
            return self._missing(image, owner, "has no pixels (missing file?)")
        n = w * h * image.channels
        buf = np.empty(n, dtype=np.float32)
        image.pixels.foreach_get(buf)
        px = buf.reshape(h, w, image.channels)
        if image.channels != 4:  # grey / RGB images -> RGBA
            rgba = np.ones((h, w, 4), dtype=np.float32)
            rgba[..., :3] = px[..., :1] if image.channels == 1 else px[..., :3]
            px = rgba
        if image.alpha_mode in ('NONE', 'CHANNEL_PACKED'):
            if image.alpha_mode == 'NONE':
                px[..., 3] = 1.0
        cs = image.colorspace_settings.name
        if image.is_float:  # Blender linearised it by its colour space when loading it
            arr = np.ascontiguousarray(px, dtype=np.float32)
            tid = self._scn.add_image(arr)
            self.bytes += arr.nbytes
            return tid
        lut, approx = decode_table(cs)
        if approx:
            self._report.warn(("image-cs", image.name), f"VXPG: image '{image.name}': colour space '{cs}' is "
                              "approximated")
        arr = np.ascontiguousarray(np.rint(np.clip(px, 0.0, 1.0) * 255.0), dtype=np.uint8)
        tid = self._scn.add_image(arr, lut.tolist())
        self.bytes += arr.nbytes
        return tid
