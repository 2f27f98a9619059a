"""VXPG against Cycles in the same process: the scenes whose agreement the tests assert
(tests/test_textures.py, test_principled.py, test_motion.py) and bench/bench_fidelity.py reports
per feature, and the one procedure both use to render and compare them, so that the benchmark's
table measures exactly what the tests bound.

A scene factory takes an empty scene and builds into it; engine_renders renders it with each
engine over seeds 1..N, each in a fresh empty file; compare reduces those renders to the image
means and the 8x8 block statistics. Rows are bottom-up (render.render_combined).
"""
from collections import namedtuple

import numpy as np

from .render import render_combined
from .scenes import byte_image, hdri_world, scaled_coordinate
from .stats import block_means, two_sample_block_test

ENGINES = ("VXPG", "CYCLES")


def engine_renders(build, seeds=4, spp=16):
    """{engine: [Combined (H, W, 3) of seed 1..seeds]} for VXPG and Cycles; build(scene) runs in
    a fresh empty file before each render (it may open another file: the context's scene is
    rendered)."""
    import bpy
    imgs = {e: [] for e in ENGINES}
    for engine in imgs:
        for s in range(seeds):
            bpy.ops.wm.read_homefile(use_empty=True)
            build(bpy.context.scene)
            imgs[engine].append(render_combined(bpy.context.scene, engine, samples=spp, seed=s + 1))
    return imgs


Agreement = namedtuple("Agreement", "vxpg_mean cycles_mean t crit rel")
Agreement.__doc__ = """compare's result: the image means over the seeds per channel (3,), and per
8x8 block and channel the Welch |t|, its Bonferroni-corrected 1 % bound and the relative
difference of the block means (against max(Cycles, 1e-3 of Cycles' mean))."""


def compare(imgs, b=8, alpha=0.01):
    """Agreement of engine_renders' images, VXPG against Cycles."""
    v = np.mean([x.reshape(-1, 3).mean(0) for x in imgs["VXPG"]], axis=0)
    c = np.mean([x.reshape(-1, 3).mean(0) for x in imgs["CYCLES"]], axis=0)
    t, crit, _ = two_sample_block_test(imgs["VXPG"], imgs["CYCLES"], b=b, alpha=alpha)
    bv = np.mean([block_means(x, b) for x in imgs["VXPG"]], axis=0)
    bc = np.mean([block_means(x, b) for x in imgs["CYCLES"]], axis=0)
    rel = np.abs(bv - bc) / np.maximum(bc, 1e-3 * max(float(bc.mean()), 1e-12))
    return Agreement(v, c, t, crit, rel)


# --- scene factories --------------------------------------------------------------------------

def lit_room(scene, size=48):
    """size x size, Standard view, 3 bounces, a camera and an area light; no geometry."""
    import make_sample_blends as msb
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'
    p = scene.vxpg
    p.max_bounces = p.diffuse_bounces = p.glossy_bounces = p.transmission_bounces = 3
    msb.camera((0, -4.5, 1.6), (0, 0, 0.8), lens=35)
    msb.light("Area", 'AREA', (0.5, -1.0, 3.0), energy=300.0, size=1.5)
    return scene


def checker_image(name="chk", n=8, colorspace='sRGB'):
    a = np.zeros((n, n, 4), np.uint8)
    ys, xs = np.mgrid[0:n, 0:n]
    on = (xs + ys) % 2 == 0
    a[on] = [230, 180, 40, 255]
    a[~on] = [30, 60, 200, 255]
    return byte_image(name, a, colorspace)


