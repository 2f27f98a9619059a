"""Seed inputs for the native fuzz targets (make fuzz-smoke / sanitize), written at build time so
no binary files live in the repository: small PNG (every colour type, 16-bit, interlaced), BMP
(24/32-bit, paletted) and TGA (raw and RLE) files, and byte strings for the scene target.

    python tools/fuzz_seeds.py OUT_DIR   # writes OUT_DIR/image/* and OUT_DIR/scene/*
"""
import io
import os
import sys

import numpy as np
from PIL import Image


def image_seeds():
    rng = np.random.default_rng(1)
    rgba = Image.fromarray(rng.integers(0, 256, (5, 7, 4), dtype=np.uint8), "RGBA")
    out = {}
    for mode in ("RGBA", "RGB", "L", "LA", "P", "1"):
        im = rgba.convert(mode)
        for fmt, kw in (("PNG", {}), ("PNG", {"interlace": 1} if mode != "1" else {}), ("BMP", {}),
                        ("TGA", {}), ("TGA", {"compression": "tga_rle"})):
            if fmt == "BMP" and mode in ("LA",):
                continue
            if fmt == "TGA" and mode in ("1",):
                continue
            buf = io.BytesIO()
            im.save(buf, format=fmt, **kw)
            out[f"{mode}_{fmt}{'_' + '_'.join(kw) if kw else ''}".lower()] = buf.getvalue()
    buf = io.BytesIO()
    Image.fromarray((np.arange(35, dtype=np.uint16).reshape(5, 7) * 1800)).save(buf, format="PNG")
    out["png16"] = buf.getvalue()
    return out


def scene_seeds():
    rng = np.random.default_rng(2)
    return {f"scene_{i:02d}": rng.integers(0, 256, int(n), dtype=np.uint8).tobytes()
            for i, n in enumerate(rng.integers(16, 600, 24))}


def main(out_dir):
    for kind, seeds in (("image", image_seeds()), ("scene", scene_seeds())):
        d = os.path.join(out_dir, kind)
        os.makedirs(d, exist_ok=True)
        for name, data in seeds.items():
            with open(os.path.join(d, name), "wb") as f:
                f.write(data)
        print(f"{len(seeds)} {kind} seeds in {d}")


if __name__ == "__main__":
    main(sys.argv[1])
