// Python binding (nanobind). Arrays come in through the buffer protocol; dicts describe
// materials, lights and the camera so the Python exporter stays free of native types.
#include <nanobind/nanobind.h>
#include <type_traits>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <cstring>
#include <initializer_list>
#include <string>
#include <stdexcept>

#include "guiding/box_sampler.h"
#include "image_io.h"
#include "cancel.h"
#include "interactive.h"
#include "parallel.h"
#include "renderer.h"
#include "selfcheck.h"

namespace nb = nanobind;
using namespace nb::literals;
using namespace vxpg;

namespace {

template <typename T>
using Arr = nb::ndarray<const T, nb::c_contig, nb::device::cpu>;
// (n, C) float32 rows: nanobind checks the shape, so the hooks below may index C per row.
template <int C>
using Rows = nb::ndarray<const float, nb::shape<-1, C>, nb::c_contig, nb::device::cpu>;

// nb::cast with the key in the error: a bare nb::cast_error reads "std::bad_cast" in Python.
template <typename T>
T as(nb::handle h, const char* key, const char* expected) {
  try {
    return nb::cast<T>(h);
  } catch (const nb::cast_error&) {
    throw std::invalid_argument(std::string("'") + key + "' must be " + expected + ", not " +
                                nb::cast<std::string>(nb::str(h.type().attr("__name__"))));
  }
}

float get_f(const nb::dict& d, const char* k, float def) { return d.contains(k) ? as<float>(d[k], k, "a number") : def; }
int get_i(const nb::dict& d, const char* k, int def) { return d.contains(k) ? as<int>(d[k], k, "an integer") : def; }
Vec3 get_v(const nb::dict& d, const char* k, Vec3 def) {
  if (!d.contains(k)) return def;
  nb::sequence s = as<nb::sequence>(d[k], k, "3 numbers");
  if (nb::len(s) < 3) throw std::invalid_argument(std::string("expected 3 values for '") + k + "'");
  return Vec3(as<float>(s[0], k, "3 numbers"), as<float>(s[1], k, "3 numbers"), as<float>(s[2], k, "3 numbers"));
}
void get_m4(const nb::dict& d, const char* k, float* out) {
  nb::sequence rows = as<nb::sequence>(d[k], k, "a 4x4 matrix");
  if (nb::len(rows) != 4) throw std::invalid_argument(std::string(k) + " must be 4x4");
  for (int r = 0; r < 4; ++r) {
    nb::sequence row = as<nb::sequence>(rows[r], k, "a 4x4 matrix");
    if (nb::len(row) != 4) throw std::invalid_argument(std::string(k) + " must be 4x4");
    for (int c = 0; c < 4; ++c) out[4 * r + c] = as<float>(row[c], k, "a 4x4 matrix");
  }
}

ClosureKind closure_kind(const std::string& s) {
  if (s == "principled") return ClosureKind::Principled;
  if (s == "diffuse") return ClosureKind::Diffuse;
  if (s == "glossy") return ClosureKind::Glossy;
  if (s == "glass") return ClosureKind::Glass;
  throw std::invalid_argument("unknown closure kind '" + s + "'");
}

// {"ref": node}: a node of the material's graph (its range is checked again against the graph
// by Material::validate_refs; here, that it fits the int16 it is stored in).
int16_t node_ref(nb::handle v) {
  int r = as<int>(as<nb::dict>(v, "ref", "a dict")["ref"], "ref", "an integer");
  if (r < 0 || r > INT16_MAX)
    throw std::invalid_argument("material: graph reference " + std::to_string(r) + " out of range");
  return int16_t(r);
}

MaterialSide parse_side(const nb::dict& d) {
  MaterialSide side;
  if (d.contains("closures")) {
    for (nb::handle h : as<nb::list>(d["closures"], "closures", "a list")) {
      nb::dict c = as<nb::dict>(h, "closures", "a list of dicts");
      Closure cl;
      cl.kind = closure_kind(as<std::string>(c["kind"], "kind", "a string"));
      // A parameter is a constant or {"ref": node} (a node of the material's graph).
      auto param = [&](const char* k, int slot, auto set) {
        if (!c.contains(k)) return;
        nb::handle v = c[k];
        if (nb::isinstance<nb::dict>(v)) cl.ref[slot] = node_ref(v);
        else set();
      };
      param("weight", kParamWeight, [&] { cl.weight = get_f(c, "weight", 1); });
      param("base", kParamBase, [&] { cl.base = get_v(c, "base", Vec3(0.8f)); });
      param("metallic", kParamMetallic, [&] { cl.metallic = get_f(c, "metallic", 0); });
      param("roughness", kParamRoughness, [&] { cl.roughness = get_f(c, "roughness", 0.5f); });
      param("ior", kParamIor, [&] { cl.ior = get_f(c, "ior", 1.5f); });
      param("transmission", kParamTransmission, [&] { cl.transmission = get_f(c, "transmission", 0); });
      if (c.contains("multiscatter")) cl.multiscatter = as<bool>(c["multiscatter"], "multiscatter", "a bool");
      param("specular_tint", kParamSpecularTint, [&] { cl.specular_tint = get_v(c, "specular_tint", Vec3(1)); });
      param("coat_weight", kParamCoatWeight, [&] { cl.coat_weight = get_f(c, "coat_weight", 0); });
      param("coat_roughness", kParamCoatRoughness, [&] { cl.coat_roughness = get_f(c, "coat_roughness", 0.03f); });
      param("coat_ior", kParamCoatIor, [&] { cl.coat_ior = get_f(c, "coat_ior", 1.5f); });
      param("coat_tint", kParamCoatTint, [&] { cl.coat_tint = get_v(c, "coat_tint", Vec3(1)); });
      param("anisotropic", kParamAnisotropic, [&] { cl.anisotropic = get_f(c, "anisotropic", 0); });
      param("aniso_rotation", kParamAnisoRotation, [&] { cl.aniso_rotation = get_f(c, "aniso_rotation", 0); });
      param("tangent", kParamTangent, [] {});  // only a graph reference means anything
      side.closures.push_back(cl);
    }
  }
  auto color_or_ref = [&](const char* k, Color* dst, int16_t* ref) {
    if (!d.contains(k) || d[k].is_none()) return;
    if (nb::isinstance<nb::dict>(d[k])) *ref = node_ref(d[k]);
    else *dst = get_v(d, k, Vec3(0));
  };
  color_or_ref("emission", &side.emission, &side.emission_ref);
  color_or_ref("transparency", &side.transparency, &side.transparency_ref);
  Color unused;
  color_or_ref("normal", &unused, &side.normal_ref);
  if (!is_finite(side.emission)) side.emission = Vec3(0);
  if (!is_finite(side.transparency)) side.transparency = Vec3(0);
  side.transparency = vmin(vmax(side.transparency, Vec3(0)), Vec3(1));
  return side;
}

GOp graph_op(const std::string& s) {
  static const char* names[] = {"CONST", "UV", "GENERATED", "OBJECT", "POSITION", "NORMAL", "TRUE_NORMAL", "INCOMING",
                                "OBJ_NORMAL", "BACKFACING", "GRAY", "AVERAGE", "ALPHA", "CHANNEL", "COMBINE", "IMAGE",
                                "MAPPING", "MATH", "VECMATH", "MIX", "INVERT", "HSV", "GAMMA", "BRIGHT_CONTRAST", "LUT",
                                "COLOR_CONVERT", "FRESNEL", "LAYER_WEIGHT", "CHECKER", "GRADIENT", "NORMAL_MAP", "CLAMP",
                                "MAP_RANGE", "BUMP", "NOISE_TEX", "WHITE_NOISE", "VORONOI", "WAVE",
                                "TANGENT"};
  static_assert(sizeof(names) / sizeof(names[0]) == size_t(GOp::Count), "op names out of sync");
  for (size_t i = 0; i < size_t(GOp::Count); ++i)
    if (s == names[i]) return GOp(i);
  throw std::invalid_argument("unknown shader graph op '" + s + "'");
}

std::shared_ptr<const ShaderGraph> parse_graph(const nb::dict& d) {
  auto g = std::make_shared<ShaderGraph>();
  for (nb::handle h : as<nb::list>(d["nodes"], "nodes", "a list")) {
    nb::dict nd = as<nb::dict>(h, "nodes", "a list of dicts");
    GraphNode n;
    n.op = graph_op(as<std::string>(nd["op"], "op", "a string"));
    n.mode = get_i(nd, "mode", 0);
    n.tex = get_i(nd, "tex", -1);
    if (nd.contains("in")) {
      std::vector<int> ins = as<std::vector<int>>(nd["in"], "in", "a list of integers");
      if (ins.size() > 5) throw std::invalid_argument("shader graph node with more than 5 inputs");
      for (size_t k = 0; k < ins.size(); ++k) n.in[k] = ins[k];
    }
    if (nd.contains("p")) {
      std::vector<float> ps = as<std::vector<float>>(nd["p"], "p", "a list of numbers");
      if (ps.size() > 12) throw std::invalid_argument("shader graph node with more than 12 constants");
      for (size_t k = 0; k < ps.size(); ++k) n.p[k] = ps[k];
    }
    g->nodes.push_back(n);
  }
  if (d.contains("luts"))
    for (nb::handle h : as<nb::list>(d["luts"], "luts", "a list"))
      g->luts.push_back(as<std::vector<float>>(h, "luts", "lists of numbers"));
  return g;
}

Material parse_material(const nb::dict& d) {
  Material m;
  m.front = parse_side(as<nb::dict>(d["front"], "front", "a dict"));
  m.back = (d.contains("back") && !d["back"].is_none()) ? parse_side(as<nb::dict>(d["back"], "back", "a dict")) : m.front;
  std::string es = d.contains("emission_sampling") ? as<std::string>(d["emission_sampling"], "emission_sampling", "a string") : "BOTH";
  if (es == "NONE") m.emission_sampling = kEmitNone;
  else if (es == "FRONT") m.emission_sampling = kEmitFront;
  else if (es == "BACK") m.emission_sampling = kEmitBack;
  else m.emission_sampling = kEmitBoth;  // BOTH and AUTO (sides without emission never contribute)
  if (d.contains("graph") && !d["graph"].is_none()) m.graph = parse_graph(as<nb::dict>(d["graph"], "graph", "a dict"));
  return m;
}

Light parse_light(const nb::dict& d) {
  Light l;
  std::string t = as<std::string>(d["type"], "type", "a string");
  if (t == "POINT") l.type = LightType::Point;
  else if (t == "SPOT") l.type = LightType::Spot;
  else if (t == "SUN") l.type = LightType::Sun;
  else if (t == "RECT") l.type = LightType::Rect;
  else if (t == "ELLIPSE") l.type = LightType::Ellipse;
  else throw std::invalid_argument("unknown light type '" + t + "'");
  l.L = get_v(d, "L", Vec3(0));
  l.pos = get_v(d, "pos", Vec3(0));
  l.axis_u = get_v(d, "axis_u", Vec3(0.5f, 0, 0));
  l.axis_v = get_v(d, "axis_v", Vec3(0, 0.5f, 0));
  l.n = normalize(get_v(d, "n", Vec3(0, 0, -1)));
  l.radius = std::max(0.0f, get_f(d, "radius", 0));
  l.cos_spread = get_f(d, "cos_spread", 1);
  l.spot_cos = get_f(d, "spot_cos", -1);
  l.spot_smooth = get_f(d, "spot_smooth", 0);
  l.visible_camera = !d.contains("visible_camera") || as<bool>(d["visible_camera"], "visible_camera", "a bool");
  if (l.type == LightType::Rect) l.area = 4 * length(cross(l.axis_u, l.axis_v));
  if (l.type == LightType::Ellipse) l.area = kPi * length(cross(l.axis_u, l.axis_v));
  if (!is_finite(l.L) || !is_finite(l.pos) || !is_finite(l.n)) throw std::invalid_argument("light with non-finite parameters");
  return l;
}

void check_window(const std::vector<int>& w, int width, int height) {
  if (w[2] <= 0 || w[3] <= 0 || w[0] < 0 || w[1] < 0 || w[0] + w[2] > width || w[1] + w[3] > height)
    throw std::invalid_argument("render window " + std::to_string(w[2]) + "x" + std::to_string(w[3]) + " at (" +
                                std::to_string(w[0]) + ", " + std::to_string(w[1]) + ") is not inside the " +
                                std::to_string(width) + "x" + std::to_string(height) + " frame");
}

Camera parse_camera(const nb::dict& d) {
  Camera c;
  float m[16];
  get_m4(d, "cam_to_world", m);
  for (int i = 0; i < 12; ++i) c.cam_to_world.m[i] = m[i];
  get_m4(d, "inv_proj", c.inv_proj);
  c.ortho = d.contains("ortho") && as<bool>(d["ortho"], "ortho", "a bool");
  c.clip_start = get_f(d, "clip_start", 1e-4f);
  c.clip_end = get_f(d, "clip_end", 1e30f);
  c.width = get_i(d, "width", 0);
  c.height = get_i(d, "height", 0);
  if (d.contains("window") && !d["window"].is_none()) {  // [x, y, w, h]: a render region
    auto w = as<std::vector<int>>(d["window"], "window", "4 integers");
    if (w.size() != 4) throw std::invalid_argument("camera window must be [x, y, width, height]");
    check_window(w, c.width, c.height);
    c.set_window(w[0], w[1], w[2], w[3]);
  }
  // Panoramic projection and thin lens: optional keys (the viewport's region cameras have neither).
  std::string pano = d.contains("panorama") ? as<std::string>(d["panorama"], "panorama", "a string") : std::string("NONE");
  if (pano == "EQUIRECTANGULAR") c.panorama = Panorama::Equirectangular;
  else if (pano == "FISHEYE_EQUIDISTANT") c.panorama = Panorama::FisheyeEquidistant;
  else if (pano == "FISHEYE_EQUISOLID") c.panorama = Panorama::FisheyeEquisolid;
  else if (pano != "NONE") throw std::invalid_argument("unsupported panorama type '" + pano + "'");
  c.longitude_min = get_f(d, "longitude_min", c.longitude_min);
  c.longitude_max = get_f(d, "longitude_max", c.longitude_max);
  c.latitude_min = get_f(d, "latitude_min", c.latitude_min);
  c.latitude_max = get_f(d, "latitude_max", c.latitude_max);
  c.fisheye_fov = get_f(d, "fisheye_fov", c.fisheye_fov);
  c.fisheye_lens = get_f(d, "fisheye_lens", c.fisheye_lens);
  c.sensor_width = get_f(d, "sensor_width", c.sensor_width);
  c.sensor_height = get_f(d, "sensor_height", c.sensor_height);
  c.shift_x = get_f(d, "shift_x", 0);
  c.shift_y = get_f(d, "shift_y", 0);
  c.aperture_size = get_f(d, "aperture_size", 0);
  if (!std::isfinite(c.aperture_size) || c.aperture_size < 0) c.aperture_size = 0;
  c.focal_distance = get_f(d, "focal_distance", c.focal_distance);
  c.blades = get_i(d, "aperture_blades", 0);
  c.blades_rotation = get_f(d, "aperture_rotation", 0);
  c.aperture_ratio = get_f(d, "aperture_ratio", 1);
  return c;
}

// Receiver normal of the light-sampling test hooks: empty means none (no receiver cosine).
// The guide of a test hook, with superpixel s (-1 = the global tables) checked.
const Guide* hook_guide(const Renderer& r, int s) {
  const Guide* g = r.guide();
  if (!g) throw std::runtime_error("guiding is off");
  if (s < -1 || s >= g->num_superpixels()) throw std::invalid_argument("superpixel " + std::to_string(s) + " out of range");
  return g;
}

Vec3 hook_normal(const std::vector<float>& n) {
  if (n.empty()) return Vec3(0);
  if (n.size() != 3) throw std::invalid_argument("n must be empty or 3 numbers");
  return Vec3(n[0], n[1], n[2]);
}

// The render settings dict as parse_settings reads it: every key read is remembered, so that a
// key nobody reads (a misspelt or retired setting) is an error naming it instead of a silent
// default (pbrt-v4's ParameterDictionary::ReportUnused).
// With `defaults`, it also records every key's default (what an empty dict gives): the one place
// the defaults live, which the add-on's property defaults are tested against.
class SettingsReader {
 public:
  explicit SettingsReader(const nb::dict& d, nb::dict* defaults = nullptr) : d_(d), defaults_(defaults) {}
  bool has(const char* k) {
    read_.emplace_back(k);
    return d_.contains(k);
  }
  template <class T>
  T get(const char* k, T def) {
    if (defaults_) (*defaults_)[k] = def;
    return has(k) ? as<T>(d_[k], k, std::is_same_v<T, bool> ? "a bool" : std::is_same_v<T, int> ? "an integer" : "a number")
                  : def;
  }
  int i(const char* k, int def) { return get<int>(k, def); }
  float f(const char* k, float def) { return get<float>(k, def); }
  bool b(const char* k, bool def) { return get<bool>(k, def); }
  // An enum setting: one of `allowed`, `def` when absent.
  std::string e(const char* k, const char* def, std::initializer_list<const char*> allowed) {
    if (defaults_) (*defaults_)[k] = def;
    std::string v = has(k) ? as<std::string>(d_[k], k, "a string") : std::string(def);
    std::string names;
    for (const char* a : allowed) {
      if (v == a) return v;
      names += std::string(names.empty() ? "'" : ", '") + a + "'";
    }
    throw std::invalid_argument(std::string(k) + " must be one of " + names + ", not '" + v + "'");
  }
  // A two-valued enum setting: true for `yes`, false for `no`; `cur` is the default.
  bool choice(const char* k, bool cur, const char* yes, const char* no) {
    return e(k, cur ? yes : no, {no, yes}) == yes;
  }
  void reject_unread() const {
    for (auto item : d_) {
      std::string key = nb::cast<std::string>(nb::str(item.first));
      if (std::find(read_.begin(), read_.end(), key) == read_.end())
        throw std::invalid_argument("unknown render setting '" + key + "'");
    }
  }