def textured_principled(scene):
    """Image-textured Principled floor (roughness and metallic from the texture through Math and
    Map Range), a wall coloured by Gradient -> Color Ramp -> Hue/Saturation."""
    import make_sample_blends as msb
    lit_room(scene)
    floor_m = msb.material("Floor", "principled", Roughness=0.6)
    nt = floor_m.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = checker_image()
    tex.interpolation = 'Closest'
    nt.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    # roughness from the texture's red channel through Math, metallic from a Map Range of it
    sep = nt.nodes.new("ShaderNodeSeparateColor")
    nt.links.new(tex.outputs["Color"], sep.inputs[0])
    mr = nt.nodes.new("ShaderNodeMapRange")
    mr.inputs["To Min"].default_value = 0.2
    mr.inputs["To Max"].default_value = 0.9
    nt.links.new(sep.outputs["Red"], mr.inputs["Value"])
    nt.links.new(mr.outputs[0], bsdf.inputs["Roughness"])
    fl = msb.quad("Floor", (-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0), floor_m)
    msb.add_uvs(fl)
    wall = msb.material("Wall", "diffuse", color=(0.7, 0.7, 0.7))
    wn = wall.node_tree
    grad = wn.nodes.new("ShaderNodeTexGradient")
    hsv = wn.nodes.new("ShaderNodeHueSaturation")
    hsv.inputs["Hue"].default_value = 0.3
    ramp = wn.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.9, 0.2, 0.1, 1)
    ramp.color_ramp.elements[1].color = (0.1, 0.8, 0.3, 1)
    wn.links.new(grad.outputs["Fac"], ramp.inputs["Fac"])
    wn.links.new(ramp.outputs["Color"], hsv.inputs["Color"])
    wn.links.new(hsv.outputs["Color"], wn.nodes["Diffuse BSDF"].inputs["Color"])
    msb.quad("Back", (-2, 2, 0), (2, 2, 0), (2, 2, 3), (-2, 2, 3), wall)


def normal_mapped(scene):
    """A Principled floor with a tangent-space normal map of stripes tilted +-0.5 in x."""
    import make_sample_blends as msb
    lit_room(scene)
    m = msb.material("Bumpy", "principled", color=(0.6, 0.6, 0.6), Roughness=0.4)
    nt = m.node_tree
    n = 8
    a = np.zeros((n, n, 4), np.uint8)
    ys, xs = np.mgrid[0:n, 0:n]
    # stripes of tilted normals (tangent space, +-0.5 in x)
    tilt = np.where(xs % 2 == 0, 0.5, -0.5)
    nz = np.sqrt(1 - tilt ** 2)
    a[..., 0] = np.rint((tilt * 0.5 + 0.5) * 255)
    a[..., 1] = 128
    a[..., 2] = np.rint((nz * 0.5 + 0.5) * 255)
    a[..., 3] = 255
    img = byte_image("nrm", a, 'Non-Color')
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    tex.interpolation = 'Closest'
    nm = nt.nodes.new("ShaderNodeNormalMap")
    nt.links.new(tex.outputs["Color"], nm.inputs["Color"])
    nt.links.new(nm.outputs["Normal"], nt.nodes["Principled BSDF"].inputs["Normal"])
    fl = msb.quad("Floor", (-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0), m)
    msb.add_uvs(fl)


def leaf_cards(scene):
    """Checker-alpha Principled cards: one between the light and the floor (transparent shadows),
    one facing the camera."""
    import make_sample_blends as msb
    lit_room(scene)
    scene.vxpg.max_bounces = 2
    msb.quad("Floor", (-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0), msb.material("F", color=(0.8, 0.8, 0.8)))
    leaf = msb.material("Leaf", "principled", color=(0.2, 0.7, 0.1), Roughness=0.5)
    nt = leaf.node_tree
    tex = nt.nodes.new("ShaderNodeTexChecker")
    tex.inputs["Scale"].default_value = 3.0
    tex.inputs["Color1"].default_value = (1, 1, 1, 1)
    tex.inputs["Color2"].default_value = (0, 0, 0, 1)
    nt.links.new(tex.outputs["Fac"], nt.nodes["Principled BSDF"].inputs["Alpha"])
    # a card between the light and the floor (transparent shadows) and one facing the camera
    msb.quad("Card", (-0.8, -1.2, 1.5), (0.8, -1.2, 1.5), (0.8, 0.4, 1.5), (-0.8, 0.4, 1.5), leaf)
    msb.quad("Card2", (-1.5, -0.5, 0.2), (0.0, -0.5, 0.2), (0.0, -0.5, 1.2), (-1.5, -0.5, 1.2), leaf)


