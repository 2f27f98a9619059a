"""Bake a world shader that VXPG cannot translate (Sky Texture, procedural nodes, any graph that
depends only on the direction) to an equirectangular environment through Blender itself: a
separate Blender process renders the world with Cycles through an equirectangular panoramic
camera. The image then lights the scene like any HDRI (importance-sampled, feeding the guide).

A separate process because a render cannot start another render; inside Blender it is Blender's
own binary (`bpy.app.binary_path`), with the PyPI bpy module it is this Python.
"""
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

BAKE_SIZE = (1024, 512)
BAKE_SAMPLES = 16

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
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
'''


def _interpreter():
    import bpy
    exe = bpy.app.binary_path
    if exe and os.path.basename(exe).lower().startswith("blender"):
        return [exe, "-b", "--factory-startup", "--python-expr", _SCRIPT, "--"]
    return [sys.executable, "-c", _SCRIPT, "--"]


_CACHE = {}  # sha1 of the written world (+ bake settings) -> pixels; frames of an animation reuse it
_CACHE_SIZE = 4


def bake_world(world, size=BAKE_SIZE, samples=BAKE_SAMPLES, timeout=300):
    """Scene-linear float32 (h, w, 4), rows bottom-up; raises RuntimeError on failure."""
    import bpy
    tmp = tempfile.mkdtemp(prefix="vxpg_world_bake_")
    try:
        blend = os.path.join(tmp, "world.blend")
        out = os.path.join(tmp, "world.exr")
        bpy.data.libraries.write(blend, {world.original if world.original else world}, fake_user=True,
                                 path_remap='ABSOLUTE')
        with open(blend, "rb") as f:  # the file is byte-identical for an unchanged world
            key = hashlib.sha1(f.read() + repr((size, samples)).encode()).hexdigest()
        if key in _CACHE:
            return _CACHE[key]
        cmd = _interpreter() + [blend, out, str(size[0]), str(size[1]), str(samples)]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if p.returncode != 0 or not os.path.exists(out):
            tail = (p.stderr or p.stdout or "").strip().splitlines()[-3:]
            raise RuntimeError(f"the bake process failed ({p.returncode}): {' | '.join(tail)}")
        img = bpy.data.images.load(out, check_existing=False)
        try:
            w, h = img.size
            px = np.empty(w * h * 4, dtype=np.float32)
            img.pixels.foreach_get(px)
        finally:
            bpy.data.images.remove(img)
        px = px.reshape(h, w, 4)
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = px
        return px
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
