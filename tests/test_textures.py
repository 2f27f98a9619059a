"""Textures and utility nodes: exact texel values and UV orientation in emission-only renders,
colour spaces, Mapping / Checker / Gradient against analytic values, and agreement with Cycles
(image mean and 8x8 block test, same test run) for textured Principled materials, node chains,
normal maps and alpha (transparent shadows and camera rays)."""
import bpy
import numpy as np
import pytest

from addon import final_render
from helpers import (byte_image, bumped, compare, engine_renders, leaf_cards, lit_room, msb, normal_mapped,
                     render_combined, scaled_coordinate, textured_principled)


def sock(node, identifier, outputs=False):
    return next(s for s in (node.outputs if outputs else node.inputs) if s.identifier == identifier)


def linear_from_srgb(b):
    x = b / 255.0
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def flat_view(scene, size=64):
    """Orthographic camera looking down at the unit quad [-1, 1]^2 (UV (0,0) bottom-left), box filter
    inside the pixel, 2 samples: emission-only pixels are exact."""
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    cam = msb.camera((0, 0, 5), (0, 0, 0))
    cam.data.type = 'ORTHO'
    cam.data.ortho_scale = 2.0
    cam.rotation_euler = (0, 0, 0)
    scene.vxpg.filter_type = 'BOX'
    scene.vxpg.filter_width = 1.0
    scene.vxpg.max_bounces = 0
    scene.vxpg.use_guiding = False
    me = bpy.data.meshes.new("Quad")
    me.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    ob = msb.add_uvs(bpy.data.objects.new("Quad", me))
    scene.collection.objects.link(ob)
    return ob


def emission_material(name):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    em = nt.nodes.new("ShaderNodeEmission")
    nt.links.new(em.outputs[0], out.inputs["Surface"])
    return m, nt, em


def texel_centres(img, tw, th):
    """Value at the centre pixel of each texel block of an image rendered at th*k x tw*k."""
    h, w = img.shape[:2]
    ys = (np.arange(th) + 0.5) * h / th
    xs = (np.arange(tw) + 0.5) * w / tw
    return img[ys.astype(int)][:, xs.astype(int)]


TEXELS = np.array([[[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255], [200, 100, 50, 255]],
                   [[10, 20, 30, 255], [128, 128, 128, 255], [255, 255, 255, 255], [0, 0, 0, 255]]], dtype=np.uint8)


@pytest.mark.parametrize("colorspace", ["sRGB", "Non-Color"])
def test_image_texture_exact_texels_uv_orientation_and_colour_space(empty_scene, colorspace):
    scene = empty_scene
    ob = flat_view(scene, size=64)
    m, nt, em = emission_material("Tex")
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = byte_image("checker4x2", TEXELS, colorspace)
    tex.interpolation = 'Closest'
    nt.links.new(tex.outputs["Color"], em.inputs["Color"])
    em.inputs["Strength"].default_value = 2.0
    ob.data.materials.append(m)
    img = render_combined(scene, samples=2)  # rows bottom-up
    got = texel_centres(img, 4, 2)
    expect = (linear_from_srgb(TEXELS[..., :3]) if colorspace == "sRGB" else TEXELS[..., :3] / 255.0) * 2.0
    np.testing.assert_allclose(got, expect, rtol=1e-4, atol=1e-5)


