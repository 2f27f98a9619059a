"""Procedural textures (Noise, White Noise, Voronoi, Wave) evaluated natively: emission-only flat
renders compared per pixel with Cycles rendering the same scene in the same test.

The texture coordinate is snapped to the pixel centre (Vector Math Snap + half a pixel) in the
node tree itself, so both renderers evaluate the texture at bit-identical coordinates and any
difference comes from the texture evaluation alone: smooth and discontinuous (cell, hash)
textures alike must agree to float precision."""
import numpy as np
import pytest

from addon import final_render
from addon.export import shader_graph
from helpers import render_combined
from test_textures import emission_material, flat_view

SIZE = 32


def setup(scene, size=SIZE):
    ob = flat_view(scene, size=size)
    scene.vxpg.filter_width = 0.01  # samples stay well inside their pixel
    return ob


def both(scene, samples=1):
    """(VXPG, Cycles) images of the scene, rendered in this process, and VXPG's warnings."""
    del final_render.LAST_STATS[:]
    v = render_combined(scene, 'VXPG', samples=samples)
    warnings = final_render.LAST_STATS[-1]["warnings"] if final_render.LAST_STATS else []
    c = render_combined(scene, 'CYCLES', samples=samples)
    return v, c, warnings


def coords(nt, kind="Object", size=SIZE):
    """Texture Coordinate `kind` snapped to its value at the pixel centre (the quad spans 2 units
    of Object space and 1 of Generated space across `size` pixels)."""
    tc = nt.nodes.new("ShaderNodeTexCoord")
    px = (2.0 if kind == "Object" else 1.0) / size
    snap = nt.nodes.new("ShaderNodeVectorMath")
    snap.operation = 'SNAP'
    snap.inputs[1].default_value = (px, px, px)
    src = tc.outputs[kind]
    if kind == "Generated":  # z is 0.5 up to rounding on the flat quad: drop it rather than snap it
        flat = nt.nodes.new("ShaderNodeVectorMath")
        flat.operation = 'MULTIPLY'
        flat.inputs[1].default_value = (1.0, 1.0, 0.0)
        nt.links.new(src, flat.inputs[0])
        src = flat.outputs[0]
    nt.links.new(src, snap.inputs[0])
    centre = nt.nodes.new("ShaderNodeVectorMath")
    centre.operation = 'ADD'
    centre.inputs[1].default_value = (px / 2, px / 2, px / 2)
    nt.links.new(snap.outputs[0], centre.inputs[0])
    return centre.outputs[0]


def textured(scene, tex_type, output, configure=None, vector="Object", gain=1.0, bias=0.0):
    """Emission quad whose colour is output `output` of a new `tex_type` node, times gain plus
    bias (keeps signed outputs positive: VXPG's film clamps negative emission)."""
    ob = setup(scene)
    m, nt, em = emission_material("Proc")
    tex = nt.nodes.new(tex_type)
    if configure:
        configure(tex)
    co = coords(nt, vector)
    if "Vector" in tex.inputs:
        nt.links.new(co, tex.inputs["Vector"])
    else:  # 1D textures: W varies across the image instead
        sep = nt.nodes.new("ShaderNodeSeparateXYZ")
        add = nt.nodes.new("ShaderNodeMath")
        add.operation = 'ADD'
        nt.links.new(co, sep.inputs[0])
        nt.links.new(sep.outputs["X"], add.inputs[0])
        nt.links.new(sep.outputs["Y"], add.inputs[1])
        nt.links.new(add.outputs[0], tex.inputs["W"])
    out = tex.outputs[output]
    if gain != 1.0 or bias != 0.0:
        ma = nt.nodes.new("ShaderNodeVectorMath")
        ma.operation = 'MULTIPLY_ADD'
        ma.inputs[1].default_value = (gain, gain, gain)
        ma.inputs[2].default_value = (bias, bias, bias)
        nt.links.new(out, ma.inputs[0])
        out = ma.outputs[0]
    nt.links.new(out, em.inputs["Color"])
    ob.data.materials.append(m)
    return tex


