// The shader graph's op names and `mode` layouts: one table that both sides read. The evaluator
// (shader_graph.cpp) decodes a node's mode with the fields below; the exporter
// (addon/export/shader_graph.py) encodes modes from vxpg_core._core.graph_modes(), which reports
// this table, so no enumeration or bit position is written down twice.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace vxpg {

// Ops: O(enumerator, name the exporter uses). (clang-format would indent the X-macro chains.)
// clang-format off
#define VXPG_GRAPH_OPS(O)                                                                                 \
  O(Const, CONST) O(UV, UV) O(Generated, GENERATED) O(Object, OBJECT) O(Position, POSITION)               \
  O(Normal, NORMAL) O(TrueNormal, TRUE_NORMAL) O(Incoming, INCOMING) O(ObjNormal, OBJ_NORMAL)             \
  O(Backfacing, BACKFACING) O(Gray, GRAY) O(Average, AVERAGE) O(Alpha, ALPHA) O(Channel, CHANNEL)         \
  O(Combine, COMBINE) O(Image, IMAGE) O(Mapping, MAPPING) O(Math, MATH) O(VecMath, VECMATH) O(Mix, MIX)   \
  O(Invert, INVERT) O(HSV, HSV) O(Gamma, GAMMA) O(BrightContrast, BRIGHT_CONTRAST) O(Lut, LUT)            \
  O(ColorConvert, COLOR_CONVERT) O(Fresnel, FRESNEL) O(LayerWeight, LAYER_WEIGHT) O(Checker, CHECKER)     \
  O(Gradient, GRADIENT) O(NormalMap, NORMAL_MAP) O(Clamp, CLAMP) O(MapRange, MAP_RANGE) O(Bump, BUMP)     \
  O(NoiseTex, NOISE_TEX) O(WhiteNoise, WHITE_NOISE) O(Voronoi, VORONOI) O(Wave, WAVE) O(Tangent, TANGENT)
// clang-format on

#define VXPG_OP_ENUMERATOR(e, name) e,
enum class GOp : uint8_t { VXPG_GRAPH_OPS(VXPG_OP_ENUMERATOR) Count };
#undef VXPG_OP_ENUMERATOR

// Enumerations a mode field indexes: V(name) per value, in value order. Names are Blender's
// enum identifiers where Blender has the option (tests/test_graph_modes.py checks them against
// Blender's RNA), so the exporter passes the node's property through unchanged.
// clang-format off
#define VXPG_MATH_OPS(V)                                                                                   \
  V(ADD) V(SUBTRACT) V(MULTIPLY) V(DIVIDE) V(MULTIPLY_ADD) V(POWER) V(LOGARITHM) V(SQRT) V(INVERSE_SQRT)  \
  V(ABSOLUTE) V(EXPONENT) V(MINIMUM) V(MAXIMUM) V(LESS_THAN) V(GREATER_THAN) V(SIGN) V(COMPARE)           \
  V(SMOOTH_MIN) V(SMOOTH_MAX) V(ROUND) V(FLOOR) V(CEIL) V(TRUNC) V(FRACT) V(MODULO) V(FLOORED_MODULO)     \
  V(WRAP) V(SNAP) V(PINGPONG) V(SINE) V(COSINE) V(TANGENT) V(ARCSINE) V(ARCCOSINE) V(ARCTANGENT)          \
  V(ARCTAN2) V(SINH) V(COSH) V(TANH) V(RADIANS) V(DEGREES)
#define VXPG_VECTOR_OPS(V)                                                                                 \
  V(ADD) V(SUBTRACT) V(MULTIPLY) V(DIVIDE) V(MULTIPLY_ADD) V(CROSS_PRODUCT) V(PROJECT) V(REFLECT)         \
  V(REFRACT) V(FACEFORWARD) V(DOT_PRODUCT) V(DISTANCE) V(LENGTH) V(SCALE) V(NORMALIZE) V(SNAP) V(FLOOR)   \
  V(CEIL) V(MODULO) V(WRAP) V(FRACTION) V(ABSOLUTE) V(MINIMUM) V(MAXIMUM) V(SINE) V(COSINE) V(TANGENT)    \
  V(POWER) V(SIGN)
