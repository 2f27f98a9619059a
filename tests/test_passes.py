"""Render passes end to end: registration, pixel contents in the multilayer EXR, compositor sockets,
several view layers, and pass toggles."""

import bpy
import numpy as np
import pytest

from addon import final_render
from helpers import layer_pass, msb, render_to_exr

SAMPLES = 4
PASS_INDEX = 7



ALL_CHANNELS = [
    "ViewLayer.Combined.R", "ViewLayer.Combined.G", "ViewLayer.Combined.B", "ViewLayer.Combined.A",
    "ViewLayer.Depth.Z",
    "ViewLayer.Normal.X", "ViewLayer.Normal.Y", "ViewLayer.Normal.Z",
    "ViewLayer.Position.X", "ViewLayer.Position.Y", "ViewLayer.Position.Z",
    "ViewLayer.Object Index.X",
    "ViewLayer.Denoising Albedo.R", "ViewLayer.Denoising Albedo.G", "ViewLayer.Denoising Albedo.B",
    "ViewLayer.Denoising Normal.X", "ViewLayer.Denoising Normal.Y", "ViewLayer.Denoising Normal.Z",
    "ViewLayer.Sample Count.X",
]


def enable_all_passes(view_layer):
    view_layer.use_pass_z = True
    view_layer.use_pass_normal = True
    view_layer.use_pass_position = True
    view_layer.use_pass_object_index = True
    view_layer.vxpg.use_pass_denoising_data = True
    view_layer.vxpg.use_pass_sample_count = True


def plane_scene(scene, cam_type='PERSP', distance=3.0, size=32):
    """A grey diffuse plane at z=0 filling the frame, seen straight down from `distance` above."""
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.vxpg.samples = SAMPLES
    scene.vxpg.max_bounces = 2
    albedo = (0.8, 0.6, 0.4)
    grey = msb.material("Grey", color=albedo)
    plane = msb.quad("Plane", (-20, -20, 0), (20, -20, 0), (20, 20, 0), (-20, 20, 0), grey)
    plane.pass_index = PASS_INDEX
    cam = msb.camera((0, 0, distance), (0, 0, 0))
    cam.data.type = cam_type
    cam.data.ortho_scale = 4.0
    cam.data.clip_end = 100.0
    msb.light("Lamp", 'POINT', (0.5, 0.5, distance * 0.7), energy=200.0)
    return plane, albedo


def compositor_tree(scene):
    if bpy.app.version >= (5, 0, 0):
        tree = bpy.data.node_groups.new("VXPG Test Compositor", 'CompositorNodeTree')
        scene.compositing_node_group = tree
    else:
        scene.use_nodes = True
        tree = scene.node_tree
    return tree


def enabled_outputs(node):
    return {o.name for o in node.outputs if getattr(o, "enabled", True)}