def compare(v, c, max_tol=1e-4, mean_tol=1e-5):
    """Per-pixel agreement; returns the max abs difference."""
    assert np.isfinite(v).all()
    assert float(c.std()) > 0.02, f"reference image is flat (std {c.std():.3g})"  # a meaningful comparison
    d = np.abs(v - c)
    assert d.max() < max_tol and d.mean() < mean_tol, f"max |VXPG - Cycles| {d.max():.3g}, mean {d.mean():.3g}"
    return float(d.max())


def assert_no_warning(warnings):
    assert not any("not evaluated" in w or "rendered as" in w for w in warnings), warnings


def configure_from(params):
    def cfg(node):
        for k, val in params.items():
            if k in node.inputs:
                node.inputs[k].default_value = val
            elif hasattr(node, k):
                setattr(node, k, val)
            else:  # a socket this mode hides (Blender 5 removes unavailable ones)
                assert k == "W", k
    return cfg


MAX_DIFF = {}  # test id -> measured max |VXPG - Cycles| (printed with -s)


def record(request, d):
    MAX_DIFF[request.node.name] = d
    print(f"{request.node.name}: max |VXPG - Cycles| = {d:.3g}")


# --- Noise --------------------------------------------------------------------------------------

NOISE_CASES = {
    "3d_fbm_default": dict(),
    "3d_fbm_fractional_detail": dict(Detail=3.4, Roughness=0.62, Lacunarity=2.3, Scale=3.0),
    "3d_fbm_distortion": dict(Distortion=1.7, Detail=1.5),
    "3d_fbm_not_normalized": dict(normalize=False, Detail=2.5),
    "2d_fbm": dict(noise_dimensions='2D', Detail=2.7, Distortion=0.6),
    "1d_fbm": dict(noise_dimensions='1D', W=0.3, Detail=1.3),
    "4d_fbm": dict(noise_dimensions='4D', W=1.37, Detail=2.2, Distortion=0.4),
    "3d_multifractal": dict(noise_type='MULTIFRACTAL', Detail=3.5),
    "3d_ridged": dict(noise_type='RIDGED_MULTIFRACTAL', Detail=3.0, Offset=1.0, Gain=2.0),
    "3d_hybrid": dict(noise_type='HYBRID_MULTIFRACTAL', Detail=2.6, Offset=0.8, Gain=1.2),
    "3d_hetero": dict(noise_type='HETERO_TERRAIN', Detail=2.4, Offset=0.9),
    "4d_ridged": dict(noise_dimensions='4D', noise_type='RIDGED_MULTIFRACTAL', W=-2.5, Detail=2.0, Offset=1.0,
                      Gain=2.0),
    "2d_hetero": dict(noise_dimensions='2D', noise_type='HETERO_TERRAIN', Detail=1.8, Offset=0.7),
    "3d_fbm_large_coordinates": dict(Scale=40000.0, Detail=1.0),  # wraps at 1e5 like Cycles
}


def noise_gain_bias(params):
    """Unnormalised fractals reach outside [0, 1]: bring them into range."""
    if params.get("noise_type", "FBM") != "FBM" or params.get("normalize") is False:
        return 0.2, 0.5
    return 1.0, 0.0


@pytest.mark.parametrize("case", list(NOISE_CASES))
def test_noise_color_matches_cycles(empty_scene, request, case):
    params = NOISE_CASES[case]
    gain, bias = noise_gain_bias(params)
    textured(empty_scene, "ShaderNodeTexNoise", "Color", configure_from(params), gain=gain, bias=bias)
    v, c, warnings = both(empty_scene)
    assert_no_warning(warnings)
    record(request, compare(v, c))


