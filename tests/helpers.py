"""Shared test helpers: scene building, rendering through Blender, EXR reading, statistics."""
import atexit
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap

import bpy
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLE_BLENDS = os.path.join(ROOT, "sample_blends")
sys.path.insert(0, os.path.join(ROOT, "tools"))

import make_sample_blends as msb  # noqa: E402  (scene-building helpers shared with the generator)
import vxpg_render  # noqa: E402


# This test process's scratch files, removed when it exits.
TMP = tempfile.mkdtemp(prefix="vxpg_tests_")
atexit.register(shutil.rmtree, TMP, True)


def scratch_dir(prefix):
    return tempfile.mkdtemp(prefix=prefix, dir=TMP)


def open_sample(name):
    bpy.ops.wm.open_mainfile(filepath=os.path.join(SAMPLE_BLENDS, name + ".blend"))
    return bpy.context.scene


def exported_sample(name, width, height, bounces=8, **props):
    """A sample scene exported for direct native renders: (native Scene, settings dict), unguided,
    box filter 1 px, `bounces` for every bounce type, then `props` set on scene.vxpg."""
    from addon.export import export_depsgraph
    from addon.final_render import settings_dict
    scene = open_sample(name)
    p = scene.vxpg
    p.use_guiding = False
    p.max_bounces = p.diffuse_bounces = p.glossy_bounces = bounces
    p.filter_type = 'BOX'
    p.filter_width = 1.0
    for k, v in props.items():
        setattr(p, k, v)
    ex = export_depsgraph(bpy.context.evaluated_depsgraph_get(), width, height)
    return ex.scene, settings_dict(scene, p)


def read_exr(path):
    """Multilayer EXR -> {channel name: (H, W) float32 array}, rows bottom-up like RenderPass.rect."""
    import OpenEXR
    with OpenEXR.File(path, separate_channels=True) as f:
        return {n: np.asarray(c.pixels)[::-1].copy() for p in f.parts for n, c in p.channels.items()}


def render_to_exr(scene, path=None):
    """Render the scene through bpy.ops.render.render(write_still) to a multilayer EXR and read it."""
    if path is None:
        path = os.path.join(scratch_dir("render_"), "out.exr")
    vxpg_render.set_exr(scene)
    scene.render.use_file_extension = False
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return read_exr(path)


def layer_pass(channels, name, layer="ViewLayer", chans="RGB"):
    return np.stack([channels[f"{layer}.{name}.{c}"] for c in chans], axis=-1)


def render_combined(scene, engine='VXPG', samples=16, seed=0, **cycles_extra):
    """Combined RGB (H, W, 3) of a render with VXPG or Cycles at the scene's VXPG settings."""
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


def block_means(img, b=8):
    h, w = img.shape[:2]
    h2, w2 = h // b * b, w // b * b
    x = img[:h2, :w2]
    return x.reshape(h2 // b, b, w2 // b, b, *x.shape[2:]).mean(axis=(1, 3))


def chi2_sf(stat, dof):
    from scipy.stats import chi2
    return float(chi2.sf(stat, dof))


def two_sample_block_test(a_runs, b_runs, b=8, alpha=0.01):
    """Welch-style test per block over independent replicate renders (lists of (H,W,3) images).
    Returns (worst |t|, critical t with Bonferroni correction, number of blocks)."""
    from scipy.stats import t as tdist
    A = np.stack([block_means(x, b) for x in a_runs])
    B = np.stack([block_means(x, b) for x in b_runs])
    na, nb = len(a_runs), len(b_runs)
    va, vb = A.var(axis=0, ddof=1) / na, B.var(axis=0, ddof=1) / nb
    se = np.sqrt(va + vb) + 1e-12
    tstat = np.abs(A.mean(0) - B.mean(0)) / se
    dof = (va + vb) ** 2 / (va ** 2 / (na - 1) + vb ** 2 / (nb - 1) + 1e-30)
    dof = np.maximum(dof, 1.0)
    m = tstat.size
    crit = tdist.ppf(1 - alpha / (2 * m), dof)
    return tstat, crit, m


def sky_scene(scene, kind):
    scene.render.resolution_x, scene.render.resolution_y = 64, 32
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'
    p = scene.vxpg
    p.max_bounces = p.diffuse_bounces = 2
    w = bpy.data.worlds.new("Sky")
    scene.world = w
    w.use_nodes = True
    nt = w.node_tree
    bg = nt.nodes["Background"]
    if kind == "sky":
        sky = nt.nodes.new("ShaderNodeTexSky")
        sky.sun_elevation = 0.5
        sky.sun_rotation = 1.0
        nt.links.new(sky.outputs["Color"], bg.inputs["Color"])
        bg.inputs["Strength"].default_value = 0.2
    else:  # a direction-dependent procedural world: colour ramp of the direction's z
        tc = nt.nodes.new("ShaderNodeTexCoord")
        sep = nt.nodes.new("ShaderNodeSeparateXYZ")
        ramp = nt.nodes.new("ShaderNodeValToRGB")
        ramp.color_ramp.elements[0].color = (0.05, 0.04, 0.03, 1)
        ramp.color_ramp.elements[1].color = (0.3, 0.5, 1.2, 1)
        ramp.color_ramp.elements[0].position = 0.4
        nt.links.new(tc.outputs["Generated"], sep.inputs[0])
        nt.links.new(sep.outputs["Z"], ramp.inputs["Fac"])
        nt.links.new(ramp.outputs["Color"], bg.inputs["Color"])
    msb.quad("Ground", (-20, -20, 0), (20, -20, 0), (20, 20, 0), (-20, 20, 0), msb.material("G", color=(0.5, 0.5, 0.5)))
    msb.box("Box", (-0.5, -0.5, 0), (0.5, 0.5, 1), msb.material("B", color=(0.7, 0.3, 0.2)))
    msb.camera((0, -6, 1.5), (0, 0, 1.2), lens=20)


# A fresh process with bpy and the add-on from this checkout (measurements that need their own
# peak RSS, a resource limit, or may hang).
_CHILD_PRELUDE = f"""import sys
sys.path.insert(0, {os.path.join(ROOT, 'tests')!r}); sys.path.insert(0, {ROOT!r})
import bpy, addon
addon.register()
"""


def run_child(code, timeout=300, blender=True):
    """Run `code` (dedented) in a fresh Python, after importing bpy and registering the add-on
    when `blender`; returns the fields after "RESULT" of the line it prints, failing with its
    output when there is none."""
    src = textwrap.dedent(code)
    if blender:
        src = _CHILD_PRELUDE + src + "\naddon.unregister()\n"
    r = subprocess.run([sys.executable, "-c", src], capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("RESULT")), None)
    assert line is not None and r.returncode == 0, f"rc {r.returncode}\n" + r.stdout[-2000:] + r.stderr[-3000:]
    return line.split()[1:]
