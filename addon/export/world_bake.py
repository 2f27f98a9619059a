"""Bake a world shader that VXPG cannot translate (Sky Texture, procedural nodes, any graph that
depends only on the direction) to an equirectangular environment through Blender itself: a
separate Blender process renders the world with Cycles through an equirectangular panoramic
camera. The image then lights the scene like any HDRI (importance-sampled, feeding the guide).

A separate process because a render cannot start another render; inside Blender it is Blender's
own binary (`bpy.app.binary_path`), with the PyPI bpy module it is this Python. The child writes
the pixels as a .npy file, so the render thread never loads an image into bpy.data (Blender's
data may only change on its main thread); Esc (a CancelFlag) kills the child within 0.1 s.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import bpy
    import vxpg_core

BAKE_SIZE = (1024, 512)
BAKE_SAMPLES = 16
BAKE_TIMEOUT = 300  # seconds; a bake taking longer is abandoned (warning, approximated world)

# The camera orientation that makes the panorama's pixels match the native equirectangular
# lookup (v = 1 at +Z, u = 0.5 towards +X; checked by tests/test_world_bake.py).
_SCRIPT = r'''
import math, sys
import bpy
blend, out, w, h, spp = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
with bpy.data.libraries.load(blend) as (src, dst):
    dst.worlds = list(src.worlds)
scene = bpy.context.scene
scene.world = dst.worlds[0]
cam = bpy.data.cameras.new("bake")
cam.type = 'PANO'
if hasattr(cam, "panorama_type"):
    cam.panorama_type = 'EQUIRECTANGULAR'
else:
    cam.cycles.panorama_type = 'EQUIRECTANGULAR'
ob = bpy.data.objects.new("bake", cam)
scene.collection.objects.link(ob)
scene.camera = ob
ob.rotation_euler = (math.pi / 2, 0, -math.pi / 2)
scene.render.engine = 'CYCLES'
scene.cycles.device = 'CPU'
scene.cycles.samples = int(spp)
scene.cycles.use_denoising = False
scene.cycles.pixel_filter_type = 'BOX'
scene.cycles.filter_width = 1.0
scene.render.resolution_x, scene.render.resolution_y = int(w), int(h)
scene.render.resolution_percentage = 100
scene.view_settings.view_transform = 'Standard'
st = scene.render.image_settings
if hasattr(st, "media_type"):
    st.media_type = 'IMAGE'
st.file_format = 'OPEN_EXR'
st.color_depth = '32'
scene.render.filepath = out + ".exr"
bpy.ops.render.render(write_still=True)
import numpy as np
img = bpy.data.images.load(out + ".exr")
px = np.empty(int(w) * int(h) * 4, dtype=np.float32)
img.pixels.foreach_get(px)
np.save(out, px.reshape(int(h), int(w), 4))
'''


def _interpreter() -> list[str]:
    import bpy
    exe = bpy.app.binary_path
    if exe and os.path.basename(exe).lower().startswith("blender"):
        return [exe, "-b", "--factory-startup", "--python-expr", _SCRIPT, "--"]
    return [sys.executable, "-c", _SCRIPT, "--"]


# sha1 of the written world (+ bake settings) -> pixels; frames of an animation reuse it
_CACHE: dict[str, np.ndarray] = {}
_CACHE_SIZE = 4


def _run(cmd: list[str], timeout: float, cancel: vxpg_core.CancelFlag | None) -> None:
    """Run the bake process; RuntimeError if it fails or times out, Cancelled on Esc."""
    with tempfile.TemporaryFile("w+b") as log:
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        t0 = time.monotonic()
        try:
            while p.poll() is None:
                if cancel is not None and cancel.is_set():
                    from ..native import core
                    raise core().Cancelled("cancelled while baking the world")
                if time.monotonic() - t0 > timeout:
                    raise RuntimeError(f"the bake process took over {timeout:g} s")
                time.sleep(0.05)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
        if p.returncode != 0:
            log.seek(0)
            tail = log.read().decode("utf-8", "replace").strip().splitlines()[-3:]
            raise RuntimeError(f"the bake process failed ({p.returncode}): {' | '.join(tail)}")


def bake_world(world: bpy.types.World, size: tuple[int, int] = BAKE_SIZE, samples: int = BAKE_SAMPLES,
               timeout: float | None = None, cancel: vxpg_core.CancelFlag | None = None) -> np.ndarray:
    """Scene-linear float32 (h, w, 4), rows bottom-up; raises RuntimeError on failure, Cancelled
    when `cancel` (a CancelFlag) is set. Changes nothing in bpy.data."""
    import bpy
    tmp = tempfile.mkdtemp(prefix="vxpg_world_bake_")
    try:
        blend = os.path.join(tmp, "world.blend")
        out = os.path.join(tmp, "world.npy")
        bpy.data.libraries.write(blend, {world.original if world.original else world}, fake_user=True,
                                 path_remap='ABSOLUTE')
        with open(blend, "rb") as f:  # the file is byte-identical for an unchanged world
            key = hashlib.sha1(f.read() + repr((size, samples)).encode()).hexdigest()
        if key in _CACHE:
            return _CACHE[key]
        # The child's np.save adds ".npy" to the path it is given.
        _run(_interpreter() + [blend, out[:-4], str(size[0]), str(size[1]), str(samples)],
             BAKE_TIMEOUT if timeout is None else timeout, cancel)
        try:
            px = np.load(out, allow_pickle=False)
        except (OSError, ValueError, EOFError) as e:
            raise RuntimeError(f"the bake process wrote no image ({e or type(e).__name__})") from None
        if px.shape != (size[1], size[0], 4) or px.dtype != np.float32:
            raise RuntimeError(f"the bake process wrote a {px.shape} {px.dtype} image")
        if not np.isfinite(px).all():
            np.nan_to_num(px, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = px
        return px
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