@pytest.mark.parametrize("case", ["3d_fbm_default", "2d_fbm", "4d_fbm", "3d_ridged"])
def test_noise_fac_matches_cycles(empty_scene, request, case):
    params = NOISE_CASES[case]
    gain, bias = noise_gain_bias(params)
    textured(empty_scene, "ShaderNodeTexNoise", "Fac", configure_from(params), gain=gain, bias=bias)
    v, c, warnings = both(empty_scene)
    assert_no_warning(warnings)
    record(request, compare(v, c))


def test_noise_on_generated_coordinates(empty_scene, request):
    textured(empty_scene, "ShaderNodeTexNoise", "Color", configure_from(dict(Scale=7.0)), vector="Generated")
    v, c, _ = both(empty_scene)
    record(request, compare(v, c))


def test_noise_comparison_detects_a_small_shift(empty_scene):
    """The comparison is sharp: the same 4D noise evaluated 0.2 lattice cells away in W fails."""
    textured(empty_scene, "ShaderNodeTexNoise", "Color", configure_from(dict(noise_dimensions='4D', W=0.0)))
    c = render_combined(empty_scene, 'CYCLES', samples=1)
    nodes = empty_scene.objects["Quad"].active_material.node_tree.nodes
    nodes["Noise Texture"].inputs["W"].default_value = 0.2 / 5.0  # 0.2 lattice units at Scale 5
    v = render_combined(empty_scene, 'VXPG', samples=1)
    with pytest.raises(AssertionError):
        compare(v, c)


# --- White Noise --------------------------------------------------------------------------------

@pytest.mark.parametrize("dims", ["1D", "2D", "3D", "4D"])
@pytest.mark.parametrize("output", ["Color", "Value"])
def test_white_noise_matches_cycles(empty_scene, request, dims, output):
    scene = empty_scene
    textured(scene, "ShaderNodeTexWhiteNoise", output, configure_from(dict(noise_dimensions=dims, W=0.75)))
    v, c, warnings = both(scene)
    assert_no_warning(warnings)
    record(request, compare(v, c, max_tol=1e-6, mean_tol=1e-7))


# --- Voronoi ------------------------------------------------------------------------------------

VORONOI_CASES = {
    "3d_f1": dict(),
    "2d_f1": dict(voronoi_dimensions='2D', Randomness=0.8),
    "3d_f2_manhattan": dict(feature='F2', distance='MANHATTAN'),
    "3d_smooth_f1": dict(feature='SMOOTH_F1', Smoothness=0.6),
    "2d_chebychev_fractal": dict(voronoi_dimensions='2D', distance='CHEBYCHEV', Detail=1.5, normalize=True),
    "3d_minkowski": dict(distance='MINKOWSKI', Exponent=1.5),
    "3d_f1_fractal": dict(Detail=2.3, Roughness=0.6, Lacunarity=2.2),
    "4d_f1": dict(voronoi_dimensions='4D', W=0.4),
    "4d_f2": dict(voronoi_dimensions='4D', feature='F2', W=-1.3),
}


@pytest.mark.parametrize("case", list(VORONOI_CASES))
@pytest.mark.parametrize("output", ["Distance", "Color", "Position"])
def test_voronoi_matches_cycles(empty_scene, request, case, output):
    params = dict(Scale=4.0, **VORONOI_CASES[case])
    textured(empty_scene, "ShaderNodeTexVoronoi", output, configure_from(params),
             gain=0.25 if output == "Position" else 1.0, bias=0.5 if output == "Position" else 0.0)
    v, c, warnings = both(empty_scene)
    assert_no_warning(warnings)
    record(request, compare(v, c))


def test_voronoi_comparison_detects_the_other_blender_versions_cell_hash(empty_scene, monkeypatch):
    """Blender 4 hashed Voronoi cells by their float corner (lookup3), Blender 5 by the integer
    cell (PCG): rendering with the other version's hash must fail the comparison."""
    textured(empty_scene, "ShaderNodeTexVoronoi", "Color", configure_from(dict(Scale=4.0)))
    c = render_combined(empty_scene, 'CYCLES', samples=1)
    right = shader_graph._legacy_voronoi_hash()
    monkeypatch.setattr(shader_graph, "_legacy_voronoi_hash", lambda: not right)
    v = render_combined(empty_scene, 'VXPG', samples=1)
    with pytest.raises(AssertionError):
        compare(v, c)
    monkeypatch.setattr(shader_graph, "_legacy_voronoi_hash", lambda: right)
    compare(render_combined(empty_scene, 'VXPG', samples=1), c)