#define VXPG_BLEND_TYPES(V)                                                                                \
  V(MIX) V(DARKEN) V(MULTIPLY) V(BURN) V(LIGHTEN) V(SCREEN) V(DODGE) V(ADD) V(OVERLAY) V(SOFT_LIGHT)      \
  V(LINEAR_LIGHT) V(DIFFERENCE) V(EXCLUSION) V(SUBTRACT) V(DIVIDE) V(HUE) V(SATURATION) V(COLOR) V(VALUE)
#define VXPG_GRADIENT_TYPES(V) V(LINEAR) V(QUADRATIC) V(EASING) V(DIAGONAL) V(SPHERICAL) V(QUADRATIC_SPHERE) V(RADIAL)
#define VXPG_MAPPING_TYPES(V) V(POINT) V(TEXTURE) V(VECTOR) V(NORMAL)
#define VXPG_MAP_RANGE_TYPES(V) V(LINEAR) V(STEPPED) V(SMOOTHSTEP) V(SMOOTHERSTEP)
#define VXPG_CLAMP_TYPES(V) V(MINMAX) V(RANGE)
#define VXPG_IMAGE_INTERPOLATIONS(V) V(Closest) V(Linear) V(Cubic)
#define VXPG_IMAGE_EXTENSIONS(V) V(REPEAT) V(EXTEND) V(CLIP) V(MIRROR)
#define VXPG_NORMAL_MAP_SPACES(V) V(TANGENT) V(OBJECT) V(WORLD)
#define VXPG_TANGENT_DIRECTIONS(V) V(RADIAL) V(UV_MAP)
#define VXPG_NOISE_TYPES(V) V(FBM) V(MULTIFRACTAL) V(HYBRID_MULTIFRACTAL) V(RIDGED_MULTIFRACTAL) V(HETERO_TERRAIN)
#define VXPG_VORONOI_FEATURES(V) V(F1) V(F2) V(SMOOTH_F1) V(DISTANCE_TO_EDGE) V(N_SPHERE_RADIUS)
#define VXPG_VORONOI_METRICS(V) V(EUCLIDEAN) V(MANHATTAN) V(CHEBYCHEV) V(MINKOWSKI)
#define VXPG_WAVE_TYPES(V) V(BANDS) V(RINGS)
#define VXPG_WAVE_BANDS_DIRECTIONS(V) V(X) V(Y) V(Z) V(DIAGONAL)
#define VXPG_WAVE_RINGS_DIRECTIONS(V) V(X) V(Y) V(Z) V(SPHERICAL)
#define VXPG_WAVE_PROFILES(V) V(SIN) V(SAW) V(TRI)
// Not Blender options: which table a LUT node reads, which conversion a colour node does, which
// output of Layer Weight.
#define VXPG_LUT_KINDS(V) V(COLOR_RAMP) V(CURVES)
#define VXPG_COLOR_CONVERSIONS(V) V(RGB_TO_HSV) V(HSV_TO_RGB) V(RGB_TO_HSL) V(HSL_TO_RGB)
#define VXPG_LAYER_WEIGHT_OUTPUTS(V) V(FRESNEL) V(FACING)
// clang-format on

// C++ enumerators of the lists the evaluator switches on.
#define VXPG_M(n) M_##n,
#define VXPG_VO(n) V_##n,
#define VXPG_B(n) B_##n,
#define VXPG_G(n) G_##n,
enum MathOp { VXPG_MATH_OPS(VXPG_M) kNumMathOps };
enum VecOp { VXPG_VECTOR_OPS(VXPG_VO) kNumVecOps };
enum Blend { VXPG_BLEND_TYPES(VXPG_B) kNumBlends };
enum Gradient { VXPG_GRADIENT_TYPES(VXPG_G) kNumGradients };
#undef VXPG_M
#undef VXPG_VO
#undef VXPG_B
#undef VXPG_G

// One field of a mode: `bits` bits from `shift`. `values` names the enumeration it indexes, or
// is null for an integer (a count, a UV layer) or a flag (bits = 1).
struct ModeField {
  const char* name;
  int shift, bits;
  const char* values;
  constexpr int of(int mode) const { return (mode >> shift) & ((1 << bits) - 1); }
};

