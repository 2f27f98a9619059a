"""Scene factories shared by tests and benchmarks: the committed sample scenes opened or exported
for native renders, sky worlds, packed images and HDRI worlds, and .blend files built in a fresh
process for the CLI benchmarks.

Each function imports bpy (and tools/make_sample_blends.py, whose primitives the scenes are built
from) when it runs, so that a benchmark driver without bpy in its own process can import this
module for MILLION_TRIANGLES and make_blend.
"""
import os
import subprocess
import sys

import numpy as np

from . import ROOT, SAMPLE_BLENDS


def open_sample(name):
    """Open sample_blends/<name>.blend; returns its scene."""
    import bpy
    bpy.ops.wm.open_mainfile(filepath=os.path.join(SAMPLE_BLENDS, name + ".blend"))
    return bpy.context.scene


def exported_sample(name, width, height, bounces=8, **props):
    """A sample scene exported for direct native renders: (native Scene, settings dict), unguided,
    box filter 1 px, `bounces` for every bounce type, then `props` set on scene.vxpg."""
    import bpy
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


def sky_scene(scene, kind):
    """64x32 ground, box and camera under a procedural world: kind "sky" is a Sky Texture, any
    other a colour ramp of the direction's z."""
    import bpy
    import make_sample_blends as msb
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


def scaled_coordinate(nt, output, axis, factor):
    """Nodes in the tree nt: Texture Coordinate.<output> -> Separate XYZ -> Math(<axis> x factor);
    returns (the Separate XYZ node, the Math node)."""
    coord = nt.nodes.new("ShaderNodeTexCoord")
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(coord.outputs[output], sep.inputs[0])
    mul = nt.nodes.new("ShaderNodeMath")
    mul.operation = 'MULTIPLY'
    mul.inputs[1].default_value = factor
    nt.links.new(sep.outputs[axis], mul.inputs[0])
    return sep, mul


def byte_image(name, texels, colorspace='sRGB'):
    """texels: (h, w, 4) uint8, row 0 = bottom. Packed so the .blend carries it."""
    import bpy
    h, w = texels.shape[:2]
    img = bpy.data.images.new(name, w, h, alpha=True)
    img.colorspace_settings.name = colorspace
    img.pixels.foreach_set((texels.astype(np.float32) / 255.0).ravel())
    img.pack()
    return img


def packed_image(px, byte=False, name="hdri"):
    """A packed RGBA image of px (h, w, 4), rows bottom-up: float unless `byte`."""
    import bpy
    h, w = px.shape[:2]
    img = bpy.data.images.new(name, w, h, float_buffer=not byte, alpha=True)
    img.pixels.foreach_set(np.ascontiguousarray(px, np.float32).ravel())
    img.pack()
    return img


def hdri_world(scene, px=None, interp="Linear", rotation=None, strength=1.0, byte=False, image=None):
    """World: Background(Color <- Environment Texture(image, default a packed one of px)
    [<- Mapping <- Generated])."""
    img = image if image is not None else packed_image(px, byte)
    nt = scene.world.node_tree
    bg = nt.nodes["Background"]
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = img
    env.interpolation = interp
    nt.links.new(env.outputs["Color"], bg.inputs["Color"])
    bg.inputs["Strength"].default_value = strength
    if rotation is not None:
        mp = nt.nodes.new("ShaderNodeMapping")
        tc = nt.nodes.new("ShaderNodeTexCoord")
        nt.links.new(tc.outputs["Generated"], mp.inputs["Vector"])
        nt.links.new(mp.outputs["Vector"], env.inputs["Vector"])
        mp.inputs["Rotation"].default_value = rotation
    return env


# A ~1M-triangle object: Suzanne with Subdivision level 5 in front of the camera, one area light
# (a make_blend body).
MILLION_TRIANGLES = """
bpy.ops.mesh.primitive_monkey_add(size=2.0, location=(0, 0, 0))
ob = bpy.context.active_object
mod = ob.modifiers.new('Subsurf', 'SUBSURF'); mod.levels = mod.render_levels = 5
m.light('Light', 'AREA', (0, -2, 3), energy=200.0, size=2.0)
m.camera((0, -5, 0), (0, 0, 0), lens=50)
"""


def make_blend(path, body):
    """Save a .blend built by `body` (Python run in a fresh bpy process with `bpy`, the add-on
    registered, `m` = tools/make_sample_blends.py and `scene` = its reset() scene)."""
    code = (f"import bpy, sys\nsys.path.insert(0, {os.path.join(ROOT, 'tools')!r}); sys.path.insert(0, {ROOT!r})\n"
            "import addon; addon.register()\nimport make_sample_blends as m\nscene = m.reset()\n" + body +
            f"\nscene.render.engine = 'VXPG'\nbpy.ops.wm.save_as_mainfile(filepath={path!r})\n")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