@pytest.mark.parametrize("output", ["Distance", "Color", "W"])
def test_voronoi_1d_matches_cycles(empty_scene, request, output):
    textured(empty_scene, "ShaderNodeTexVoronoi", output,
             configure_from(dict(voronoi_dimensions='1D', feature='F2', Scale=3.0)),
             gain=0.2 if output == "W" else 1.0, bias=0.5 if output == "W" else 0.0)
    v, c, warnings = both(empty_scene)
    assert_no_warning(warnings)
    record(request, compare(v, c))


@pytest.mark.parametrize("feature,dims", [("DISTANCE_TO_EDGE", "3D"), ("DISTANCE_TO_EDGE", "2D"),
                                          ("N_SPHERE_RADIUS", "3D"), ("N_SPHERE_RADIUS", "2D")])
def test_voronoi_edge_and_radius_match_cycles(empty_scene, request, feature, dims):
    out = "Radius" if feature == "N_SPHERE_RADIUS" else "Distance"
    params = dict(feature=feature, voronoi_dimensions=dims, Scale=4.0, Randomness=0.9)
    if feature == "DISTANCE_TO_EDGE":
        params.update(Detail=1.5, normalize=True)
    textured(empty_scene, "ShaderNodeTexVoronoi", out, configure_from(params))
    v, c, warnings = both(empty_scene)
    assert_no_warning(warnings)
    record(request, compare(v, c))


# --- Wave ---------------------------------------------------------------------------------------

WAVE_CASES = {
    "bands_x_sin": dict(),
    "bands_diagonal_saw": dict(bands_direction='DIAGONAL', wave_profile='SAW'),
    "rings_spherical_tri": dict(wave_type='RINGS', rings_direction='SPHERICAL', wave_profile='TRI'),
    "bands_y_distorted": dict(bands_direction='Y', Distortion=4.0, Detail=3.3, **{"Detail Scale": 1.5}),
    "rings_z_distorted_phase": dict(wave_type='RINGS', rings_direction='Z', Distortion=2.0,
                                    **{"Phase Offset": 1.2, "Detail Roughness": 0.7}),
    "rings_x_saw": dict(wave_type='RINGS', rings_direction='X', wave_profile='SAW'),
}


@pytest.mark.parametrize("case", list(WAVE_CASES))
def test_wave_matches_cycles(empty_scene, request, case):
    params = dict(Scale=1.5, **WAVE_CASES[case])
    textured(empty_scene, "ShaderNodeTexWave", "Color", configure_from(params))
    v, c, warnings = both(empty_scene)
    assert_no_warning(warnings)
    record(request, compare(v, c))


def test_wave_fac_matches_cycles(empty_scene, request):
    textured(empty_scene, "ShaderNodeTexWave", "Fac", configure_from(dict(Distortion=3.0, Scale=2.0)))
    v, c, _ = both(empty_scene)
    record(request, compare(v, c))


# --- export -------------------------------------------------------------------------------------

def test_remaining_approximated_textures_still_warn(empty_scene):
    for t in ("ShaderNodeTexNoise", "ShaderNodeTexWhiteNoise", "ShaderNodeTexVoronoi", "ShaderNodeTexWave"):
        assert t not in shader_graph.APPROXIMATED_TEXTURES
    textured(empty_scene, "ShaderNodeTexMagic", "Color")
    del final_render.LAST_STATS[:]
    render_combined(empty_scene, samples=1)
    w = final_render.LAST_STATS[-1]["warnings"]
    assert any("Magic" in x and "not evaluated" in x for x in w), w