@pytest.mark.parametrize("cam_type,distance", [('PERSP', 3.0), ('ORTHO', 2.5)])
def test_all_passes_channels_and_values(empty_scene, cam_type, distance):
    scene = empty_scene
    _, albedo = plane_scene(scene, cam_type, distance)
    vl = scene.view_layers[0]
    enable_all_passes(vl)
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)

    missing = [c for c in ALL_CHANNELS if c not in ch]
    assert not missing, f"channels missing from the EXR: {missing}; got {sorted(ch)}"
    h = w = 32
    for name in ALL_CHANNELS:
        a = ch[name]
        assert a.shape == (h, w), (name, a.shape)
        assert np.isfinite(a).all(), f"{name} has NaN/Inf"

    stats = final_render.LAST_STATS[-1]
    assert stats["spp"] == SAMPLES and not stats["cancelled"]

    combined = layer_pass(ch, "Combined", chans="RGBA")
    assert (combined[..., :3] >= 0).all()
    assert combined[..., :3].mean() > 1e-3, "the lit plane renders black"
    np.testing.assert_allclose(combined[..., 3], 1.0, atol=1e-5)

    np.testing.assert_array_equal(ch["ViewLayer.Sample Count.X"], np.full((h, w), SAMPLES, np.float32))
    np.testing.assert_array_equal(ch["ViewLayer.Object Index.X"], np.full((h, w), PASS_INDEX, np.float32))

    depth = ch["ViewLayer.Depth.Z"]
    # The plane is perpendicular to the view axis: z-depth is the distance for every pixel.
    assert depth[h // 2, w // 2] == pytest.approx(distance, rel=1e-4), depth[h // 2, w // 2]
    np.testing.assert_allclose(depth, distance, rtol=1e-4)

    normal = layer_pass(ch, "Normal", chans="XYZ")
    np.testing.assert_allclose(normal, np.broadcast_to([0, 0, 1], normal.shape), atol=1e-4)

    pos = layer_pass(ch, "Position", chans="XYZ")
    np.testing.assert_allclose(pos[..., 2], 0.0, atol=1e-4)
    # Centre pixels straddle the optical axis: within one pixel footprint of the origin.
    footprint = 2 * distance * (18 / 35) / w if cam_type == 'PERSP' else 4.0 / w  # one pixel (35 mm lens)
    assert np.abs(pos[h // 2, w // 2, :2]).max() <= footprint, pos[h // 2, w // 2]
    assert pos[0, 0, 0] < 0 and pos[0, 0, 1] < 0 and pos[-1, -1, 0] > 0 and pos[-1, -1, 1] > 0, \
        "Position pass is not oriented like the image (rows bottom-up, x to the right)"

    alb = layer_pass(ch, "Denoising Albedo")
    np.testing.assert_allclose(alb, np.broadcast_to(albedo, alb.shape), atol=2e-3)
    dn = layer_pass(ch, "Denoising Normal", chans="XYZ")
    np.testing.assert_allclose(np.linalg.norm(dn, axis=-1), 1.0, atol=1e-3)


def test_compositor_render_layers_sockets(empty_scene):
    scene = empty_scene
    vl = scene.view_layers[0]
    enable_all_passes(vl)
    tree = compositor_tree(scene)
    node = tree.nodes.new("CompositorNodeRLayers")
    node.scene = scene
    node.layer = vl.name
    outs = enabled_outputs(node)
    expected = {"Image", "Alpha", "Depth", "Normal", "Position", "Object Index", "Denoising Albedo",
                "Denoising Normal", "Sample Count"}
    assert expected <= outs, f"missing Render Layers sockets: {sorted(expected - outs)}; have {sorted(outs)}"

    vl.vxpg.use_pass_sample_count = False
    vl.vxpg.use_pass_denoising_data = False
    vl.use_pass_z = False
    outs = enabled_outputs(node)
    assert not outs & {"Sample Count", "Denoising Albedo", "Denoising Normal", "Depth"}, sorted(outs)
    assert {"Image", "Normal", "Position", "Object Index"} <= outs, sorted(outs)


def test_two_view_layers(empty_scene):
    scene = empty_scene
    plane_scene(scene, size=24)
    first = scene.view_layers[0]
    enable_all_passes(first)
    second = scene.view_layers.new("Second")
    second.use_pass_z = False
    second.vxpg.use_pass_denoising_data = False
    second.vxpg.use_pass_sample_count = True
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)
    for layer in ("ViewLayer", "Second"):
        for c in "RGBA":
            assert f"{layer}.Combined.{c}" in ch, f"{layer}.Combined.{c} missing; got {sorted(ch)}"
        comb = layer_pass(ch, "Combined", layer=layer)
        assert np.isfinite(comb).all() and comb.mean() > 1e-3, layer
    # Each layer has its own pass set.
    assert "ViewLayer.Depth.Z" in ch and "Second.Depth.Z" not in ch
    assert "Second.Denoising Albedo.R" not in ch and "ViewLayer.Denoising Albedo.R" in ch
    np.testing.assert_array_equal(ch["Second.Sample Count.X"], SAMPLES)
    assert sorted(s["view_layer"] for s in final_render.LAST_STATS) == ["Second", "ViewLayer"]


def test_disabled_layer_is_not_rendered(empty_scene):
    scene = empty_scene
    plane_scene(scene, size=16)
    second = scene.view_layers.new("Second")
    second.use = False
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)
    assert "ViewLayer.Combined.R" in ch
    assert not any(k.startswith("Second.") for k in ch)
    assert [s["view_layer"] for s in final_render.LAST_STATS] == ["ViewLayer"]


def test_disabling_passes_removes_them(empty_scene):
    scene = empty_scene
    plane_scene(scene, size=16)
    vl = scene.view_layers[0]
    enable_all_passes(vl)
    ch = render_to_exr(scene)
    assert set(ALL_CHANNELS) <= set(ch)

    vl.use_pass_z = False
    vl.use_pass_position = False
    vl.vxpg.use_pass_denoising_data = False
    vl.vxpg.use_pass_sample_count = False
    ch = render_to_exr(scene)
    for gone in ("Depth", "Position", "Denoising Albedo", "Denoising Normal", "Sample Count"):
        left = [k for k in ch if k.startswith(f"ViewLayer.{gone}.")]
        assert not left, f"disabled pass still written: {left}"
    for kept in ("ViewLayer.Combined.R", "ViewLayer.Normal.X", "ViewLayer.Object Index.X"):
        assert kept in ch, kept
    np.testing.assert_array_equal(ch["ViewLayer.Object Index.X"], PASS_INDEX)

    vl.use_pass_normal = False
    vl.use_pass_object_index = False
    ch = render_to_exr(scene)
    assert sorted(ch) == ["ViewLayer.Combined.A", "ViewLayer.Combined.B", "ViewLayer.Combined.G",
                          "ViewLayer.Combined.R"], sorted(ch)