def bumped(scene):
    """A diffuse floor bumped by a sine height field of the object's x (Math nodes -> Bump)."""
    import make_sample_blends as msb
    lit_room(scene)
    m = msb.material("Bumped", "diffuse", color=(0.7, 0.7, 0.7))
    nt = m.node_tree
    _, scale = scaled_coordinate(nt, "Object", "X", 6.0)
    sine = nt.nodes.new("ShaderNodeMath")
    sine.operation = 'SINE'
    nt.links.new(scale.outputs[0], sine.inputs[0])
    bump = nt.nodes.new("ShaderNodeBump")
    bump.inputs["Distance"].default_value = 0.1
    nt.links.new(sine.outputs[0], bump.inputs["Height"])
    nt.links.new(bump.outputs["Normal"], nt.nodes["Diffuse BSDF"].inputs["Normal"])
    msb.quad("Floor", (-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0), m)


def checker_floor_hdri(scene, interpolation='Linear', as_emission=False):
    """The defect report's scene: a 64x64 8-bit sRGB checker on a floor lit by an HDRI (a sky with
    a bright sun patch), camera looking down at it (bench/bench_fidelity.py)."""
    import bpy
    import make_sample_blends as msb
    scene.render.resolution_x = scene.render.resolution_y = 48
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'
    p = scene.vxpg
    p.max_bounces = p.diffuse_bounces = p.glossy_bounces = 3
    sky = np.zeros((32, 64, 4), np.float32) + np.array([0.4, 0.5, 0.8, 1.0], np.float32)
    sky[24:27, 20:24, :3] = 60.0  # a sun patch high in the sky (rows bottom-up)
    if scene.world is None:
        scene.world = bpy.data.worlds.new("World")
    scene.world.use_nodes = True
    hdri_world(scene, sky)
    msb.camera((0, -3.0, 2.2), (0, 0, 0), lens=35)
    a = np.zeros((64, 64, 4), np.uint8)
    ys, xs = np.mgrid[0:64, 0:64]
    on = (xs + ys) % 2 == 0
    a[on], a[~on] = [235, 235, 235, 255], [20, 20, 20, 255]
    m = msb.material("Checker", "diffuse")
    nt = m.node_tree
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = byte_image("checker64", a)
    tex.interpolation = interpolation
    if as_emission:
        nt.nodes.clear()
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        em = nt.nodes.new("ShaderNodeEmission")
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.image = bpy.data.images["checker64"]
        tex.interpolation = interpolation
        nt.links.new(em.outputs[0], out.inputs["Surface"])
        nt.links.new(tex.outputs["Color"], em.inputs["Color"])
    else:
        nt.links.new(tex.outputs["Color"], nt.nodes["Diffuse BSDF"].inputs["Color"])
    ob = msb.quad("Floor", (-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0), m)
    msb.add_uvs(ob)
    return scene


def moving_scene(scene, position='CENTER', shutter=1.0, blur=True, size=48):
    """A red box moving and spinning through frame 1 over a grey floor, motion blur with Cycles'
    shutter settings; returns the box."""
    import make_sample_blends as msb
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'
    p = scene.vxpg
    p.max_bounces = p.diffuse_bounces = p.glossy_bounces = 2
    p.use_guiding = False
    msb.camera((0, -5, 1), (0, 0, 1), lens=40)
    msb.light("Area", 'AREA', (0, -2, 4), energy=400.0, size=2.0)
    msb.quad("Floor", (-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0), msb.material("F", color=(0.5, 0.5, 0.5)))
    box = msb.box("Mover", (-0.3, -0.3, 0.5), (0.3, 0.3, 1.1), msb.material("B", color=(0.9, 0.2, 0.1)))
    # Moves 1.2 units along x per frame, spinning a quarter turn (rotation interpolation matters)
    # (keys at frames 0 and 2, rendered at frame 1: in motion on both sides of the frame)
    box.location = (-1.2, 0, 0)
    box.rotation_euler = (0, 0, -0.5)
    box.keyframe_insert("location", frame=0)
    box.keyframe_insert("rotation_euler", frame=0)
    box.location = (1.2, 0, 0)
    box.rotation_euler = (0, 0, 0.5)
    box.keyframe_insert("location", frame=2)
    box.keyframe_insert("rotation_euler", frame=2)
    _linear_keys(box)
    scene.frame_set(1)
    scene.render.use_motion_blur = blur
    scene.render.motion_blur_shutter = shutter
    scene.render.motion_blur_position = position
    return box