 private:
  const nb::dict& d_;
  nb::dict* defaults_;
  std::vector<std::string> read_;
};

RenderSettings parse_settings(const nb::dict& d, nb::dict* defaults = nullptr) {
  SettingsReader r(d, defaults);
  RenderSettings s;
  s.max_bounces = r.i("max_bounces", s.max_bounces);
  s.diffuse_bounces = r.i("diffuse_bounces", s.diffuse_bounces);
  s.glossy_bounces = r.i("glossy_bounces", s.glossy_bounces);
  s.transmission_bounces = r.i("transmission_bounces", s.transmission_bounces);
  s.film_transparent = r.b("film_transparent", s.film_transparent);
  s.seed = uint64_t(r.i("seed", int(s.seed)));
  const bool random = r.choice("sampling_pattern", s.sampling_pattern == SamplingPattern::Random, "RANDOM", "SOBOL_BURLEY");
  s.sampling_pattern = random ? SamplingPattern::Random : SamplingPattern::SobolBurley;
  const bool throughput = r.choice("russian_roulette", s.roulette == RouletteRule::Throughput, "THROUGHPUT", "CYCLES");
  s.roulette = throughput ? RouletteRule::Throughput : RouletteRule::Cycles;
  s.roulette_depth = std::max(0, r.i("russian_roulette_depth", s.roulette_depth));
  s.filter_type = r.i("filter_type", s.filter_type);
  s.filter_width = r.f("filter_width", s.filter_width);
  GuideSettings& g = s.guide;
  g.enabled = r.b("guiding", g.enabled);
  g.resolution = r.i("guiding_resolution", g.resolution);
  g.fit_to_primary = r.b("guiding_fit_to_primary", g.fit_to_primary);
  g.fit_margin = r.f("guiding_fit_margin", g.fit_margin);
  g.superpixel_size = r.i("guiding_superpixel_size", g.superpixel_size);
  g.supervoxels = r.i("guiding_supervoxels", g.supervoxels);
  g.fuzzy = r.b("guiding_fuzzy", g.fuzzy);
  g.reference_mode = r.choice("guiding_mode", g.reference_mode, "REFERENCE", "PROGRESSIVE");
  g.second_bounce = r.b("guiding_second_bounce", g.second_bounce);
  g.balance_heuristic = r.choice("guiding_mis", g.balance_heuristic, "BALANCE", "POWER");
  g.global_only = r.b("guiding_global_only", g.global_only);
  const bool path = r.choice("guiding_estimator", g.estimator == GuideEstimator::Path, "PATH", "PAPER");
  g.estimator = path ? GuideEstimator::Path : GuideEstimator::Paper;
  g.region_size = r.i("guiding_region_size", g.region_size);
  g.bsdf_fraction = r.f("guiding_bsdf_fraction", g.bsdf_fraction);
  g.learn_bsdf_fraction = r.b("guiding_learn_bsdf_fraction", g.learn_bsdf_fraction);
  g.primary_superpixels = r.choice("guiding_primary_tables", g.primary_superpixels, "SUPERPIXEL", "REGION");
  g.adaptive = r.b("guiding_adaptive", g.adaptive);
  g.adaptive_warmup = std::max(1, r.i("guiding_adaptive_warmup", g.adaptive_warmup));
  g.adaptive_passes = std::max(2, r.i("guiding_adaptive_passes", g.adaptive_passes));
  g.adaptive_query_cost = r.f("guiding_adaptive_query_cost", g.adaptive_query_cost);
  g.adaptive_record_cost = r.f("guiding_adaptive_record_cost", g.adaptive_record_cost);
  AdaptiveSamplingSettings& a = s.adaptive;
  a.enabled = r.b("use_adaptive_sampling", a.enabled);
  a.threshold = std::max(0.0f, r.f("adaptive_threshold", a.threshold));
  a.min_samples = std::max(0, r.i("adaptive_min_samples", a.min_samples));
  r.reject_unread();
  return s;
}

template <typename T>
nb::ndarray<nb::numpy, T> make_array(std::vector<size_t> shape, const std::vector<T>& src) {
  size_t n = 1;
  for (size_t s : shape) n *= s;
  T* data = new T[n];
  std::memcpy(data, src.data(), n * sizeof(T));
  nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<T*>(p); });
  return nb::ndarray<nb::numpy, T>(data, shape.size(), shape.data(), owner);
}

