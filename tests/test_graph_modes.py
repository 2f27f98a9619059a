"""The shader graph's mode table (native/cpp/graph_modes.h): the exporter packs modes from the
table the core reports, the evaluator decodes them with the same fields, and the enumerations
named after Blender options hold Blender's identifiers. A field moved, widened or renamed on one
side only fails here."""
import itertools

import bpy
import pytest

import vxpg_core
from addon.export.shader_graph import GraphBuilder, Unsupported, mode_values, pack_mode

TABLE = vxpg_core._core.graph_modes()

# Enumerations that are Blender options: (RNA struct, property). Ours may be a subset (options we
# render differently are mapped before packing, e.g. Smart interpolation -> Cubic).
BLENDER_OPTIONS = {
    "MATH_OPS": ("ShaderNodeMath", "operation"),
    "VECTOR_OPS": ("ShaderNodeVectorMath", "operation"),
    "BLEND_TYPES": ("ShaderNodeMix", "blend_type"),
    "GRADIENT_TYPES": ("ShaderNodeTexGradient", "gradient_type"),
    "MAPPING_TYPES": ("ShaderNodeMapping", "vector_type"),
    "MAP_RANGE_TYPES": ("ShaderNodeMapRange", "interpolation_type"),
    "CLAMP_TYPES": ("ShaderNodeClamp", "clamp_type"),
    "IMAGE_INTERPOLATIONS": ("ShaderNodeTexImage", "interpolation"),
    "IMAGE_EXTENSIONS": ("ShaderNodeTexImage", "extension"),
    "NORMAL_MAP_SPACES": ("ShaderNodeNormalMap", "space"),
    "TANGENT_DIRECTIONS": ("ShaderNodeTangent", "direction_type"),
    "NOISE_TYPES": ("ShaderNodeTexNoise", "noise_type"),
    "VORONOI_FEATURES": ("ShaderNodeTexVoronoi", "feature"),
    "VORONOI_METRICS": ("ShaderNodeTexVoronoi", "distance"),
    "WAVE_TYPES": ("ShaderNodeTexWave", "wave_type"),
    "WAVE_BANDS_DIRECTIONS": ("ShaderNodeTexWave", "bands_direction"),
    "WAVE_RINGS_DIRECTIONS": ("ShaderNodeTexWave", "rings_direction"),
    "WAVE_PROFILES": ("ShaderNodeTexWave", "wave_profile"),
}
INTERNAL = {"LUT_KINDS", "COLOR_CONVERSIONS", "LAYER_WEIGHT_OUTPUTS"}


def test_every_enumeration_is_a_blender_option_or_internal():
    assert set(TABLE["enums"]) == set(BLENDER_OPTIONS) | INTERNAL


@pytest.mark.parametrize("enum", sorted(BLENDER_OPTIONS))
def test_enumeration_values_are_blender_identifiers(enum):
    struct, prop = BLENDER_OPTIONS[enum]
    blender = set(getattr(bpy.types, struct).bl_rna.properties[prop].enum_items.keys())
    ours = TABLE["enums"][enum]
    assert len(set(ours)) == len(ours)
    assert set(ours) <= blender, f"{enum}: {sorted(set(ours) - blender)} are not {struct}.{prop} values"


@pytest.mark.parametrize("op", sorted(TABLE["ops"]))
def test_layout_fields_are_disjoint_and_wide_enough(op):
    used = 0
    for f in TABLE["ops"][op]:
        bits = ((1 << f["bits"]) - 1) << f["shift"]
        assert used & bits == 0, f"{op}.{f['name']} overlaps another field"
        used |= bits
        if f["values"] is not None:
            assert len(TABLE["enums"][f["values"]]) <= 1 << f["bits"], f"{op}.{f['name']} is too narrow"


def _field_choices(f):
    if f["values"] is not None:
        return mode_values(f["values"])
    if f["bits"] == 1:
        return [False, True]
    return sorted({0, 1, 2, (1 << f["bits"]) - 1})


@pytest.mark.parametrize("op", sorted(TABLE["ops"]))
def test_every_mode_round_trips_through_the_evaluator_decoder(op):
    """The exporter's pack_mode and the core's decoder agree on every value of every field (all
    combinations where they are few, each value of each field against the others' first values
    otherwise)."""
    layout = TABLE["ops"][op]
    choices = {f["name"]: _field_choices(f) for f in layout}
    combos = list(itertools.product(*choices.values()))
    if len(combos) > 4000:
        first = {k: v[0] for k, v in choices.items()}
        combos = [tuple({**first, k: x}.values()) for k, vs in choices.items() for x in vs]
    for combo in combos:
        fields = dict(zip(choices, combo))
        decoded = vxpg_core._core._graph_mode_decode(op, pack_mode(op, **fields))
        expect = {k: (int(v) if isinstance(v, bool) else v) for k, v in fields.items()}
        assert decoded == expect, (op, fields)


def test_pack_mode_refuses_unknown_missing_and_out_of_range_fields():
    with pytest.raises(ValueError, match="NOT_AN_OP"):
        pack_mode("MATH", operation="NOT_AN_OP")
    with pytest.raises(ValueError, match="feature"):
        pack_mode("VORONOI", dimensions=3, distance="EUCLIDEAN", normalize=False, position=False, legacy_hash=False)
    with pytest.raises(ValueError, match="extra"):
        pack_mode("MATH", operation="ADD", extra=1)
    with pytest.raises(ValueError, match="dimensions"):
        pack_mode("WHITE_NOISE", dimensions=8, color=False)
    assert pack_mode("GAMMA") == 0


def test_an_option_without_a_core_value_makes_the_material_unsupported():
    """A Blender option the core has no value for (a newer Blender's Math operation, say) is an
    Unsupported node: the material falls back with a warning naming it, the render goes on."""
    g = GraphBuilder("m", None, None)
    with pytest.raises(Unsupported, match="NEW_OPERATION"):
        g.node("MATH", [1.0, 2.0], mode={"operation": "NEW_OPERATION"}, kind='float')


@pytest.mark.parametrize("op, mode", [("MATH", len(TABLE["enums"]["MATH_OPS"])), ("GAMMA", 1), ("WAVE", 1 << 8),
                                      ("NOISE_TEX", 6 << 4), ("CLAMP", -1)])
def test_invalid_modes_are_refused_by_the_core(op, mode):
    """A hand-written or stale exporter's mode is an error naming the op, not a silent other
    operation."""
    s = vxpg_core.Scene()
    graph = {"nodes": [{"op": "CONST", "p": [0.5, 0.5, 0.5, 1]}, {"op": op, "mode": mode, "in": [0, 0, 0]}]}
    mat = {"front": {"closures": [{"kind": "diffuse", "base": {"ref": 1}}]}, "graph": graph}
    with pytest.raises(ValueError, match=op):
        s.add_material(mat)
