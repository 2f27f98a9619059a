"""Principled BSDF against Cycles (same run): Cycles' layering (diffuse attenuated by the
specular layer's albedo), Multiscatter GGX energy compensation, specular tint and clear coat."""
import pytest

from helpers import msb
from test_textures import cycles_agreement, lit_room

CASES = {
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


@pytest.mark.parametrize("case", list(CASES))
def test_principled_matches_cycles(case):
    params = dict(CASES[case])
    dist = params.pop("_distribution", None)
    color = params.pop("_color", (0.6, 0.35, 0.2))

    def build(scene):
        lit_room(scene)
        floor = msb.material("Floor", "diffuse", color=(0.4, 0.4, 0.4))
        msb.quad("Floor", (-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0), floor)
        m = msb.material("P", "principled", color=color, **params)
        if dist:
            m.node_tree.nodes["Principled BSDF"].distribution = dist
        import bpy
        bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=0.8, location=(0, 0, 0.8))
        sph = bpy.context.active_object
        sph.data.materials.append(m)
        sph.data.shade_smooth()

    # Anisotropic GGX sits ~1.2 % below Cycles (64 spp x 8 seeds); 16 spp x 4 seeds (0.7 % noise
    # on the mean) reach the 2 % bound by chance, so those cases take 64 spp.
    cycles_agreement(build, tol=0.02, spp=64 if params.get("Anisotropic") else 16)


@pytest.mark.parametrize("axis", ["X", "Y"])
def test_anisotropic_with_tangent_node_matches_cycles(axis):
    def build(scene):
        import bpy
        lit_room(scene)
        msb.quad("Floor", (-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0), msb.material("F", "diffuse", color=(0.4,) * 3))
        m = msb.material("P", "principled", color=(0.9, 0.9, 0.9), Roughness=0.4, Metallic=1.0, Anisotropic=0.9)
        nt = m.node_tree
        tan = nt.nodes.new("ShaderNodeTangent")
        tan.direction_type = 'RADIAL'
        tan.axis = axis
        nt.links.new(tan.outputs["Tangent"], nt.nodes["Principled BSDF"].inputs["Tangent"])
        bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=0.8, location=(0, 0, 0.8))
        sph = bpy.context.active_object
        sph.data.materials.append(m)
        sph.data.shade_smooth()
    cycles_agreement(build, tol=0.02, spp=64)  # see test_principled_matches_cycles


@pytest.mark.parametrize("roughness", [0.3, 0.6])
def test_rough_glass_multiscatter_matches_cycles(roughness):
    """Glass BSDF with Cycles' default Multiscatter GGX (energy compensation from our own glass
    albedo tables). Without the compensation r = 0.6 is 10 % darker than Cycles; a residual
    1.5 % difference is already there with plain GGX, hence the 3.5 % bound."""
    def build(scene):
        import bpy
        lit_room(scene)
        p = scene.vxpg
        p.max_bounces = p.transmission_bounces = 8
        msb.quad("Floor", (-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0), msb.material("F", "diffuse", color=(0.4,) * 3))
        m = msb.material("G", "glass", color=(1, 1, 1), ior=1.45, roughness=roughness)
        bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=0.8, location=(0, 0, 0.8))
        sph = bpy.context.active_object
        sph.data.materials.append(m)
        sph.data.shade_smooth()
    cycles_agreement(build, tol=0.035)