def test_float_image_mapping_and_extension(empty_scene):
    scene = empty_scene
    ob = flat_view(scene, size=64)
    m, nt, em = emission_material("FloatTex")
    img = bpy.data.images.new("hdr", 2, 2, alpha=True, float_buffer=True)
    px = np.array([[[0.5, 1.5, 3.0, 1], [7.0, 0.25, 0.0, 1]], [[0.0, 0.0, 10.0, 1], [1.0, 1.0, 1.0, 1]]], np.float32)
    img.pixels.foreach_set(px.ravel())
    img.pack()
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    tex.interpolation = 'Closest'
    tex.extension = 'REPEAT'
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (2.0, 2.0, 1.0)  # the 2x2 image repeats twice each way
    coord = nt.nodes.new("ShaderNodeTexCoord")
    nt.links.new(coord.outputs["UV"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    nt.links.new(tex.outputs["Color"], em.inputs["Color"])
    ob.data.materials.append(m)
    got = texel_centres(render_combined(scene, samples=2), 4, 4)
    expect = np.tile(px[..., :3], (2, 2, 1))
    np.testing.assert_allclose(got, expect, rtol=1e-5)


def test_checker_and_gradient_on_generated_coordinates(empty_scene):
    scene = empty_scene
    ob = flat_view(scene, size=64)
    m, nt, em = emission_material("Proc")
    checker = nt.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 4.0
    checker.inputs["Color1"].default_value = (1, 0, 0, 1)
    checker.inputs["Color2"].default_value = (0, 0, 1, 1)
    grad = nt.nodes.new("ShaderNodeTexGradient")  # linear in Generated x: 0 at the left, 1 at the right
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type = 'RGBA'
    mix.blend_type = 'MULTIPLY'
    sock(mix, "Factor_Float").default_value = 1.0
    nt.links.new(checker.outputs["Color"], sock(mix, "A_Color"))
    nt.links.new(grad.outputs["Color"], sock(mix, "B_Color"))
    nt.links.new(sock(mix, "Result_Color", True), em.inputs["Color"])
    ob.data.materials.append(m)
    img = render_combined(scene, samples=2)
    h, w = img.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w]
    gx, gy = (xs + 0.5) / w, (ys + 0.5) / h  # Generated = bounds-normalised object coordinates
    first = ((np.floor(gx * 4).astype(int) % 2) == (np.floor(gy * 4).astype(int) % 2))
    # Checker in Generated space with z = 0.5 * 4 = 2 (even): first colour where x, y parities match.
    expect = np.where(first[..., None], [1.0, 0, 0], [0, 0, 1.0]) * gx[..., None]
    interior = (np.abs((gx * 4) % 1 - 0.5) < 0.4) & (np.abs((gy * 4) % 1 - 0.5) < 0.4)
    np.testing.assert_allclose(img[interior], expect[interior], atol=0.02)


def test_utility_node_chain_exact(empty_scene):
    """Math, Vector Math, Separate/Combine, Invert, HSV, ColorRamp, Map Range on a UV ramp."""
    scene = empty_scene
    ob = flat_view(scene, size=32)
    m, nt, em = emission_material("Chain")
    sep, mul = scaled_coordinate(nt, "UV", "X", 0.5)
    ramp = nt.nodes.new("ShaderNodeValToRGB")  # black -> white
    nt.links.new(sep.outputs["Y"], ramp.inputs["Fac"])
    comb = nt.nodes.new("ShaderNodeCombineXYZ")
    nt.links.new(mul.outputs[0], comb.inputs["X"])
    nt.links.new(sep.outputs["Y"], comb.inputs["Y"])
    inv = nt.nodes.new("ShaderNodeInvert")
    nt.links.new(comb.outputs[0], inv.inputs["Color"])
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type = 'RGBA'
    mix.blend_type = 'ADD'
    mix.clamp_result = False
    sock(mix, "Factor_Float").default_value = 1.0
    nt.links.new(inv.outputs[0], sock(mix, "A_Color"))
    nt.links.new(ramp.outputs["Color"], sock(mix, "B_Color"))
    nt.links.new(sock(mix, "Result_Color", True), em.inputs["Color"])
    ob.data.materials.append(m)
    img = render_combined(scene, samples=64)
    h, w = img.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w]
    u, v = (xs + 0.5) / w, (ys + 0.5) / h
    # Invert(1 - c) of (0.5u, v, 0) plus the ramp's grey v; linear in (u, v), so the filter's
    # jitter only adds zero-mean noise (~0.002 at 64 samples)
    expect = np.stack([1 - 0.5 * u + v, 1 - v + v, 1 + v], axis=-1)
    np.testing.assert_allclose(img, expect, atol=0.01)
    assert abs(float((img - expect).mean())) < 1e-3