// The fields of every op with a mode (the others take 0).
namespace mode {
inline constexpr ModeField kUvLayer{"layer", 0, 16, nullptr};
inline constexpr ModeField kChannel{"channel", 0, 2, nullptr};
inline constexpr ModeField kImageInterp{"interpolation", 0, 4, "IMAGE_INTERPOLATIONS"};
inline constexpr ModeField kImageExtension{"extension", 4, 4, "IMAGE_EXTENSIONS"};
inline constexpr ModeField kMapping{"vector_type", 0, 2, "MAPPING_TYPES"};
inline constexpr ModeField kMath{"operation", 0, 6, "MATH_OPS"};
inline constexpr ModeField kVecMath{"operation", 0, 5, "VECTOR_OPS"};
inline constexpr ModeField kBlend{"blend_type", 0, 5, "BLEND_TYPES"};
inline constexpr ModeField kLut{"kind", 0, 1, "LUT_KINDS"};
inline constexpr ModeField kColorConvert{"conversion", 0, 2, "COLOR_CONVERSIONS"};
inline constexpr ModeField kLayerWeight{"output", 0, 1, "LAYER_WEIGHT_OUTPUTS"};
inline constexpr ModeField kGradient{"gradient_type", 0, 3, "GRADIENT_TYPES"};
inline constexpr ModeField kNormalMap{"space", 0, 2, "NORMAL_MAP_SPACES"};
inline constexpr ModeField kClamp{"clamp_type", 0, 1, "CLAMP_TYPES"};
inline constexpr ModeField kMapRange{"interpolation_type", 0, 2, "MAP_RANGE_TYPES"};
inline constexpr ModeField kBumpInvert{"invert", 0, 1, nullptr};
inline constexpr ModeField kNoiseDims{"dimensions", 0, 3, nullptr};
inline constexpr ModeField kNoiseType{"noise_type", 4, 3, "NOISE_TYPES"};
inline constexpr ModeField kNoiseNormalize{"normalize", 8, 1, nullptr};
inline constexpr ModeField kNoiseColor{"color", 9, 1, nullptr};
inline constexpr ModeField kWhiteDims{"dimensions", 0, 3, nullptr};
inline constexpr ModeField kWhiteColor{"color", 3, 1, nullptr};
inline constexpr ModeField kVoronoiDims{"dimensions", 0, 3, nullptr};
inline constexpr ModeField kVoronoiFeature{"feature", 3, 3, "VORONOI_FEATURES"};
inline constexpr ModeField kVoronoiMetric{"distance", 6, 2, "VORONOI_METRICS"};
inline constexpr ModeField kVoronoiNormalize{"normalize", 8, 1, nullptr};
inline constexpr ModeField kVoronoiPosition{"position", 9, 1, nullptr};        // Position/W outputs, not Color/Distance
inline constexpr ModeField kVoronoiLegacyHash{"legacy_hash", 10, 1, nullptr};  // Blender < 4.0's float hash
inline constexpr ModeField kWaveType{"wave_type", 0, 2, "WAVE_TYPES"};
inline constexpr ModeField kWaveBands{"bands_direction", 2, 2, "WAVE_BANDS_DIRECTIONS"};
inline constexpr ModeField kWaveRings{"rings_direction", 4, 2, "WAVE_RINGS_DIRECTIONS"};
inline constexpr ModeField kWaveProfile{"wave_profile", 6, 2, "WAVE_PROFILES"};
inline constexpr ModeField kTangent{"direction_type", 0, 1, "TANGENT_DIRECTIONS"};
}  // namespace mode

struct ModeEnum {
  const char* name;
  std::vector<const char*> values;
};
struct OpModes {
  GOp op;
  const char* name;
  std::vector<ModeField> fields;
};

const char* graph_op_name(GOp op);
// The op named `name`; false if none is.
bool graph_op_from_name(const std::string& name, GOp* op);
const std::vector<ModeEnum>& graph_mode_enums();
// Every op, with the fields of its mode (none: the mode must be 0).
const std::vector<OpModes>& graph_mode_layouts();
// Empty if `mode` is a valid mode of `op` (no bit outside its fields, every enumeration index in
// range), else what is wrong.
std::string check_mode(GOp op, int mode);

}  // namespace vxpg
