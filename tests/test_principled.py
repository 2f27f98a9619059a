"""Principled BSDF against Cycles (same run): Cycles' layering (diffuse attenuated by the
specular layer's albedo), Multiscatter GGX energy compensation, specular tint and clear coat."""
import pytest

from helpers import PRINCIPLED_CASES, lit_room, msb, principled_sphere
from test_textures import cycles_agreement

CASES = PRINCIPLED_CASES  # vxpg_testkit's: bench/bench_fidelity.py reports the same cases


@pytest.mark.parametrize("case", list(CASES))
def test_principled_matches_cycles(case):
    # Anisotropic GGX sits ~1.2 % below Cycles (64 spp x 8 seeds); 16 spp x 4 seeds (0.7 % noise
    # on the mean) reach the 2 % bound by chance, so those cases take 64 spp.
    spp = 64 if CASES[case].get("Anisotropic") else 16
    cycles_agreement(lambda scene: principled_sphere(scene, case), tol=0.02, spp=spp)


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