// Film -> averaged passes, rows bottom-up like Blender's RenderPass.rect.
nb::dict film_passes(const Film& f, const Guide* guide) {
  const size_t n = size_t(f.width) * f.height;
  const std::vector<size_t> s4{size_t(f.height), size_t(f.width), 4}, s3{size_t(f.height), size_t(f.width), 3},
      s1{size_t(f.height), size_t(f.width), 1};
  std::vector<float> comb(4 * n), nrm(3 * n), alb(3 * n), dn(3 * n);
  for (size_t i = 0; i < n; ++i) {
    float c = f.count[i], inv = c > 0 ? 1 / c : 0;
    for (int k = 0; k < 4; ++k) comb[4 * i + k] = f.combined[4 * i + k] * inv;
    Vec3 nv(f.normal[3 * i], f.normal[3 * i + 1], f.normal[3 * i + 2]);
    float l = length(nv);
    for (int k = 0; k < 3; ++k) {
      nrm[3 * i + k] = l > 0 ? nv[k] / l : 0;
      alb[3 * i + k] = f.albedo[3 * i + k] * inv;
      dn[3 * i + k] = f.dnormal[3 * i + k] * inv;
    }
  }
  nb::dict out;
  out["Combined"] = make_array(s4, comb);
  out["Depth"] = make_array(s1, f.depth);
  out["Normal"] = make_array(s3, nrm);
  out["Position"] = make_array(s3, f.position);
  out["Denoising Albedo"] = make_array(s3, alb);
  out["Denoising Normal"] = make_array(s3, dn);
  out["Object Index"] = make_array(s1, f.object_index);
  out["Sample Count"] = make_array(s1, f.count);
  if (guide) {
    std::vector<float> spc(3 * n), svc(3 * n), imp(n), gp(n), acc(n);
    for (size_t i = 0; i < n; ++i) {
      float c = f.count[i], inv = c > 0 ? 1 / c : 0;
      Color sc = superpixel_color(*guide, i);
      for (int k = 0; k < 3; ++k) { spc[3 * i + k] = sc[k]; svc[3 * i + k] = f.supervoxel[3 * i + k] * inv; }
      imp[i] = f.importance[i] * inv;
      gp[i] = f.guide_pdf[i] * inv;
      acc[i] = f.attempts[i] > 0 ? f.accepts[i] / f.attempts[i] : 0;
    }
    out["VXPG Superpixel"] = make_array(s3, spc);
    out["VXPG Supervoxel"] = make_array(s3, svc);
    out["VXPG Voxel Importance"] = make_array(s1, imp);
    out["VXPG Guide PDF"] = make_array(s1, gp);
    out["VXPG Guided Acceptance"] = make_array(s1, acc);
  }
  return out;
}

// The PATH test hooks' fixed vertex: x with facing normal n, its voxel, region table and the
// BSDF probability c of the mixture (0 when the guide alone is tested).
struct PathHookVertex {
  const Guide* guide;
  Vec3 x, n;
  int64_t own;
  int table;
  float c;
  int sp = -1;  // superpixel (primary vertex with SUPERPIXEL tables) instead of the region table
};

PathHookVertex path_hook_vertex(const Renderer& r, const std::array<float, 3>& xv, const std::array<float, 3>& nv,
                                bool mixture, int superpixel) {
  const Guide* g = r.guide();
  if (!g || !g->path_mode()) throw std::runtime_error("the PATH estimator is off");
  const RegionGuide& R = g->regions();
  PathHookVertex v{g, Vec3(xv[0], xv[1], xv[2]), normalize(Vec3(nv[0], nv[1], nv[2])), 0, -1, 0};
  v.own = g->voxel(v.x);
  if (superpixel >= 0) {  // the primary vertex with guiding_primary_tables = SUPERPIXEL
    if (!g->primary_superpixels() || !g->superpixels_ready() || superpixel >= g->num_superpixels())
      throw std::runtime_error("no superpixel tables (guiding_primary_tables = SUPERPIXEL, after a rebuild)");
    v.sp = superpixel;
    v.c = mixture ? g->settings().bsdf_fraction : 0.0f;
    return v;
  }
  v.table = R.table(R.region_key(v.x, v.n));
  v.c = !mixture ? 0.0f : v.table >= 0 ? R.bsdf_fraction(v.table) : 1.0f;
  return v;
}

nb::dict stats_dict(const RenderStats& st) {
  nb::dict d;
  d["samples_done"] = st.samples_done;
  d["wall_seconds"] = st.wall_seconds;
  d["cpu_seconds"] = st.cpu_seconds;
  d["first_sample_seconds"] = st.first_sample_seconds;
  d["cancelled"] = st.cancelled;
  d["paths"] = st.paths;
  d["invalid_samples"] = st.invalid_samples;
  d["rays"] = st.work.rays;
  d["guide_evals"] = st.work.guide_evals;
  d["guide_records"] = st.work.records;
  return d;
}

Bsdf test_bsdf(const nb::dict& side, const Vec3& wo) {
  Bsdf b;
  b.frame = Frame(Vec3(0, 0, 1));
  b.ng = Vec3(0, 0, 1);
  build_bsdf(parse_side(side), std::fabs(wo.z), &b, wo.z < 0);
  return b;
}

void mesh_texture_inputs(Mesh& mesh, const nb::object& uv_layers, const nb::object& tangents, const nb::object& texspace) {
  auto layers = [](const nb::object& o, std::vector<std::pair<int, std::vector<float>>>* out) {
    if (o.is_none()) return;
    for (nb::handle h : nb::cast<nb::list>(o)) {
      nb::tuple t = nb::cast<nb::tuple>(h);
      auto a = nb::cast<Arr<float>>(t[1]);
      out->emplace_back(nb::cast<int>(t[0]), std::vector<float>(a.data(), a.data() + a.size()));
    }
  };
  layers(uv_layers, &mesh.uv_layers);
  layers(tangents, &mesh.tangents);
  if (!texspace.is_none()) {
    std::vector<float> ts = nb::cast<std::vector<float>>(texspace);
    if (ts.size() != 6) throw std::invalid_argument("texspace must be (loc x, y, z, size x, y, z)");
    mesh.texspace_loc = Vec3(ts[0], ts[1], ts[2]);
    mesh.texspace_size = Vec3(ts[3], ts[4], ts[5]);
  }
}