# --- against Cycles -----------------------------------------------------------------------------
# The scene factories are vxpg_testkit.agreement's: bench/bench_fidelity.py reports the same scenes.

def cycles_agreement(build, seeds=4, spp=16, tol=0.02, block_tol=0.015):
    """Image means within tol of Cycles', and no 8x8 block different beyond both the noise (the
    block test) and block_tol: two renderers' approximations differ by a fraction of a per cent
    (the normal-map floor is 0.7-0.9 % below Cycles in its near-left blocks), which Sobol-
    stratified renders resolve at 4 seeds; the margin keeps that from depending on the noise."""
    v, c, t, crit, rel = compare(engine_renders(build, seeds, spp))
    assert np.all(np.abs(v / c - 1) < tol), f"VXPG mean {v} vs Cycles {c}"
    bad = (t > crit) & (rel > block_tol)
    assert bad.sum() == 0, (f"{bad.sum()} of {t.size} blocks differ beyond noise and {block_tol:.1%}: worst t "
                            f"{t[bad].max():.1f} > {crit.min():.1f}, rel {rel[bad].max():.3f}")
    return v, c


def test_textured_principled_and_node_chains_match_cycles():
    cycles_agreement(textured_principled)


def test_normal_map_matches_cycles():
    cycles_agreement(normal_mapped)


def test_alpha_transparency_and_shadows_match_cycles():
    cycles_agreement(leaf_cards)


def test_fresnel_layer_weight_mix_matches_cycles():
    def build(scene):
        lit_room(scene)
        msb.quad("Floor", (-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0), msb.material("F", color=(0.5, 0.5, 0.5)))
        m = bpy.data.materials.new("Coat")
        m.use_nodes = True
        nt = m.node_tree
        nt.nodes.clear()
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        d = nt.nodes.new("ShaderNodeBsdfDiffuse")
        d.inputs["Color"].default_value = (0.8, 0.1, 0.1, 1)
        gl = nt.nodes.new("ShaderNodeBsdfGlossy")
        gl.inputs["Roughness"].default_value = 0.2
        lw = nt.nodes.new("ShaderNodeLayerWeight")
        lw.inputs["Blend"].default_value = 0.3
        fr = nt.nodes.new("ShaderNodeFresnel")
        mx = nt.nodes.new("ShaderNodeMixShader")
        mathn = nt.nodes.new("ShaderNodeMath")
        mathn.operation = 'MAXIMUM'
        nt.links.new(lw.outputs["Facing"], mathn.inputs[0])
        nt.links.new(fr.outputs[0], mathn.inputs[1])
        nt.links.new(mathn.outputs[0], mx.inputs[0])
        nt.links.new(d.outputs[0], mx.inputs[1])
        nt.links.new(gl.outputs[0], mx.inputs[2])
        nt.links.new(mx.outputs[0], out.inputs["Surface"])
        bpy.ops.mesh.primitive_uv_sphere_add(radius=0.8, location=(0, 0, 0.8))
        sph = bpy.context.active_object
        sph.data.materials.append(m)
        sph.data.shade_smooth()
    cycles_agreement(build)


# --- export -------------------------------------------------------------------------------------

def test_each_image_is_exported_once_and_unsupported_nodes_are_reported(empty_scene):
    scene = empty_scene
    ob = flat_view(scene, size=16)
    img = byte_image("shared", TEXELS)
    mats = []
    for k in range(3):
        m, nt, em = emission_material(f"M{k}")
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.image = img
        nt.links.new(tex.outputs["Color"], em.inputs["Color"])
        if k == 2:
            noise = nt.nodes.new("ShaderNodeTexMagic")
            nt.links.new(noise.outputs["Fac"], em.inputs["Strength"])
        mats.append(m)
    for k, m in enumerate(mats):
        dup = ob.copy()
        dup.data = ob.data.copy()
        dup.data.materials.clear()
        dup.data.materials.append(m)
        dup.location.x = 3 * (k + 1)
        scene.collection.objects.link(dup)
    del final_render.LAST_STATS[:]
    render_combined(scene, samples=1)
    st = final_render.LAST_STATS[-1]
    assert st["images"] == 1, st
    assert st["image_bytes"] == 4 * 2 * 4  # 8-bit stays 8-bit
    w = [x for x in st["warnings"] if "'M2'" in x]
    assert len(w) == 1 and "Magic" in w[0], st["warnings"]
    assert not any("'M0'" in x or "'M1'" in x for x in st["warnings"])


