#include "graph_modes.h"

namespace vxpg {

#define VXPG_OP_NAME(e, name) #name,
static const char* const kOpNames[] = {VXPG_GRAPH_OPS(VXPG_OP_NAME)};
#undef VXPG_OP_NAME
static_assert(sizeof(kOpNames) / sizeof(kOpNames[0]) == size_t(GOp::Count), "one name per op");

const char* graph_op_name(GOp op) { return op < GOp::Count ? kOpNames[size_t(op)] : "?"; }

bool graph_op_from_name(const std::string& name, GOp* op) {
  for (size_t i = 0; i < size_t(GOp::Count); ++i)
    if (name == kOpNames[i]) {
      *op = GOp(i);
      return true;
    }
  return false;
}

const std::vector<ModeEnum>& graph_mode_enums() {
#define VXPG_NAME(n) #n,
#define VXPG_ENUM(list)               \
  {                                   \
    #list, { VXPG_##list(VXPG_NAME) } \
  }
  static const std::vector<ModeEnum> enums = {VXPG_ENUM(MATH_OPS),
                                              VXPG_ENUM(VECTOR_OPS),
                                              VXPG_ENUM(BLEND_TYPES),
                                              VXPG_ENUM(GRADIENT_TYPES),
                                              VXPG_ENUM(MAPPING_TYPES),
                                              VXPG_ENUM(MAP_RANGE_TYPES),
                                              VXPG_ENUM(CLAMP_TYPES),
                                              VXPG_ENUM(IMAGE_INTERPOLATIONS),
                                              VXPG_ENUM(IMAGE_EXTENSIONS),
                                              VXPG_ENUM(NORMAL_MAP_SPACES),
                                              VXPG_ENUM(TANGENT_DIRECTIONS),
                                              VXPG_ENUM(NOISE_TYPES),
                                              VXPG_ENUM(VORONOI_FEATURES),
                                              VXPG_ENUM(VORONOI_METRICS),
                                              VXPG_ENUM(WAVE_TYPES),
                                              VXPG_ENUM(WAVE_BANDS_DIRECTIONS),
                                              VXPG_ENUM(WAVE_RINGS_DIRECTIONS),
                                              VXPG_ENUM(WAVE_PROFILES),
                                              VXPG_ENUM(LUT_KINDS),
                                              VXPG_ENUM(COLOR_CONVERSIONS),
                                              VXPG_ENUM(LAYER_WEIGHT_OUTPUTS)};
#undef VXPG_ENUM
#undef VXPG_NAME
  return enums;
}

const std::vector<OpModes>& graph_mode_layouts() {
  using namespace mode;
  static const std::vector<OpModes> layouts = [] {
    std::vector<OpModes> v;
    for (size_t i = 0; i < size_t(GOp::Count); ++i) v.push_back({GOp(i), kOpNames[i], {}});
    auto set = [&](GOp op, std::vector<ModeField> f) { v[size_t(op)].fields = std::move(f); };
    set(GOp::UV, {kUvLayer});
    set(GOp::Channel, {kChannel});
    set(GOp::Image, {kImageInterp, kImageExtension});
    set(GOp::Mapping, {kMapping});
    set(GOp::Math, {kMath});
    set(GOp::VecMath, {kVecMath});
    set(GOp::Mix, {kBlend});
    set(GOp::Lut, {kLut});
    set(GOp::ColorConvert, {kColorConvert});
    set(GOp::LayerWeight, {kLayerWeight});
    set(GOp::Gradient, {kGradient});
    set(GOp::NormalMap, {kNormalMap});
    set(GOp::Clamp, {kClamp});
    set(GOp::MapRange, {kMapRange});
    set(GOp::Bump, {kBumpInvert});
    set(GOp::NoiseTex, {kNoiseDims, kNoiseType, kNoiseNormalize, kNoiseColor});
    set(GOp::WhiteNoise, {kWhiteDims, kWhiteColor});
    set(GOp::Voronoi,
        {kVoronoiDims, kVoronoiFeature, kVoronoiMetric, kVoronoiNormalize, kVoronoiPosition, kVoronoiLegacyHash});
    set(GOp::Wave, {kWaveType, kWaveBands, kWaveRings, kWaveProfile});
    set(GOp::Tangent, {kTangent});
    return v;
  }();
  return layouts;
}

static const ModeEnum* find_enum(const char* name) {
  for (const ModeEnum& e : graph_mode_enums())
    if (std::string(e.name) == name) return &e;
  return nullptr;
}

std::string check_mode(GOp op, int mode) {
  if (op >= GOp::Count) return "unknown op";
  const OpModes& m = graph_mode_layouts()[size_t(op)];
  int covered = 0;
  for (const ModeField& f : m.fields) {
    covered |= ((1 << f.bits) - 1) << f.shift;
    if (!f.values) continue;
    const ModeEnum* e = find_enum(f.values);
    int v = f.of(mode);
    if (!e || v >= int(e->values.size()))
      return std::string(m.name) + " mode: " + f.name + " " + std::to_string(v) + " is not one of " + f.values;
  }
  if (mode & ~covered) return std::string(m.name) + " mode " + std::to_string(mode) + " has bits outside its fields";
  return "";
}

}  // namespace vxpg
