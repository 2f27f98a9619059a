"""Renders through Blender's own pipeline, bpy.ops.render.render(write_still) to a multilayer EXR
read back with exr.read_exr: what F12 and the CLI write, not a private path into the engine. Used
in-process by the tests and by bench_fidelity (which renders both engines in one process).

The scratch folder is made on first use and removed when the process exits.
"""
import atexit
import os
import shutil
import tempfile

from .exr import layer_pass, read_exr

_TMP = []  # this process's scratch folder, once made


def scratch_dir(prefix):
    """A new folder inside this process's scratch folder."""
    if not _TMP:
        _TMP.append(tempfile.mkdtemp(prefix="vxpg_tests_"))
        atexit.register(shutil.rmtree, _TMP[0], True)
    return tempfile.mkdtemp(prefix=prefix, dir=_TMP[0])


def render_to_exr(scene, path=None):
    """Render the scene through bpy.ops.render.render(write_still) to a multilayer EXR and read it
    (rows bottom-up)."""
    import bpy
    import vxpg_render
    if path is None:
        path = os.path.join(scratch_dir("render_"), "out.exr")
    vxpg_render.set_exr(scene)
    scene.render.use_file_extension = False
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return read_exr(path)


def render_combined(scene, engine='VXPG', samples=16, seed=0, **cycles_extra):
    """Combined RGB (H, W, 3) of a render with VXPG or Cycles at the scene's VXPG settings, rows
    bottom-up."""
    import vxpg_render
    scene.vxpg.samples = samples
    scene.vxpg.seed = seed
    if engine == 'CYCLES':
        vxpg_render.configure_cycles(scene)
        for k, v in cycles_extra.items():
            setattr(scene.cycles, k, v)
    else:
        scene.render.engine = 'VXPG'
    ch = render_to_exr(scene)
    return layer_pass(ch, "Combined")