def test_missing_image_renders_magenta_with_a_warning(empty_scene):
    scene = empty_scene
    ob = flat_view(scene, size=16)
    m, nt, em = emission_material("Missing")
    tex = nt.nodes.new("ShaderNodeTexImage")
    img = bpy.data.images.new("gone", 4, 4)
    img.source = 'FILE'
    img.filepath = "/nonexistent/texture.png"  # e.g. a .blend moved without its textures
    tex.image = img
    nt.links.new(tex.outputs["Color"], em.inputs["Color"])
    ob.data.materials.append(m)
    del final_render.LAST_STATS[:]
    img = render_combined(scene, samples=1)
    warnings = final_render.LAST_STATS[-1]["warnings"]
    assert any("'gone'" in w and "magenta" in w for w in warnings), warnings
    np.testing.assert_allclose(img[8, 8], [1.0, 0.0, 1.0], atol=1e-5)


def test_bump_matches_cycles():
    """A smooth sine height field (slopes up to 0.6): the finite-difference gradient is exact."""
    cycles_agreement(bumped)


def _save_png(img, path, depth='8'):
    scene = bpy.context.scene
    scene.view_settings.view_transform = 'Standard'  # the 16-bit file goes through the view transform
    st = scene.render.image_settings
    if hasattr(st, "media_type"):
        st.media_type = 'IMAGE'
    st.file_format = 'PNG'
    st.color_mode = 'RGBA'
    st.color_depth = depth
    img.save_render(path, scene=scene)


@pytest.mark.parametrize("depth", ['8', '16'])
def test_external_png_textures(empty_scene, tmp_path, depth):
    """8-bit PNG files are decoded natively (in parallel, Blender never loads them) and give the
    exact texels; 16-bit PNGs are refused by the native decoder and go through Blender."""
    scene = empty_scene
    src = byte_image("src", TEXELS, 'sRGB')
    path = str(tmp_path / f"tex{depth}.png")
    _save_png(src, path, depth)
    ob = flat_view(scene, size=64)
    m, nt, em = emission_material("FileTex")
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = bpy.data.images.load(path, check_existing=False)
    tex.interpolation = 'Closest'
    nt.links.new(tex.outputs["Color"], em.inputs["Color"])
    ob.data.materials.append(m)
    del final_render.LAST_STATS[:]
    got = texel_centres(render_combined(scene, samples=2), 4, 2)
    st = final_render.LAST_STATS[-1]
    expect = linear_from_srgb(TEXELS[..., :3])
    if depth == '8':
        assert st["images_decoded_natively"] == 1, st
        assert not tex.image.has_data, "Blender loaded the image although it was decoded natively"
        np.testing.assert_allclose(got, expect, rtol=1e-4, atol=1e-5)
    else:
        assert st["images_decoded_natively"] == 0, st
        np.testing.assert_allclose(got, expect, rtol=2e-3, atol=2e-4)


