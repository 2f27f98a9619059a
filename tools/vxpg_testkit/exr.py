"""The one reader of the multilayer EXRs Blender writes, for tests and benchmarks alike, and the
writer of the float images tests load as external files.

An EXR file stores its top row first; Blender's RenderPass.rect and Image.pixels hold rows
bottom-up. Tests compare with those (bottom-up), benchmarks with PNGs and other renderers'
images (top-down): both orders are needed. Two readers that each silently picked one were a
defect (an image compared against the other reader's output is flipped), so there is one reader
and the order is its argument, with the default the tests use and the benchmarks' read_combined
naming the other.
"""
import numpy as np

ROWS = ("bottom_up", "top_down")


def read_exr(path, rows="bottom_up"):
    """Multilayer EXR -> {channel name: (H, W) array}. rows="bottom_up": row 0 is the image's
    bottom row, like RenderPass.rect; rows="top_down": row 0 is the top row, as stored."""
    if rows not in ROWS:
        raise ValueError(f"rows must be one of {ROWS}, not {rows!r}")
    import OpenEXR
    step = -1 if rows == "bottom_up" else 1
    with OpenEXR.File(path, separate_channels=True) as f:
        return {n: np.asarray(c.pixels)[::step].copy() for p in f.parts for n, c in p.channels.items()}


def write_exr(path, px):
    """RGBA float32 EXR of pixels (h, w, 4) given bottom-up (the file is top-down)."""
    import OpenEXR
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGBA": np.ascontiguousarray(px[::-1], np.float32)}) as f:
        f.write(path)


def layer_pass(channels, name, layer="ViewLayer", chans="RGB"):
    """(H, W, len(chans)) array of the pass `name` of `layer` from read_exr's channels."""
    return np.stack([channels[f"{layer}.{name}.{c}"] for c in chans], axis=-1)


def read_combined(path, rows="top_down"):
    """Combined RGB of a multilayer EXR written by Blender, (H, W, 3) float32, top row first
    unless rows says otherwise (benchmarks compare with PNGs and other renderers' images)."""
    return layer_pass(read_exr(path, rows), "Combined").astype(np.float32)
