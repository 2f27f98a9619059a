"""White furnace: a closed diffuse enclosure of albedo rho with uniform emission Le seen from
inside has radiance Le * sum_{k=0}^{N+1} rho^k (emission counted up to bounce N+1)."""
import bpy
import numpy as np
import pytest

from helpers import layer_pass, msb, render_to_exr


def furnace_scene(rho, Le, sampling):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = 'VXPG'
    scene.render.resolution_x = scene.render.resolution_y = 32
    scene.render.resolution_percentage = 100
    m = bpy.data.materials.new("Furnace")
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    diff = nt.nodes.new("ShaderNodeBsdfDiffuse")
    diff.inputs["Color"].default_value = (rho, rho, rho, 1)
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (1, 1, 1, 1)
    em.inputs["Strength"].default_value = Le
    add = nt.nodes.new("ShaderNodeAddShader")
    nt.links.new(diff.outputs[0], add.inputs[0])
    nt.links.new(em.outputs[0], add.inputs[1])
    nt.links.new(add.outputs[0], out.inputs["Surface"])
    m.cycles.emission_sampling = sampling
    msb.box("Enclosure", (-1, -1, -1), (1, 1, 1), m)
    msb.camera((0.1, -0.3, 0.05), (0.5, 0.7, 0.2), lens=20)
    return scene


def expected(rho, Le, n):
    return Le * sum(rho ** k for k in range(n + 2))


@pytest.mark.parametrize("sampling", ["FRONT_BACK", "NONE"])
@pytest.mark.parametrize("rho,Le,bounces", [(0.5, 0.5, 64), (0.8, 0.2, 128), (0.5, 0.5, 2), (0.7, 1.0, 0)])
def test_white_furnace(rho, Le, bounces, sampling):
    scene = furnace_scene(rho, Le, sampling)
    p = scene.vxpg
    p.samples = 32
    p.max_bounces = p.diffuse_bounces = bounces
    img = layer_pass(render_to_exr(scene), "Combined")
    assert np.isfinite(img).all()
    vals = img.reshape(-1, 3)
    mean = vals.mean(axis=0)
    se = vals.std(axis=0, ddof=1) / np.sqrt(len(vals))
    exp = expected(rho, Le, bounces)
    z = np.abs(mean - exp) / np.maximum(se, 1e-5 * exp)  # float round-off floor
    # 4 sigma: 12 cases x 3 channels at ~6e-5 two-sided each.
    assert (z < 4).all(), f"mean {mean}, expected {exp}, z {z}"
    if bounces > 32:
        assert np.allclose(mean, Le / (1 - rho), rtol=0.01)