@pytest.mark.parametrize("mode", ['RGBA', 'RGB', 'BW'])
def test_native_png_decoder_matches_blender(empty_scene, tmp_path, mode):
    """Every texel the native PNG decoder (stb_image) produces
    equals Blender's own decode of the same file; random smooth+noisy content makes the encoder
    use all scanline filter types."""
    import vxpg_core
    from addon.export.textures import TextureTable
    from addon.export import ExportReport
    rng = np.random.default_rng(7)
    h, w = 37, 53
    y, x = np.mgrid[0:h, 0:w]
    base = np.stack([x * 4, y * 6, (x + y) * 3, 255 - x], -1) % 256
    a = np.where(rng.random((h, w, 1)) < 0.3, rng.integers(0, 256, (h, w, 4)), base).astype(np.uint8)
    src = byte_image("rnd", a, 'Non-Color')
    path = str(tmp_path / f"rnd_{mode}.png")
    empty_scene.view_settings.view_transform = 'Standard'
    st = empty_scene.render.image_settings
    if hasattr(st, "media_type"):
        st.media_type = 'IMAGE'
    st.file_format, st.color_mode, st.color_depth = 'PNG', mode, '8'
    src.save_render(path, scene=empty_scene)
    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = 'Non-Color'
    scn = vxpg_core.Scene()
    table = TextureTable(scn, ExportReport())
    tid = table.index(img, "test")
    table.finish()
    assert table.native_decoded == 1
    # read back through a 1x1-per-texel lookup: an emission render would filter; use the probe
    ref = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(ref)
    ref = np.rint(ref.reshape(h, w, 4) * 255).astype(np.uint8)
    got = scn.image_texels(tid)
    np.testing.assert_array_equal(got, ref)


# -- interpolation order and kernels against Cycles --------------------------------------------
# Cycles interpolates 8-bit sRGB texels in their stored sRGB codes and decodes after the lookup
# (Linear = bilinear, Cubic and Smart = uniform cubic B-spline on the CPU); converting texels to
# linear first renders every blend between texels brighter.

def assert_blocks_match_cycles(v, c, atol=0.004, rtol=0.02):
    """4x4-pixel block means of two 64x64 renders agree within rtol * |Cycles| + atol."""
    vb, cb = (x.reshape(16, 4, 16, 4, 3).mean(axis=(1, 3)) for x in (v, c))
    err = np.abs(vb - cb) - (rtol * np.abs(cb) + atol)
    bad = [(tuple(int(i) for i in b), float(vb[tuple(b)]), float(cb[tuple(b)])) for b in np.argwhere(err > 0)[:5]]
    assert not bad, (f"{(err > 0).sum()} of {err.size} block values differ from Cycles, worst "
                     f"{np.abs(vb - cb).max():.4f}; means {vb.mean():.4f} vs Cycles {cb.mean():.4f}; e.g. {bad}")


def render_both(build, samples=16):
    """(VXPG, Cycles) renders of build(scene) in fresh files, seed 1."""
    imgs = []
    for engine in ("VXPG", "CYCLES"):
        bpy.ops.wm.read_homefile(use_empty=True)
        build(bpy.context.scene)
        imgs.append(render_combined(bpy.context.scene, engine, samples=samples, seed=1))
    return imgs


def magnified_texture(scene, interpolation, colorspace, extension='REPEAT', scale=1.0):
    """An 8x8 high-contrast byte texture as emission over the whole 64x64 frame (8 px per texel),
    so the interpolated values between texel centres dominate the image."""
    ob = flat_view(scene, size=64)
    m, nt, em = emission_material("Interp")
    rng = np.random.default_rng(7)
    texels = np.zeros((8, 8, 4), np.uint8)
    texels[..., :3] = rng.choice([0, 10, 40, 128, 200, 255], size=(8, 8, 3))
    texels[..., 3] = 255
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = byte_image("interp8", texels, colorspace)
    tex.interpolation = interpolation
    tex.extension = extension
    if scale != 1.0:  # UVs beyond [0, 1] show the extension mode at the borders
        mapping = nt.nodes.new("ShaderNodeMapping")
        mapping.inputs["Location"].default_value = (-(scale - 1) / 2, -(scale - 1) / 2, 0)
        mapping.inputs["Scale"].default_value = (scale, scale, 1.0)
        coord = nt.nodes.new("ShaderNodeTexCoord")
        nt.links.new(coord.outputs["UV"], mapping.inputs["Vector"])
        nt.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    nt.links.new(tex.outputs["Color"], em.inputs["Color"])
    em.inputs["Strength"].default_value = 1.0
    ob.data.materials.append(m)