def _linear_keys(ob):
    """Linear keyframes on Blender 4.5 (action.fcurves) and 5.x (layered actions)."""
    act = ob.animation_data.action
    curves = []
    if hasattr(act, "fcurves"):
        curves = list(act.fcurves)
    for layer in getattr(act, "layers", []):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", []):
                curves += list(bag.fcurves)
    for fc in curves:
        for kp in fc.keyframe_points:
            kp.interpolation = 'LINEAR'


# Principled BSDF inputs per case; "_distribution" and "_color" are not inputs: the microfacet
# distribution and the base colour (default (0.6, 0.35, 0.2)).
PRINCIPLED_CASES = {
    "dielectric_r0.2": dict(Roughness=0.2),
    "dielectric_r0.5": dict(Roughness=0.5),
    "dielectric_r0.8_ggx": dict(Roughness=0.8, _distribution='GGX'),
    "metal_r0.4": dict(Roughness=0.4, Metallic=1.0),
    "metal_r0.7_gold": dict(Roughness=0.7, Metallic=1.0, _color=(1.0, 0.77, 0.34)),
    # Dark bases, so that the specular layers dominate: ignoring coat or tint fails these
    # (measured: coat ignored -3.6 % and 3 blocks, tint ignored +2 % and 2 blocks).
    "specular_tint": dict(Roughness=0.3, _color=(0.02, 0.02, 0.02), **{"Specular Tint": (1.0, 0.3, 0.2, 1.0)}),
    "coat": dict(Roughness=0.6, _color=(0.02, 0.02, 0.02), **{"Coat Weight": 1.0, "Coat Roughness": 0.1,
                                                              "Coat IOR": 1.5}),
    "coat_tinted_half": dict(Roughness=0.5, _color=(0.3, 0.3, 0.3), **{"Coat Weight": 0.5, "Coat Roughness": 0.3,
                                                                       "Coat Tint": (0.3, 0.6, 1.0, 1.0)}),
    "metal_anisotropic": dict(Roughness=0.4, Metallic=1.0, _color=(0.9, 0.9, 0.9), Anisotropic=0.9),
    "metal_anisotropic_rotated": dict(Roughness=0.4, Metallic=1.0, _color=(0.9, 0.9, 0.9), Anisotropic=0.9,
                                      **{"Anisotropic Rotation": 0.25}),
}


def principled_sphere(scene, case):
    """lit_room, a grey diffuse floor and a smooth UV sphere of PRINCIPLED_CASES[case]."""
    import bpy
    import make_sample_blends as msb
    params = dict(PRINCIPLED_CASES[case])
    dist = params.pop("_distribution", None)
    color = params.pop("_color", (0.6, 0.35, 0.2))
    lit_room(scene)
    floor = msb.material("Floor", "diffuse", color=(0.4, 0.4, 0.4))
    msb.quad("Floor", (-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0), floor)
    m = msb.material("P", "principled", color=color, **params)
    if dist:
        m.node_tree.nodes["Principled BSDF"].distribution = dist
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=0.8, location=(0, 0, 0.8))
    sph = bpy.context.active_object
    sph.data.materials.append(m)
    sph.data.shade_smooth()