Mesh mesh_from_arrays(const Arr<float>& P, const Arr<uint32_t>& tri, const nb::object& N, const nb::object& Nc,
                      const nb::object& uv, const nb::object& slot) {
  if (P.ndim() != 2 || P.shape(1) != 3) throw std::invalid_argument("positions must be (n, 3) float32");
  if (tri.ndim() != 2 || tri.shape(1) != 3) throw std::invalid_argument("triangles must be (m, 3) uint32");
  Mesh mesh;
  mesh.P.assign(P.data(), P.data() + P.size());
  mesh.tri.assign(tri.data(), tri.data() + tri.size());
  if (!N.is_none()) { auto a = nb::cast<Arr<float>>(N); mesh.N.assign(a.data(), a.data() + a.size()); }
  if (!Nc.is_none()) { auto a = nb::cast<Arr<float>>(Nc); mesh.Nc.assign(a.data(), a.data() + a.size()); }
  if (!uv.is_none()) { auto a = nb::cast<Arr<float>>(uv); mesh.uv.assign(a.data(), a.data() + a.size()); }
  if (!slot.is_none()) { auto a = nb::cast<Arr<int32_t>>(slot); mesh.slot.assign(a.data(), a.data() + a.size()); }
  return mesh;
}

std::unique_ptr<ImageTexture> image_from_array(const nb::ndarray<nb::c_contig, nb::device::cpu>& px,
                                              const std::vector<float>& lut, bool quantize, bool srgb_encoded) {
  // uint8 texels, or float32 (kept float; quantize=True: float values k/255 of a byte
  // image read through Image.pixels, stored as 8-bit without a numpy round trip).
  if (px.ndim() != 3 || px.shape(2) != 4) throw std::invalid_argument("image pixels must be (h, w, 4)");
  auto img = std::make_unique<ImageTexture>();
  img->srgb_encoded = srgb_encoded;
  img->height = int(px.shape(0));
  img->width = int(px.shape(1));
  size_t n = size_t(img->width) * img->height * 4;
  bool is_u8 = px.dtype() == nb::dtype<uint8_t>(), is_f32 = px.dtype() == nb::dtype<float>();
  if (!is_u8 && !is_f32) throw std::invalid_argument("image pixels must be uint8 or float32");
  if (is_u8 || quantize) {
    if (lut.size() != 256) throw std::invalid_argument("8-bit images need a 256-entry decode table");
    for (int i = 0; i < 256; ++i) img->lut[i] = lut[i];
    img->u8.resize(n);
    if (is_u8) {
      const uint8_t* p = static_cast<const uint8_t*>(px.data());
      std::copy(p, p + n, img->u8.begin());
    } else {
      const float* p = static_cast<const float*>(px.data());
      nb::gil_scoped_release nogil;
      for (size_t i = 0; i < n; ++i) {
        float v = p[i];
        v = v > 0 ? (v < 1 ? v : 1) : 0;  // also maps NaN to 0
        img->u8[i] = uint8_t(v * 255.0f + 0.5f);
      }
    }
  } else {
    const float* p = static_cast<const float*>(px.data());
    img->is_float = true;
    img->f32.assign(p, p + n);
    for (float& v : img->f32) if (!std::isfinite(v)) v = 0;  // a NaN texel must not poison the film
  }
  return img;
}