@pytest.mark.parametrize("interpolation,colorspace,extension,scale", [
    ("Linear", "sRGB", "REPEAT", 1.0), ("Linear", "Non-Color", "REPEAT", 1.0),
    ("Cubic", "sRGB", "REPEAT", 1.0), ("Cubic", "Non-Color", "EXTEND", 1.0), ("Smart", "sRGB", "REPEAT", 1.0),
    ("Linear", "sRGB", "CLIP", 1.25), ("Cubic", "sRGB", "MIRROR", 1.25), ("Cubic", "sRGB", "CLIP", 1.25)])
def test_image_interpolation_matches_cycles(empty_scene, interpolation, colorspace, extension, scale):
    v, c = render_both(lambda scene: magnified_texture(scene, interpolation, colorspace, extension, scale))
    assert_blocks_match_cycles(v, c)
    assert abs(v.mean() / c.mean() - 1) < 0.005, f"image mean {v.mean():.5f} vs Cycles {c.mean():.5f}"


def emissive_image_quad(scene, image, interpolation, alpha_to_strength=False):
    """flat_view with the image as emission colour (optionally Alpha -> strength 0.25 + alpha)."""
    ob = flat_view(scene, size=64)
    m, nt, em = emission_material("ImageEmission")
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = image()
    tex.interpolation = interpolation
    nt.links.new(tex.outputs["Color"], em.inputs["Color"])
    if alpha_to_strength:
        add = nt.nodes.new("ShaderNodeMath")
        add.inputs[1].default_value = 0.25
        nt.links.new(tex.outputs["Alpha"], add.inputs[0])
        nt.links.new(add.outputs[0], em.inputs["Strength"])
    ob.data.materials.append(m)
    return tex.image


def test_16bit_png_linear_interpolation_matches_cycles(empty_scene, tmp_path):
    """A 16-bit sRGB PNG goes through Blender as float; Cycles still interpolates its sRGB codes
    and decodes after the lookup, so must we."""
    path = str(tmp_path / "interp16.png")
    rng = np.random.default_rng(3)
    texels = np.zeros((8, 8, 4), np.uint8)
    texels[..., :3] = rng.choice([0, 20, 128, 255], size=(8, 8, 3))
    texels[..., 3] = 255
    _save_png(byte_image("src16", texels, 'sRGB'), path, '16')

    def build(scene):
        img = emissive_image_quad(scene, lambda: bpy.data.images.load(path, check_existing=False), 'Linear')
        assert img.is_float and img.colorspace_settings.name == 'sRGB'
    assert_blocks_match_cycles(*render_both(build))


@pytest.mark.parametrize("alpha_mode,alpha_linked,interpolation", [
    ('STRAIGHT', False, 'Linear'), ('STRAIGHT', True, 'Linear'), ('STRAIGHT', True, 'Cubic'),
    ('PREMUL', True, 'Linear'), ('PREMUL', False, 'Closest')])
def test_image_alpha_order_matches_cycles(empty_scene, alpha_mode, alpha_linked, interpolation):
    """Partly transparent 8-bit sRGB texels: Cycles interpolates associated colour, divides by alpha
    only if the Alpha output is linked (else Color stays premultiplied), then decodes."""
    rng = np.random.default_rng(11)
    texels = np.zeros((8, 8, 4), np.uint8)
    texels[..., :3] = rng.choice([0, 60, 200, 255], size=(8, 8, 3))
    texels[..., 3] = rng.choice([0, 64, 160, 255], size=(8, 8))
    if alpha_mode == 'PREMUL':
        texels[..., :3] = (texels[..., :3].astype(np.uint16) * texels[..., 3:] // 255).astype(np.uint8)

    def image():
        img = byte_image("alpha8", texels)
        img.alpha_mode = alpha_mode
        return img
    # Premultiplied + Alpha linked divides by alpha twice (Cycles does): 1/alpha^2 varies fast
    # inside pixels, so more samples.
    spp = 256 if (alpha_mode == 'PREMUL' and alpha_linked) else 64
    v, c = render_both(lambda scene: emissive_image_quad(scene, image, interpolation, alpha_linked), spp)
    assert_blocks_match_cycles(v, c, atol=0.006)