struct CancelFlag {
  std::atomic<bool> flag{false};
};

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "VXPG native core: Embree path tracer";

  // Esc during the BVH build or the guide's set-up (an Exception, not a RuntimeError: code that
  // falls back on errors must not swallow a cancel).
  nb::exception<Cancelled>(m, "Cancelled");
  nb::class_<CancelFlag>(m, "CancelFlag",
                         "Set from any thread (e.g. a watcher polling Blender's Esc) to stop Scene.commit and "
                         "Renderer(...) set-up early; they then raise Cancelled. Once set it stays set (the "
                         "phases read it more than once), so a new render takes a new flag.")
      .def(nb::init<>())
      .def("set", [](CancelFlag& c) { c.flag = true; })
      .def("is_set", [](const CancelFlag& c) { return c.flag.load(); });

  m.def("abi_selfcheck", [] {
    SelfCheck r = abi_selfcheck();
    nb::dict d;
    d["ok"] = r.ok; d["hit_ok"] = r.hit_ok; d["canary_intact"] = r.canary_intact;
    d["runtime_version"] = r.runtime_version; d["header_version"] = r.header_version;
    d["native_ray8"] = r.ray8; d["native_ray16"] = r.ray16; d["packet_width"] = std::min(r.packet_width, 8);
    d["embree_library_file"] = r.library_file;
    return d;
  });
  m.def("process_cpu_seconds", &process_cpu_seconds);

  nb::class_<Scene>(m, "Scene")
      .def(nb::init<>())
      .def("set_dynamic", &Scene::set_dynamic)
      .def_prop_rw("use_light_tree", &Scene::light_tree, &Scene::set_light_tree,
                   "Pick finite lights by the light tree (True) or by power alone; set before commit()")
      .def_prop_ro("light_tree_depth", [](const Scene& s) { return s.light_sampler().tree().depth(); })
      .def_prop_ro("light_tree_nodes", [](const Scene& s) { return s.light_sampler().tree().size(); })
      .def_prop_ro("dynamic", &Scene::dynamic)
      .def("add_mesh",
           [](Scene& s, Arr<float> P, Arr<uint32_t> tri, nb::object N, nb::object Nc, nb::object uv, nb::object slot,
              nb::object uv_layers, nb::object tangents, nb::object texspace) {
             Mesh mesh = mesh_from_arrays(P, tri, N, Nc, uv, slot);
             mesh_texture_inputs(mesh, uv_layers, tangents, texspace);
             nb::gil_scoped_release nogil;
             return s.add_mesh(std::move(mesh));
           },
           "positions"_a, "triangles"_a, "normals"_a = nb::none(), "corner_normals"_a = nb::none(),
           "uvs"_a = nb::none(), "material_slots"_a = nb::none(), "uv_layers"_a = nb::none(),
           "tangents"_a = nb::none(), "texspace"_a = nb::none())
      .def("replace_mesh",
           [](Scene& s, int id, Arr<float> P, Arr<uint32_t> tri, nb::object N, nb::object Nc, nb::object uv,
              nb::object slot, nb::object uv_layers, nb::object tangents, nb::object texspace) {
             Mesh mesh = mesh_from_arrays(P, tri, N, Nc, uv, slot);
             mesh_texture_inputs(mesh, uv_layers, tangents, texspace);
             nb::gil_scoped_release nogil;
             s.replace_mesh(id, std::move(mesh));
           },
           "mesh"_a, "positions"_a, "triangles"_a, "normals"_a = nb::none(), "corner_normals"_a = nb::none(),
           "uvs"_a = nb::none(), "material_slots"_a = nb::none(), "uv_layers"_a = nb::none(),
           "tangents"_a = nb::none(), "texspace"_a = nb::none())
      .def("add_image",
           [](Scene& s, nb::ndarray<nb::c_contig, nb::device::cpu> px, std::vector<float> lut, bool quantize,
              bool srgb_encoded) {
             // uint8 texels, or float32 (kept float; quantize=True: float values k/255 of a byte
             // image read through Image.pixels, stored as 8-bit without a numpy round trip).
             // srgb_encoded: lut maps to sRGB codes, decoded after interpolation (texture.h).
             return s.add_image(image_from_array(px, lut, quantize, srgb_encoded));
           },
           "pixels"_a, "lut"_a = std::vector<float>(), "quantize"_a = false, "srgb_encoded"_a = false)
      .def("set_image",
           [](Scene& s, int id, nb::ndarray<nb::c_contig, nb::device::cpu> px, std::vector<float> lut, bool quantize,
              bool srgb_encoded) {
             s.replace_image(id, image_from_array(px, lut, quantize, srgb_encoded));
           },
           "id"_a, "pixels"_a, "lut"_a = std::vector<float>(), "quantize"_a = false, "srgb_encoded"_a = false)
      .def("load_images",
           [](Scene& s, std::vector<int> ids, nb::list sources, std::vector<std::vector<float>> luts,
              std::vector<bool> opaque, std::vector<bool> srgb_encoded, int threads, double max_texel_bytes,
              double max_in_flight_bytes) {
             size_t n = ids.size();
             if (nb::len(sources) != n || luts.size() != n || opaque.size() != n || srgb_encoded.size() != n)
               throw std::invalid_argument("load_images: one source, table and flags per id");
             for (int id : ids)
               if (id < 0 || size_t(id) >= s.images().size())
                 throw std::invalid_argument("load_images: image id " + std::to_string(id) + " out of range");
             DecodeLimits limits;
             if (max_texel_bytes >= 0) limits.texel_bytes = size_t(std::min(max_texel_bytes, 1e18));
             if (max_in_flight_bytes > 0) limits.in_flight_bytes = size_t(std::min(max_in_flight_bytes, 1e18));
             std::vector<ImageSource> src(n);
             for (size_t i = 0; i < n; ++i) {
               nb::handle h = sources[i];
               if (nb::isinstance<nb::bytes>(h)) {
                 nb::bytes b = nb::borrow<nb::bytes>(h);
                 const uint8_t* p = reinterpret_cast<const uint8_t*>(b.c_str());
                 src[i].data.assign(p, p + b.size());
               } else {
                 src[i].path = nb::cast<std::string>(h);
               }
               if (luts[i].size() != 256) throw std::invalid_argument("load_images: 256-entry tables");
               std::copy(luts[i].begin(), luts[i].end(), src[i].lut);
               src[i].opaque = opaque[i];
               src[i].srgb_encoded = srgb_encoded[i];
             }
             std::vector<DecodedImage> dec;
             {
               nb::gil_scoped_release nogil;
               dec = decode_images(src, threads, limits);
             }
             nb::list result;
             for (size_t i = 0; i < n; ++i) {
               if (dec[i].image) {
                 s.replace_image(ids[i], std::move(dec[i].image));
                 result.append(nb::none());
               } else {
                 result.append(nb::make_tuple(dec[i].error.empty() ? "decode failed" : dec[i].error, dec[i].refused));
               }
             }
             return result;
           },
           "ids"_a, "sources"_a, "luts"_a, "opaque"_a, "srgb_encoded"_a, "threads"_a = 0, "max_texel_bytes"_a = -1.0,
           "max_in_flight_bytes"_a = 0.0,
           "Decode image files (str) or file bytes (bytes) in parallel into the given image slots. Returns,\n"
           "per entry, None (loaded) or (error, refused): refused = over max_texel_bytes (all images of this\n"
           "call together, < 0 = no limit) or the largest size, so not to be retried through Blender.\n"
           "max_in_flight_bytes (0 = a quarter of the machine's memory) bounds the decodes run at once.")
      .def_prop_ro("num_images", [](const Scene& s) { return s.images().size(); })
      .def("image_texels", [](const Scene& s, int id) {  // test hook: an 8-bit image's texels (h, w, 4)
        if (id < 0 || size_t(id) >= s.images().size() || s.images()[id]->is_float)
          throw std::invalid_argument("image_texels: not an 8-bit image");
        const ImageTexture& im = *s.images()[id];
        return make_array<uint8_t>({size_t(im.height), size_t(im.width), 4}, im.u8);
      })
      .def_prop_ro("image_bytes", [](const Scene& s) {
        size_t b = 0;
        for (const auto& im : s.images()) b += im->u8.size() + sizeof(float) * im->f32.size();
        return b;
      })
      .def("remove_mesh", &Scene::remove_mesh)
      .def("clear_instances", &Scene::clear_instances)
      .def("clear_lights", &Scene::clear_lights)
      .def("set_material", [](Scene& s, int id, nb::dict d) { s.set_material(id, parse_material(d)); })
      .def_prop_ro("geometry_version", &Scene::geometry_version)
      .def_prop_ro("num_meshes", &Scene::num_meshes)
      .def_prop_ro("num_instances", [](const Scene& s) { return s.instances().size(); })
      .def("add_instance",
           [](Scene& s, int mesh, Arr<float> xf, std::vector<int32_t> mats, int object_index) {
             if (xf.size() != 16) throw std::invalid_argument("transform must be 4x4 float32");
             return s.add_instance(mesh, xf.data(), std::move(mats), object_index);
           },
           "mesh"_a, "transform"_a, "materials"_a, "object_index"_a = 0)
      .def("add_instances",
           [](Scene& s, int mesh, Arr<float> xfs, std::vector<int32_t> mats, Arr<int32_t> object_index, nb::object motion) {
             if (xfs.ndim() != 3 || xfs.shape(1) != 4 || xfs.shape(2) != 4) throw std::invalid_argument("transforms must be (k, 4, 4)");
             size_t k = xfs.shape(0);
             if (object_index.size() != k) throw std::invalid_argument("object_index must have one entry per transform");
             const float* mo = nullptr;
             int steps = 0;
             Arr<float> ma;
             if (!motion.is_none()) {  // (k, steps, 4, 4) transforms over the shutter
               ma = nb::cast<Arr<float>>(motion);
               if (ma.ndim() != 4 || ma.shape(0) != k || ma.shape(2) != 4 || ma.shape(3) != 4)
                 throw std::invalid_argument("motion must be (k, steps, 4, 4)");
               mo = ma.data();
               steps = int(ma.shape(1));
             }
             for (size_t i = 0; i < k; ++i)
               s.add_instance(mesh, xfs.data() + 16 * i, mats, object_index.data()[i], mo ? mo + 16 * steps * i : nullptr, steps);
           },
           "mesh"_a, "transforms"_a, "materials"_a, "object_index"_a, "motion"_a = nb::none())
      .def_prop_ro("has_motion", &Scene::has_motion)
      .def("add_material", [](Scene& s, nb::dict d) { return s.add_material(parse_material(d)); })
      .def("add_light", [](Scene& s, nb::dict d) { s.add_light(parse_light(d)); })
      .def("set_world", [](Scene& s, std::vector<float> c) {
        if (c.size() != 3) throw std::invalid_argument("world colour must have 3 values");
        Vec3 L(c[0], c[1], c[2]);
        s.set_world(is_finite(L) ? vmax(L, Vec3(0)) : Vec3(0));
      })
      // HDRI world: pixels (h, w, 3|4) float32, rows bottom-up (Blender's Image.pixels layout),
      // linear; rotation: 3x3 world->map (orthogonal); strength multiplies the texels.
      .def("set_world_texture",
           [](Scene& s, Arr<float> px, std::vector<std::vector<float>> rot, float strength, const std::string& interp,
              bool srgb_encoded) {
             if (px.ndim() != 3 || (px.shape(2) != 3 && px.shape(2) != 4))
               throw std::invalid_argument("world texture pixels must be (h, w, 3 or 4) float32");
             float R[9];
             if (rot.size() != 3) throw std::invalid_argument("world texture rotation must be 3x3");
             for (int r = 0; r < 3; ++r) {
               if (rot[r].size() != 3) throw std::invalid_argument("world texture rotation must be 3x3");
               for (int c = 0; c < 3; ++c) R[3 * r + c] = rot[r][c];
             }
             for (int a = 0; a < 3; ++a)  // R R^T = I (sampling relies on a measure-preserving map)
               for (int b = 0; b < 3; ++b) {
                 float d = R[3 * a] * R[3 * b] + R[3 * a + 1] * R[3 * b + 1] + R[3 * a + 2] * R[3 * b + 2];
                 if (!(std::fabs(d - (a == b ? 1.0f : 0.0f)) < 1e-3f))
                   throw std::invalid_argument("world texture rotation must be orthogonal");
               }
             EnvMap::Interp ip;
             if (interp == "Linear") ip = EnvMap::Interp::Linear;
             else if (interp == "Closest") ip = EnvMap::Interp::Closest;
             else throw std::invalid_argument("world texture interpolation must be 'Linear' or 'Closest', not '" + interp + "'");
             if (!std::isfinite(strength) || strength < 0) strength = 0;
             int h = int(px.shape(0)), w = int(px.shape(1)), ch = int(px.shape(2));
             std::shared_ptr<const EnvMap> env;
             {
               nb::gil_scoped_release nogil;  // building the distribution of a large map takes a while
               env = std::make_shared<EnvMap>(px.data(), w, h, ch, R, ip, srgb_encoded);
             }
             s.set_world_texture(std::move(env), Color(strength));
           },
           "pixels"_a, "rotation"_a, "strength"_a, "interpolation"_a = "Linear", "srgb_encoded"_a = false)
      .def_prop_ro("has_world_texture", [](const Scene& s) { return s.world_texture() != nullptr; })
      .def("set_camera", [](Scene& s, nb::dict d) { s.set_camera(parse_camera(d)); })
      .def("commit",
           [](Scene& s, CancelFlag* cancel) {
             nb::gil_scoped_release nogil;
             s.commit(cancel ? &cancel->flag : nullptr);
           },
           "cancel"_a = nb::none(),
           "Build what changed (BVHs, lights). cancel: a CancelFlag; once set, the build stops and "
           "Cancelled is raised (the scene is then uncommitted).")
      .def_prop_ro("embree_bytes", &Scene::embree_bytes, "Bytes Embree holds for the BVHs.")
      .def_prop_ro("memory_bytes", &Scene::memory_bytes,
                   "Bytes of the scene: meshes, instances, textures, lights and Embree's BVHs.")
      .def_prop_ro("num_triangles", &Scene::num_triangles)
      .def_prop_ro("num_lights", [](const Scene& s) { return s.lights().size(); })
      .def_prop_ro("bad_vertices", &Scene::bad_vertices)
      .def_prop_ro("bad_triangles", &Scene::bad_triangles)
      .def_ro("build_seconds", &Scene::build_seconds)
      .def_prop_ro("bounds", [](const Scene& s) {
        Vec3 a = s.bounds_min(), b = s.bounds_max();
        return std::vector<float>{a.x, a.y, a.z, b.x, b.y, b.z};
      })
      // Test hooks: light sampling as the integrator does it (selection pmf included).
      .def("sample_lights", [](const Scene& s, std::array<float, 3> p, Rows<3> u, std::vector<float> nrm) {
        size_t n = u.shape(0);
        std::vector<float> wi(3 * n), pdf(n), Le(3 * n), dist(n);
        std::vector<int32_t> delta(n), light(n);
        Vec3 P(p[0], p[1], p[2]);
        const Vec3 N = hook_normal(nrm);
        for (size_t i = 0; i < n; ++i) {
          const float* uu = u.data() + 3 * i;
          float pmf = 0;
          int li = s.light_sampler().sample(uu[0], P, N, &pmf);
          LightSample ls;
          light[i] = li;
          if (li < 0 || !sample_light(s.lights()[li], P, Vec2{uu[1], uu[2]}, &ls)) continue;
          for (int k = 0; k < 3; ++k) { wi[3 * i + k] = ls.wi[k]; Le[3 * i + k] = ls.Le[k]; }
          pdf[i] = pmf * ls.pdf;
          dist[i] = ls.dist;
          delta[i] = ls.delta;
        }
        nb::dict d;
        d["wi"] = make_array<float>({n, 3}, wi); d["pdf"] = make_array<float>({n}, pdf);
        d["Le"] = make_array<float>({n, 3}, Le); d["dist"] = make_array<float>({n}, dist);
        d["delta"] = make_array<int32_t>({n}, delta); d["light"] = make_array<int32_t>({n}, light);
        return d;
      }, "p"_a, "u"_a, "n"_a = std::vector<float>())
      // Selection probability of every light from (p, n) (n empty: no receiver cosine).
      .def("light_selection_pmf", [](const Scene& s, std::array<float, 3> p, std::vector<float> nrm) {
        const Vec3 P(p[0], p[1], p[2]);
        const Vec3 N = hook_normal(nrm);
        std::vector<float> out(s.lights().size());
        for (size_t i = 0; i < out.size(); ++i) out[i] = s.light_sampler().pmf(P, N, int(i));
        return make_array<float>({out.size()}, out);
      }, "p"_a, "n"_a = std::vector<float>())
      // pdf with which NEE from p would have produced direction wi: the value MIS uses.
      .def("light_pdf", [](const Scene& s, std::array<float, 3> p, Rows<3> wi, std::vector<float> nrm) {
        size_t n = wi.shape(0);
        std::vector<float> out(n, 0.0f);
        Vec3 P(p[0], p[1], p[2]);
        const Vec3 N = hook_normal(nrm);
        const auto& L = s.lights();
        for (size_t i = 0; i < n; ++i) {
          Vec3 d(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
          Hit h;
          bool hit = s.intersect(P, d, 0, kInf, &h);
          float tg = hit ? h.t : kInf;
          float acc = 0;
          for (int li : s.analytic_lights()) {
            float t = intersect_light(L[li], P, d);
            if (t < tg) acc += s.light_sampler().pmf(P, N, li) * light_pdf(L[li], P, d, t);
          }
          if (hit) {
            SurfacePoint sp = s.surface(h, d);
            if (sp.light >= 0) acc += s.light_sampler().pmf(P, N, sp.light) * light_pdf(L[sp.light], P, d, h.t);
          } else {
            for (int li : s.infinite_lights()) acc += s.light_sampler().pmf(P, N, li) * light_pdf(L[li], P, d, kInf);
          }
          out[i] = acc;
        }
        return make_array<float>({n}, out);
      }, "p"_a, "wi"_a, "n"_a = std::vector<float>())
      // Radiance an escaped ray in direction wi (unit) sees: every infinite light, the world texture.
      .def("world_emitted", [](const Scene& s, Rows<3> wi) {
        size_t n = wi.shape(0);
        std::vector<float> out(3 * n, 0.0f);
        for (size_t i = 0; i < n; ++i) {
          Vec3 d(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
          Color c(0);
          for (int li : s.infinite_lights()) c += infinite_emitted(s.lights()[li], d);
          for (int k = 0; k < 3; ++k) out[3 * i + k] = c[k];
        }
        return make_array<float>({n, 3}, out);
      })
      // Light selection probability of the world light (-1 without one: a black world).
      .def_prop_ro("world_light_pmf", [](const Scene& s) {
        return s.world_light() >= 0 ? s.light_sampler().pmf(Vec3(0), Vec3(0), s.world_light()) : -1.0f;
      });

  nb::class_<GuideCache>(m, "GuideCache",
                         "The guide's voxel geometry of a dynamic scene, reused while its geometry is unchanged")
      .def(nb::init<>())
      .def_ro("hits", &GuideCache::hits, "renders that reused the geometry")
      .def_ro("builds", &GuideCache::builds, "renders that built it");

  nb::class_<Renderer>(m, "Renderer")
      .def("__init__", [](Renderer* r, std::shared_ptr<Scene> s, nb::dict settings, int threads, nb::object window,
                          GuideCache* cache, CancelFlag* cancel) {
        RenderSettings rs = parse_settings(settings);  // needs the GIL
        if (!s || !s->committed()) throw std::runtime_error("Renderer: scene is not committed");
        Camera cam = s->camera();
        if (!window.is_none()) {
          auto w = nb::cast<std::vector<int>>(window);
          if (w.size() != 4) throw std::invalid_argument("window must be (x, y, width, height)");
          check_window(w, cam.width, cam.height);
          cam.set_window(w[0], w[1], w[2], w[3]);
        }
        nb::gil_scoped_release nogil;                 // the guide's set-up traces rays
        new (r) Renderer(std::move(s), rs, threads, &cam, cancel ? &cancel->flag : nullptr, cache);
      }, "scene"_a, "settings"_a, "threads"_a = 0, "window"_a = nb::none(), "cache"_a = nb::none(),
      "cancel"_a = nb::none(), nb::keep_alive<1, 6>(), nb::keep_alive<1, 7>(),
      "A final-render session of the scene's camera; window (x, y, width, height), pixels from the "
      "bottom left: render only that region of the frame (border render); cache: a GuideCache kept "
      "between renders of the same dynamic scene (persistent data) to reuse the guide's geometry; "
      "cancel: a CancelFlag that stops the guide's set-up (raising Cancelled) and later passes")
      .def("render",
           [](Renderer& r, int samples, double time_limit, int threads, nb::object progress) {
             std::string cb_error;
             ProgressFn fn;
             if (!progress.is_none()) {
               fn = [&](int done, int total, float frac) -> bool {
                 nb::gil_scoped_acquire gil;
                 bool keep = true;
                 try {
                   nb::object res = progress(done, total, frac);
                   if (!res.is_none() && !nb::cast<bool>(res)) keep = false;
                 } catch (nb::python_error& e) {
                   cb_error = e.what();
                   keep = false;
                 }
                 if (PyErr_CheckSignals() != 0) { PyErr_Clear(); keep = false; }
                 return keep;
               };
             }
             RenderStats st;
             {
               nb::gil_scoped_release nogil;
               st = r.render(samples, time_limit, threads, fn);
             }
             nb::dict d = stats_dict(st);
             d["callback_error"] = cb_error;
             return d;
           },
           "samples"_a, "time_limit"_a = 0.0, "threads"_a = 0, "progress"_a = nb::none())
      .def("cancel", &Renderer::cancel)
      .def_prop_ro("samples_done", &Renderer::samples_done)
      .def_prop_ro("converged", &Renderer::converged,
                   "Adaptive sampling: every pixel reached the noise threshold (no more passes run)")
      .def_prop_ro("adaptive_min_samples", [](const Renderer& r) { return r.convergence().min_samples(); },
                   "Adaptive sampling: samples every pixel gets before convergence is checked (0: off)")
      .def("passes", [](const Renderer& r) { return film_passes(r.film(), r.guide()); })
      .def_prop_ro("memory_bytes", &Renderer::memory_bytes,
                   "Bytes this render holds now: film, adaptive sampling, the guide and its records.")
      .def_static("bytes_per_pixel", [](nb::dict settings) { return Renderer::bytes_per_pixel(parse_settings(settings)); },
                  "Native bytes per pixel a render with these settings allocates (the up-front memory guard).")
      .def_prop_ro("guiding", [](const Renderer& r) { return r.guide() != nullptr; })
      .def("guide_stats", [](const Renderer& r) {
        nb::dict d;
        if (!r.guide()) return d;
        const GuideStats& st = r.guide()->stats();
        d["rebuilds"] = st.rebuilds; d["populated_voxels"] = st.populated; d["supervoxels"] = st.clusters;
        d["superpixels"] = st.superpixels; d["build_seconds"] = st.build_seconds; d["injections"] = st.injections;
        d["estimator"] = r.guide()->path_mode() ? "PATH" : "PAPER";
        d["injections_per_pass"] = st.injections_per_pass;
        if (const GuidingTrial* t = r.trial()) {
          d["adaptive_decision"] = to_string(t->decision());
          d["adaptive_decided_at_pass"] = t->decided_at_pass();
          auto strat = [](const GuidingTrial::Strategy& s) {
            nb::dict e;
            e["passes"] = s.passes; e["work"] = s.work; e["rel_var"] = s.rel_var; e["efficiency"] = s.efficiency;
            return e;
          };
          d["adaptive_guided"] = strat(t->guided());
          d["adaptive_unguided"] = strat(t->unguided());
        } else {
          d["adaptive_decision"] = "OFF";
        }
        if (r.guide()->path_mode()) {
          const PathGuideCounts& c = st.path;
          d["region_tables"] = st.region_tables;
          d["region_entries"] = st.region_entries;
          d["merge_seconds"] = st.merge_seconds;
          d["merge_tail_seconds"] = st.merge_tail_seconds;
          std::vector<double> acc;
          std::vector<uint64_t> att;
          for (int b = 0; b < kStatBounces; ++b) {
            att.push_back(c.attempts[b]);
            acc.push_back(c.attempts[b] ? double(c.accepts[b]) / double(c.attempts[b]) : 0.0);
          }
          d["guided_attempts_per_bounce"] = att;
          d["acceptance_per_bounce"] = acc;
          d["guided_fraction"] = c.continuations ? double(c.guided) / double(c.continuations) : 0.0;
          d["primary_injections"] = st.primary_injections;
        }
        return d;
      })
      .def("guide_rebuild", [](Renderer& r) {
        if (!r.guide()) throw std::runtime_error("guiding is off");
        nb::gil_scoped_release nogil;
        r.guide()->rebuild();
      })
      .def("guide_dump", [](const Renderer& r) {
        const Guide* g = r.guide();
        if (!g) throw std::runtime_error("guiding is off");
        auto vox = g->voxels();
        size_t k = vox.size();
        std::vector<int64_t> cell(k);
        std::vector<float> lo(3 * k), hi(3 * k), E(k), mean(k);
        std::vector<int32_t> cl(k), cnt(k);
        for (size_t i = 0; i < k; ++i) {
          cell[i] = vox[i].cell; E[i] = vox[i].E; mean[i] = vox[i].mean; cl[i] = vox[i].cluster; cnt[i] = int32_t(vox[i].count);
          for (int a = 0; a < 3; ++a) { lo[3 * i + a] = vox[i].box.lo[a]; hi[3 * i + a] = vox[i].box.hi[a]; }
        }
        const Film& f = r.film();
        std::vector<int32_t> labels(size_t(f.width) * f.height);
        for (size_t i = 0; i < labels.size(); ++i) labels[i] = g->superpixel_label(i);
        nb::dict d;
        const VoxelGrid& gr = g->grid();
        d["grid_origin"] = std::vector<float>{gr.origin.x, gr.origin.y, gr.origin.z};
        d["grid_cell"] = gr.cell;
        d["grid_n"] = gr.n;
        d["cell"] = make_array<int64_t>({k}, cell);
        d["box_lo"] = make_array<float>({k, 3}, lo);
        d["box_hi"] = make_array<float>({k, 3}, hi);
        d["importance"] = make_array<float>({k}, E);
        d["mean"] = make_array<float>({k}, mean);
        d["count"] = make_array<int32_t>({k}, cnt);
        d["cluster"] = make_array<int32_t>({k}, cl);
        d["superpixel"] = make_array<int32_t>({size_t(f.height), size_t(f.width)}, labels);
        d["superpixel_cluster_pmf"] = make_array<float>({size_t(g->num_superpixels()), size_t(g->num_clusters())},
                                                         g->superpixel_table());
        const GuideStats& st = g->stats();
        d["rebuilds"] = st.rebuilds; d["populated"] = st.populated; d["clusters"] = st.clusters;
        d["superpixels"] = st.superpixels; d["build_seconds"] = st.build_seconds; d["injections"] = st.injections;
        d["last_rebuild_pass"] = st.last_rebuild_pass; d["injections_at_last_rebuild"] = st.injections_at_last_rebuild;
        d["ready"] = g->ready();
        return d;
      })
      // Test hooks for the guided sampler at a fixed shading point x (superpixel s).
      .def("guide_sample", [](const Renderer& r, int s, std::array<float, 3> xv, Rows<5> u) {
        const Guide* g = hook_guide(r, s);
        Vec3 x(xv[0], xv[1], xv[2]);
        int64_t own = g->voxel(x);
        size_t n = u.shape(0);
        std::vector<float> wi(3 * n), pdf(n);
        std::vector<int32_t> ok(n), accepted(n);
        const Scene& sc = *r.scene_ptr();
        for (size_t i = 0; i < n; ++i) {
          const float* uu = u.data() + 5 * i;
          Vec3 w;
          int64_t target;
          float p;
          bool good = s >= 0 ? g->sample(s, x, own, uu[0], uu[1], uu[2], Vec2{uu[3], uu[4]}, &w, &target, &p)
                             : g->sample_global(x, own, uu[1], uu[2], Vec2{uu[3], uu[4]}, &w, &target, &p);
          if (!good) continue;
          ok[i] = 1;
          for (int k = 0; k < 3; ++k) wi[3 * i + k] = w[k];
          pdf[i] = p;
          Hit h;
          if (sc.intersect(x, w, 1e-4f, kInf, &h) && g->voxel(sc.surface(h, w).p) == target) accepted[i] = 1;
        }
        nb::dict d;
        d["wi"] = make_array<float>({n, 3}, wi); d["pdf"] = make_array<float>({n}, pdf);
        d["ok"] = make_array<int32_t>({n}, ok); d["accepted"] = make_array<int32_t>({n}, accepted);
        return d;
      })
      .def("guide_pdf", [](const Renderer& r, int s, std::array<float, 3> xv, Rows<3> wi) {
        const Guide* g = hook_guide(r, s);
        Vec3 x(xv[0], xv[1], xv[2]);
        int64_t own = g->voxel(x);
        size_t n = wi.shape(0);
        std::vector<float> out(n, 0.0f);
        const Scene& sc = *r.scene_ptr();
        for (size_t i = 0; i < n; ++i) {
          Vec3 w(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
          Hit h;
          if (!sc.intersect(x, w, 1e-4f, kInf, &h)) continue;
          Vec3 y = sc.surface(h, w).p;
          out[i] = s >= 0 ? g->pdf(s, x, own, w, y) : g->pdf_global(x, own, w, y);
        }
        return make_array<float>({n}, out);
      })
      // PATH estimator test hooks at a fixed vertex x with facing normal n: the region guide alone
      // (path_guide_sample / path_guide_pdf) and its mixture with a white Lambert BSDF
      // (mixture=True: BSDF with the region's probability c, as the integrator uses it).
      .def("path_guide_sample", [](const Renderer& r, std::array<float, 3> xv, std::array<float, 3> nv, Rows<6> u,
                                   bool mixture, int superpixel) {
        const PathHookVertex v = path_hook_vertex(r, xv, nv, mixture, superpixel);
        const Guide* g = v.guide;
        const RegionGuide& R = g->regions();
        const Vec3 x = v.x, n = v.n;
        const int64_t own = v.own;
        const int table = v.table;
        const float c = v.c;
        size_t m = u.shape(0);
        std::vector<float> wi(3 * m), pdf(m);
        std::vector<int32_t> ok(m), accepted(m);
        const Scene& sc = *r.scene_ptr();
        Frame fr(n);
        for (size_t i = 0; i < m; ++i) {
          const float* uu = u.data() + 6 * i;
          Vec3 w;
          int64_t target = -1;
          float p = 0;
          bool from_bsdf = uu[5] < c;
          if (from_bsdf) w = fr.to_world(sample_cosine_hemisphere(Vec2{uu[3], uu[4]}));
          else if (v.sp >= 0 ? !g->sample(v.sp, x, own, uu[0], uu[1], uu[2], Vec2{uu[3], uu[4]}, &w, &target, &p)
                             : !R.sample(table, x, own, uu[1], uu[2], Vec2{uu[3], uu[4]}, &w, &target, &p))
            continue;
          ok[i] = 1;
          for (int k = 0; k < 3; ++k) wi[3 * i + k] = w[k];
          pdf[i] = p;
          Hit h;
          if (!sc.intersect(x, w, 1e-4f, kInf, &h)) { accepted[i] = from_bsdf; continue; }
          SurfacePoint y = sc.surface(h, w);
          bool opaque = !sc.material(y.material).transparent();
          accepted[i] = from_bsdf || (opaque && g->voxel(y.p) == target);
        }
        nb::dict d;
        d["wi"] = make_array<float>({m, 3}, wi); d["pdf"] = make_array<float>({m}, pdf);
        d["ok"] = make_array<int32_t>({m}, ok); d["accepted"] = make_array<int32_t>({m}, accepted);
        d["table"] = v.sp >= 0 ? v.sp : table; d["c"] = c;
        return d;
      }, "x"_a, "n"_a, "u"_a, "mixture"_a = false, "superpixel"_a = -1)
      .def("path_guide_pdf", [](const Renderer& r, std::array<float, 3> xv, std::array<float, 3> nv, Rows<3> wi,
                                bool mixture, int superpixel) {
        const PathHookVertex v = path_hook_vertex(r, xv, nv, mixture, superpixel);
        const Guide* g = v.guide;
        const RegionGuide& R = g->regions();
        const Vec3 x = v.x, n = v.n;
        const int64_t own = v.own;
        const int table = v.table;
        const float c = v.c;
        size_t m = wi.shape(0);
        std::vector<float> out(m, 0.0f);
        const Scene& sc = *r.scene_ptr();
        for (size_t i = 0; i < m; ++i) {
          Vec3 w(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
          float pb = std::max(0.0f, dot(w, n)) / kPi;
          float pg = 0;
          Hit h;
          if ((table >= 0 || v.sp >= 0) && sc.intersect(x, w, 1e-4f, kInf, &h)) {
            SurfacePoint y = sc.surface(h, w);
            int64_t cell = g->voxel(y.p);
            if (!sc.material(y.material).transparent())
              pg = v.sp >= 0 ? g->pdf_cell(v.sp, x, own, w, cell) : R.pdf(table, x, own, w, cell);
          }
          out[i] = c * pb + (1 - c) * pg;
        }
        return make_array<float>({m}, out);
      }, "x"_a, "n"_a, "wi"_a, "mixture"_a = false, "superpixel"_a = -1)
      .def("guide_superpixel", [](const Renderer& r, size_t pixel, float u) {
        const Camera& c = r.camera();
        if (pixel >= size_t(c.width) * size_t(c.height)) throw std::invalid_argument("pixel out of range");
        return r.guide() ? r.guide()->choose_superpixel(pixel, u) : -1;
      });

  // Box sampler test hooks.
  nb::class_<InteractiveRenderer>(m, "InteractiveRenderer")
      .def(nb::init<int>(), "threads"_a = 0)
      .def("start",
           [](InteractiveRenderer& ir, std::shared_ptr<Scene> s, nb::dict settings, nb::dict camera,
              int preview_pixel_size, int max_samples, bool aux) {
             if (!s || !s->committed()) throw std::runtime_error("start: scene is not committed");
             InteractiveJob job;
             job.scene = std::move(s);
             job.settings = parse_settings(settings);
             job.camera = parse_camera(camera);
             if (job.camera.width <= 0 || job.camera.height <= 0) throw std::invalid_argument("start: empty view");
             job.preview_pixel_size = std::max(1, preview_pixel_size);
             job.max_samples = max_samples;
             job.aux = aux;
             nb::gil_scoped_release nogil;
             return ir.start(std::move(job));
           },
           "scene"_a, "settings"_a, "camera"_a, "preview_pixel_size"_a = 4, "max_samples"_a = 0, "aux"_a = false,
           "Start a progressive job (stopping the current one); aux: publish albedo and normal for the "
           "denoiser with every full-resolution image. Returns the job id.")
      .def("stop", [](InteractiveRenderer& ir) { nb::gil_scoped_release nogil; ir.stop(); })
      .def("set_paused", &InteractiveRenderer::set_paused)
      .def_prop_ro("paused", &InteractiveRenderer::paused)
      .def("frame", [](const InteractiveRenderer& ir, uint64_t since) -> nb::object {
        InteractiveFrame f;
        {
          nb::gil_scoped_release nogil;
          if (!ir.frame(since, &f)) return nb::none();
        }
        nb::dict d;
        d["width"] = f.width; d["height"] = f.height; d["samples"] = f.samples; d["preview"] = f.preview;
        d["version"] = f.version; d["job"] = f.job;
        d["pixels"] = make_array<float>({size_t(f.height), size_t(f.width), 4}, f.rgba);
        const std::vector<size_t> s3{size_t(f.height), size_t(f.width), 3};
        d["albedo"] = f.albedo.empty() ? nb::none() : nb::object(nb::cast(make_array<float>(s3, f.albedo)));
        d["normal"] = f.normal.empty() ? nb::none() : nb::object(nb::cast(make_array<float>(s3, f.normal)));
        return d;
      }, "since"_a = 0)
      .def("status", [](const InteractiveRenderer& ir) {
        auto st = ir.status();
        nb::dict d;
        d["job"] = st.job; d["version"] = st.version; d["samples"] = st.samples; d["running"] = st.running;
        d["idle"] = st.idle; d["job_seconds"] = st.job_seconds; d["first_frame_seconds"] = st.first_frame_seconds;
        d["samples_per_second"] = st.samples_per_second; d["error"] = st.error;
        d["guide_cache_hits"] = st.guide_cache_hits; d["guide_cache_builds"] = st.guide_cache_builds;
        return d;
      });

  // Test hook: a worker of parallel_for throws at item `fail_at`; the caller must get the error.
  m.def("_last_decode_peak_bytes", &last_decode_peak_bytes,
        "Test hook: the most bytes stb_image held at once during the last load_images call.");
  m.def("_parallel_for_raises", [](int threads, int fail_at) {
    nb::gil_scoped_release nogil;
    std::atomic<int> ran{0};
    parallel_for(threads, 1000, [&](size_t i) {
      if (int(i) == fail_at) throw std::runtime_error("worker failed at item " + std::to_string(i));
      ++ran;
    });
    return ran.load();
  });

  m.def("box_solid_angle", [](std::array<float, 3> lo, std::array<float, 3> hi, std::array<float, 3> x) {
    Box b{Vec3(lo[0], lo[1], lo[2]), Vec3(hi[0], hi[1], hi[2])};
    BoxFaces f = box_faces(b, Vec3(x[0], x[1], x[2]));
    return std::make_pair(f.omega, f.count);
  });
  m.def("box_sample", [](std::array<float, 3> lo, std::array<float, 3> hi, std::array<float, 3> xv, Rows<3> u) {
    Box b{Vec3(lo[0], lo[1], lo[2]), Vec3(hi[0], hi[1], hi[2])};
    Vec3 x(xv[0], xv[1], xv[2]);
    BoxFaces f = box_faces(b, x);
    size_t n = u.shape(0);
    std::vector<float> wi(3 * n);
    std::vector<int32_t> ok(n);
    for (size_t i = 0; i < n; ++i) {
      const float* uu = u.data() + 3 * i;
      Vec3 w;
      if (!sample_box_direction(f, x, uu[0], Vec2{uu[1], uu[2]}, &w)) continue;
      ok[i] = 1;
      for (int k = 0; k < 3; ++k) wi[3 * i + k] = w[k];
    }
    nb::dict d;
    d["wi"] = make_array<float>({n, 3}, wi);
    d["ok"] = make_array<int32_t>({n}, ok);
    d["omega"] = f.omega;
    return d;
  });
  m.def("box_pdf", [](std::array<float, 3> lo, std::array<float, 3> hi, std::array<float, 3> xv, Rows<3> wi) {
    Box b{Vec3(lo[0], lo[1], lo[2]), Vec3(hi[0], hi[1], hi[2])};
    Vec3 x(xv[0], xv[1], xv[2]);
    BoxFaces f = box_faces(b, x);
    size_t n = wi.shape(0);
    std::vector<float> out(n, 0.0f);
    for (size_t i = 0; i < n; ++i) {
      Vec3 w(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
      if (f.count > 0 && ray_hits_box(b, x, w)) out[i] = 1 / f.omega;
    }
    return make_array<float>({n}, out);
  });
  m.def("mis_weight", [](float a, float b, bool balance) { return mis_weight(a, b, balance); });
  m.def("default_settings", [] {
    nb::dict out;
    parse_settings(nb::dict(), &out);
    return out;
  }, "The render settings dict's keys with the defaults the core uses for absent keys (the add-on's "
     "property defaults are tested against these).");
  // Test hook: the first `dims` numbers of samples 0..n-1 of a pixel, as a path draws them.
  m.def("path_samples", [](uint64_t seed, uint64_t pixel, uint32_t n, uint32_t dims, std::string pattern) {
    if (pattern != "SOBOL_BURLEY" && pattern != "RANDOM")
      throw std::invalid_argument("pattern must be 'SOBOL_BURLEY' or 'RANDOM'");
    std::vector<float> out(size_t(n) * dims);
    for (uint32_t i = 0; i < n; ++i) {
      Rng r = pattern == "RANDOM" ? Rng(seed, pixel, i) : Rng::sobol(seed, pixel, i);
      for (uint32_t d = 0; d < dims; ++d) out[size_t(i) * dims + d] = r.uniform();
    }
    return make_array<float>({size_t(n), size_t(dims)}, out);
  }, "seed"_a, "pixel"_a, "n"_a, "dims"_a, "pattern"_a = "SOBOL_BURLEY");

  // Sampler test hooks (local frame, z = normal).
  m.def("bsdf_sample", [](nb::dict side, std::array<float, 3> wo_v, Rows<3> u) {
    Vec3 wo = normalize(Vec3(wo_v[0], wo_v[1], wo_v[2]));
    Bsdf b = test_bsdf(side, wo);
    size_t n = u.shape(0);
    std::vector<float> wi(3 * n), weight(3 * n), pdf(n);
    std::vector<int32_t> flags(n), ok(n);
    for (size_t i = 0; i < n; ++i) {
      const float* uu = u.data() + 3 * i;
      BsdfSample bs;
      if (!b.sample(wo, uu[0], Vec2{uu[1], uu[2]}, &bs)) continue;
      ok[i] = 1;
      for (int k = 0; k < 3; ++k) { wi[3 * i + k] = bs.wi[k]; weight[3 * i + k] = bs.weight[k]; }
      pdf[i] = bs.pdf;
      flags[i] = int32_t(bs.flags);
    }
    nb::dict d;
    d["wi"] = make_array<float>({n, 3}, wi); d["weight"] = make_array<float>({n, 3}, weight);
    d["pdf"] = make_array<float>({n}, pdf); d["flags"] = make_array<int32_t>({n}, flags);
    d["ok"] = make_array<int32_t>({n}, ok);
    return d;
  });
  m.def("bsdf_eval", [](nb::dict side, std::array<float, 3> wo_v, Rows<3> wi) {
    Vec3 wo = normalize(Vec3(wo_v[0], wo_v[1], wo_v[2]));
    Bsdf b = test_bsdf(side, wo);
    size_t n = wi.shape(0);
    std::vector<float> f(3 * n), pdf(n);
    for (size_t i = 0; i < n; ++i) {
      Vec3 w(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
      float p;
      Color c = b.eval(wo, w, &p);
      for (int k = 0; k < 3; ++k) f[3 * i + k] = c[k];
      pdf[i] = p;
    }
    nb::dict d;
    d["f"] = make_array<float>({n, 3}, f);
    d["pdf"] = make_array<float>({n}, pdf);
    return d;
  });
}
