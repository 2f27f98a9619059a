#include "shader_graph.h"

#include <alloca.h>

#include "procedural.h"

#include <stdexcept>
#include <string>

namespace vxpg {
namespace {

inline float safe_div(float a, float b) { return b != 0 ? a / b : 0; }
inline float fractf(float a) { return a - std::floor(a); }
inline float wrapf(float v, float mx, float mn) {
  float r = mx - mn;
  return r != 0 ? v - r * std::floor((v - mn) / r) : mn;
}
inline float sign_of(float a) { return a > 0 ? 1.0f : (a < 0 ? -1.0f : 0.0f); }
inline float smoothmin(float a, float b, float c) {
  if (c != 0) {
    float h = std::max(c - std::fabs(a - b), 0.0f) / c;
    return std::min(a, b) - h * h * h * c * (1.0f / 6.0f);
  }
  return std::min(a, b);
}

float math_op(int op, float a, float b, float c) {
  switch (op) {
    case M_ADD: return a + b;
    case M_SUBTRACT: return a - b;
    case M_MULTIPLY: return a * b;
    case M_DIVIDE: return safe_div(a, b);
    case M_MULTIPLY_ADD: return a * b + c;
    case M_POWER: return (a < 0 && b != std::floor(b)) ? 0 : std::pow(a, b);
    case M_LOGARITHM: return (a <= 0 || b <= 0) ? 0 : safe_div(std::log(a), std::log(b));
    case M_SQRT: return safe_sqrt(a);
    case M_INVERSE_SQRT: return a > 0 ? 1 / std::sqrt(a) : 0;
    case M_ABSOLUTE: return std::fabs(a);
    case M_EXPONENT: return std::exp(a);
    case M_MINIMUM: return std::min(a, b);
    case M_MAXIMUM: return std::max(a, b);
    case M_LESS_THAN: return a < b ? 1.0f : 0.0f;
    case M_GREATER_THAN: return a > b ? 1.0f : 0.0f;
    case M_SIGN: return sign_of(a);
    case M_COMPARE: return std::fabs(a - b) <= std::max(c, 1e-5f) ? 1.0f : 0.0f;
    case M_SMOOTH_MIN: return smoothmin(a, b, c);
    case M_SMOOTH_MAX: return -smoothmin(-a, -b, c);
    case M_ROUND: return std::floor(a + 0.5f);
    case M_FLOOR: return std::floor(a);
    case M_CEIL: return std::ceil(a);
    case M_TRUNC: return a >= 0 ? std::floor(a) : std::ceil(a);
    case M_FRACT: return fractf(a);
    case M_MODULO: return b != 0 ? std::fmod(a, b) : 0;
    case M_FLOORED_MODULO: return b != 0 ? a - std::floor(a / b) * b : 0;
    case M_WRAP: return wrapf(a, b, c);
    case M_SNAP: return std::floor(safe_div(a, b)) * b;
    case M_PINGPONG: return b != 0 ? std::fabs(fractf((a - b) / (b * 2)) * b * 2 - b) : 0;
    case M_SINE: return std::sin(a);
    case M_COSINE: return std::cos(a);
    case M_TANGENT: return std::tan(a);
    case M_ARCSINE: return std::asin(clampf(a, -1, 1));
    case M_ARCCOSINE: return std::acos(clampf(a, -1, 1));
    case M_ARCTANGENT: return std::atan(a);
    case M_ARCTAN2: return std::atan2(a, b);
    case M_SINH: return std::sinh(a);
    case M_COSH: return std::cosh(a);
    case M_TANH: return std::tanh(a);
    case M_RADIANS: return a * (kPi / 180);
    case M_DEGREES: return a * (180 / kPi);
  }
  return 0;
}

Vec3 per_comp(const Vec3& a, const Vec3& b, float (*f)(float, float)) {
  return {f(a.x, b.x), f(a.y, b.y), f(a.z, b.z)};
}

Rgba vec_math(int op, const Vec3& a, const Vec3& b, const Vec3& c, float s) {
  auto vec = [](const Vec3& v) { return Rgba{v, 1}; };
  auto flt = [](float f) { return Rgba{Vec3(f), 1}; };
  switch (op) {
    case V_ADD: return vec(a + b);
    case V_SUBTRACT: return vec(a - b);
    case V_MULTIPLY: return vec(a * b);
    case V_DIVIDE: return vec(per_comp(a, b, [](float x, float y) { return safe_div(x, y); }));
    case V_MULTIPLY_ADD: return vec(a * b + c);
    case V_CROSS_PRODUCT: return vec(cross(a, b));
    case V_PROJECT: {
      float bb = dot(b, b);
      return vec(bb != 0 ? b * (dot(a, b) / bb) : Vec3(0));
    }
    case V_REFLECT: {
      Vec3 n = dot(b, b) > 0 ? normalize(b) : Vec3(0);
      return vec(a - n * (2 * dot(a, n)));
    }
    case V_REFRACT: {  // refract(I = a, N = normalize(b), eta = s), GLSL convention
      Vec3 n = dot(b, b) > 0 ? normalize(b) : Vec3(0);
      float k = 1 - s * s * (1 - dot(n, a) * dot(n, a));
      return vec(k < 0 ? Vec3(0) : a * s - n * (s * dot(n, a) + std::sqrt(k)));
    }
    case V_FACEFORWARD: return vec(dot(c, b) < 0 ? a : -a);
    case V_DOT_PRODUCT: return flt(dot(a, b));
    case V_DISTANCE: return flt(length(a - b));
    case V_LENGTH: return flt(length(a));
    case V_SCALE: return vec(a * s);
    case V_NORMALIZE: return vec(dot(a, a) > 0 ? normalize(a) : Vec3(0));
    case V_SNAP: return vec(per_comp(a, b, [](float x, float y) { return std::floor(safe_div(x, y)) * y; }));
    case V_FLOOR: return vec({std::floor(a.x), std::floor(a.y), std::floor(a.z)});
    case V_CEIL: return vec({std::ceil(a.x), std::ceil(a.y), std::ceil(a.z)});
    case V_MODULO: return vec(per_comp(a, b, [](float x, float y) { return y != 0 ? std::fmod(x, y) : 0.0f; }));
    case V_WRAP: return vec({wrapf(a.x, b.x, c.x), wrapf(a.y, b.y, c.y), wrapf(a.z, b.z, c.z)});
    case V_FRACTION: return vec({fractf(a.x), fractf(a.y), fractf(a.z)});
    case V_ABSOLUTE: return vec({std::fabs(a.x), std::fabs(a.y), std::fabs(a.z)});
    case V_MINIMUM: return vec(vmin(a, b));
    case V_MAXIMUM: return vec(vmax(a, b));
    case V_SINE: return vec({std::sin(a.x), std::sin(a.y), std::sin(a.z)});
    case V_COSINE: return vec({std::cos(a.x), std::cos(a.y), std::cos(a.z)});
    case V_TANGENT: return vec({std::tan(a.x), std::tan(a.y), std::tan(a.z)});
    case V_POWER:
      return vec(
          per_comp(a, b, [](float x, float y) { return (x < 0 && y != std::floor(y)) ? 0.0f : std::pow(x, y); }));
    case V_SIGN: return vec({sign_of(a.x), sign_of(a.y), sign_of(a.z)});
  }
  return vec(Vec3(0));
}

// Blender's RGB <-> HSV (hue in [0, 1)).
Vec3 rgb_to_hsv(const Vec3& rgb) {
  float cmax = max_comp(rgb), cmin = min_comp(rgb), cdelta = cmax - cmin;
  float v = cmax, s = cmax != 0 ? cdelta / cmax : 0, h = 0;
  if (s != 0) {
    Vec3 c = (Vec3(cmax) - rgb) / cdelta;
    if (rgb.x == cmax) h = c.z - c.y;
    else if (rgb.y == cmax) h = 2 + c.x - c.z;
    else h = 4 + c.y - c.x;
    h /= 6;
    if (h < 0) h += 1;
  }
  return {h, s, v};
}

Vec3 hsv_to_rgb(const Vec3& hsv) {
  float h = hsv.x, s = hsv.y, v = hsv.z;
  if (s == 0) return Vec3(v);
  if (h == 1) h = 0;
  h *= 6;
  float i = std::floor(h), f = h - i;
  float p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  switch (int(i)) {
    case 0: return {v, t, p};
    case 1: return {q, v, p};
    case 2: return {p, v, t};
    case 3: return {p, q, v};
    case 4: return {t, p, v};
    default: return {v, p, q};
  }
}

Vec3 rgb_to_hsl(const Vec3& rgb) {
  float cmax = max_comp(rgb), cmin = min_comp(rgb), l = std::min(1.0f, (cmax + cmin) / 2), h = 0, s = 0;
  if (cmax != cmin) {
    float d = cmax - cmin;
    s = l > 0.5f ? d / (2 - cmax - cmin) : d / (cmax + cmin);
    if (cmax == rgb.x) h = (rgb.y - rgb.z) / d + (rgb.y < rgb.z ? 6 : 0);
    else if (cmax == rgb.y) h = (rgb.z - rgb.x) / d + 2;
    else h = (rgb.x - rgb.y) / d + 4;
  }
  return {h / 6, s, l};
}

Vec3 hsl_to_rgb(const Vec3& hsl) {
  float nr = std::fabs(hsl.x * 6 - 3) - 1, ng = 2 - std::fabs(hsl.x * 6 - 2), nb = 2 - std::fabs(hsl.x * 6 - 4);
  Vec3 n(clampf(nr, 0, 1), clampf(ng, 0, 1), clampf(nb, 0, 1));
  float chroma = (1 - std::fabs(2 * hsl.z - 1)) * hsl.y;
  return (n - Vec3(0.5f)) * chroma + Vec3(hsl.z);
}

Vec3 blend(int mode, float t, Vec3 c1, const Vec3& c2) {
  float tm = 1 - t;
  auto lerp = [&](const Vec3& a, const Vec3& b) { return a * tm + b * t; };
  switch (mode) {
    case B_MIX: return lerp(c1, c2);
    case B_ADD: return c1 + c2 * t;
    case B_MULTIPLY: return c1 * (Vec3(tm) + c2 * t);
    case B_SCREEN: return Vec3(1) - (Vec3(tm) + (Vec3(1) - c2) * t) * (Vec3(1) - c1);
    case B_OVERLAY:
      for (int k = 0; k < 3; ++k)
        c1[k] = c1[k] < 0.5f ? c1[k] * (tm + 2 * t * c2[k]) : 1 - (tm + 2 * t * (1 - c2[k])) * (1 - c1[k]);
      return c1;
    case B_SUBTRACT: return c1 - c2 * t;
    case B_DIVIDE:
      for (int k = 0; k < 3; ++k)
        if (c2[k] != 0) c1[k] = tm * c1[k] + t * c1[k] / c2[k];
      return c1;
    case B_DIFFERENCE: return lerp(c1, Vec3(std::fabs(c1.x - c2.x), std::fabs(c1.y - c2.y), std::fabs(c1.z - c2.z)));
    case B_EXCLUSION: return vmax(lerp(c1, c1 + c2 - c1 * c2 * 2), Vec3(0));
    case B_DARKEN: return lerp(c1, vmin(c1, c2));
    case B_LIGHTEN: return lerp(c1, vmax(c1, c2));
    case B_DODGE:
      for (int k = 0; k < 3; ++k)
        if (c1[k] != 0) {
          float tmp = 1 - t * c2[k];
          c1[k] = tmp <= 0 ? 1 : std::min(1.0f, c1[k] / tmp);
        }
      return c1;
    case B_BURN:
      for (int k = 0; k < 3; ++k) {
        float tmp = tm + t * c2[k];
        c1[k] = tmp <= 0 ? 0 : clampf(1 - (1 - c1[k]) / tmp, 0, 1);
      }
      return c1;
    case B_HUE: {
      Vec3 h2 = rgb_to_hsv(c2);
      if (h2.y == 0) return c1;
      Vec3 h = rgb_to_hsv(c1);
      h.x = h2.x;
      return lerp(c1, hsv_to_rgb(h));
    }
    case B_SATURATION: {
      Vec3 h = rgb_to_hsv(c1);
      if (h.y == 0) return c1;
      Vec3 h2 = rgb_to_hsv(c2);
      h.y = tm * h.y + t * h2.y;
      return hsv_to_rgb(h);
    }
    case B_VALUE: {
      Vec3 h = rgb_to_hsv(c1), h2 = rgb_to_hsv(c2);
      h.z = tm * h.z + t * h2.z;
      return hsv_to_rgb(h);
    }
    case B_COLOR: {
      Vec3 h2 = rgb_to_hsv(c2);
      if (h2.y == 0) return c1;
      Vec3 h = rgb_to_hsv(c1);
      h.x = h2.x;
      h.y = h2.y;
      return lerp(c1, hsv_to_rgb(h));
    }
    case B_SOFT_LIGHT: {
      Vec3 scr = Vec3(1) - (Vec3(1) - c2) * (Vec3(1) - c1);
      return c1 * tm + ((Vec3(1) - c1) * c2 * c1 + c1 * scr) * t;
    }
    case B_LINEAR_LIGHT: return c1 + (c2 * 2 - Vec3(1)) * t;
  }
  return c1;
}

float fresnel_dielectric_cos(float cosi, float eta) {
  float c = std::fabs(cosi), g = eta * eta - 1 + c * c;
  if (g > 0) {
    g = std::sqrt(g);
    float A = (g - c) / (g + c), B = (c * (g + c) - 1) / (c * (g - c) + 1);
    return 0.5f * A * A * (1 + B * B);
  }
  return 1;
}

// Blender's Mapping node: Euler XYZ rotation R = Rz Ry Rx.
Vec3 euler_rotate(const Vec3& r, const Vec3& v, bool inverse) {
  float cx = std::cos(r.x), sx = std::sin(r.x), cy = std::cos(r.y), sy = std::sin(r.y), cz = std::cos(r.z),
        sz = std::sin(r.z);
  // Rows of R = Rz * Ry * Rx.
  Vec3 r0(cy * cz, sy * sx * cz - cx * sz, sy * cx * cz + sx * sz);
  Vec3 r1(cy * sz, sy * sx * sz + cx * cz, sy * cx * sz - sx * cz);
  Vec3 r2(-sy, cy * sx, cy * cx);
  if (!inverse) return {dot(r0, v), dot(r1, v), dot(r2, v)};
  return r0 * v.x + r1 * v.y + r2 * v.z;  // R^T v
}

Vec3 mapping(int type, const Vec3& v, const float* p) {
  Vec3 loc(p[0], p[1], p[2]), rot(p[3], p[4], p[5]), scale(p[6], p[7], p[8]);
  switch (type) {
    case 0: return euler_rotate(rot, v * scale, false) + loc;  // POINT
    case 1:
      return per_comp(euler_rotate(rot, v - loc, true), scale,
                      [](float a, float b) { return safe_div(a, b); });  // TEXTURE
    case 2: return euler_rotate(rot, v * scale, false);                  // VECTOR
    default: {                                                           // NORMAL
      Vec3 n = euler_rotate(rot, per_comp(v, scale, [](float a, float b) { return safe_div(a, b); }), false);
      return dot(n, n) > 0 ? normalize(n) : Vec3(0);
    }
  }
}

float gradient(int type, const Vec3& p) {
  float x = p.x, y = p.y, z = p.z, r;
  switch (type) {
    case G_LINEAR: return x;
    case G_QUADRATIC: r = std::max(x, 0.0f); return r * r;
    case G_EASING: {
      r = clampf(x, 0, 1);
      float t = r * r;
      return 3 * t - 2 * t * r;
    }
    case G_DIAGONAL: return (x + y) * 0.5f;
    case G_RADIAL: return std::atan2(y, x) / (2 * kPi) + 0.5f;
    case G_QUADRATIC_SPHERE: r = std::max(0.999999f - std::sqrt(x * x + y * y + z * z), 0.0f); return r * r;
    default: return std::max(0.999999f - std::sqrt(x * x + y * y + z * z), 0.0f);  // SPHERICAL
  }
}

float lut_fetch(const std::vector<float>& lut, int stride, int channel, float x, float lo, float hi) {
  int n = int(lut.size()) / stride;
  float t = (x - lo) / (hi - lo) * (n - 1);
  if (!std::isfinite(t)) t = 0;
  t = clampf(t, 0, float(n - 1));
  int i = std::min(n - 2, int(t));
  float f = t - i;
  return lut[i * stride + channel] * (1 - f) + lut[(i + 1) * stride + channel] * f;
}

}  // namespace

void ShaderGraph::validate(size_t num_images) const {
  if (nodes.size() > size_t(kMaxNodes)) throw std::invalid_argument("shader graph has too many nodes");
  for (size_t i = 0; i < nodes.size(); ++i) {
    const GraphNode& n = nodes[i];
    if (n.op >= GOp::Count) throw std::invalid_argument("shader graph: unknown op");
    std::string bad_mode = check_mode(n.op, n.mode);
    if (!bad_mode.empty()) throw std::invalid_argument("shader graph: " + bad_mode);
    for (int k : n.in)
      if (k >= int(i))
        throw std::invalid_argument("shader graph: input of node " + std::to_string(i) + " is not earlier");
    if (n.op == GOp::Image && (n.tex < 0 || size_t(n.tex) >= num_images))
      throw std::invalid_argument("shader graph: invalid image id");
    if (n.op == GOp::Lut && (n.tex < 0 || size_t(n.tex) >= luts.size() || luts[n.tex].size() < 8))
      throw std::invalid_argument("shader graph: invalid LUT");
  }
}

// The height node `hi` at a shifted point: only the nodes it depends on are evaluated again, and
// a Bump among them keeps its unshifted normal, so that k stacked Bumps cost O(k * nodes) (the
// recursive re-evaluation they replace cost 3^k). Ignoring how a nested bumped normal changes over
// the finite-difference step (1e-4) is a second-order effect on the height.
float ShaderGraph::eval_shifted(size_t hi, const ShadeContext& ctx,
                                const std::vector<std::unique_ptr<ImageTexture>>& images, const Rgba* centre) const {
  auto* need = static_cast<bool*>(alloca(hi + 1));
  std::fill(need, need + hi + 1, false);
  need[hi] = true;
  for (size_t j = hi + 1; j-- > 0;)
    if (need[j] && nodes[j].op != GOp::Bump)
      for (int k : nodes[j].in)
        if (k >= 0) need[k] = true;
  Rgba* tmp = static_cast<Rgba*>(alloca((hi + 1) * sizeof(Rgba)));  // only needed entries are read
  for (size_t j = 0; j <= hi; ++j)
    if (need[j]) tmp[j] = nodes[j].op == GOp::Bump ? centre[j] : eval_node(j, ctx, images, tmp);
  return tmp[hi].rgb.x;
}

void ShaderGraph::eval_upto(const ShadeContext& ctx, const std::vector<std::unique_ptr<ImageTexture>>& images,
                            Rgba* out, size_t end) const {
  for (size_t i = 0; i < end; ++i) out[i] = eval_node(i, ctx, images, out);
}

Rgba ShaderGraph::eval_node(size_t i, const ShadeContext& ctx, const std::vector<std::unique_ptr<ImageTexture>>& images,
                            const Rgba* out) const {
  static const Rgba zero{Vec3(0), 1};
  const GraphNode& n = nodes[i];
  auto in = [&](int k) -> const Rgba& { return n.in[k] >= 0 ? out[n.in[k]] : zero; };
  auto f = [&](int k) { return in(k).rgb.x; };
  auto v = [&](int k) { return in(k).rgb; };
  Rgba r{Vec3(0), 1};
  switch (n.op) {
    case GOp::Const: r = {Vec3(n.p[0], n.p[1], n.p[2]), n.p[3]}; break;
    case GOp::UV: r.rgb = ctx.uv(mode::kUvLayer.of(n.mode)); break;
    case GOp::Generated: r.rgb = ctx.gen; break;
    case GOp::Object: r.rgb = ctx.Pobj; break;
    case GOp::Position: r.rgb = ctx.P; break;
    case GOp::Normal: r.rgb = ctx.N; break;
    case GOp::TrueNormal: r.rgb = ctx.Ng; break;
    case GOp::Incoming: r.rgb = ctx.I; break;
    case GOp::ObjNormal: r.rgb = ctx.Nobj; break;
    case GOp::Backfacing: r.rgb = Vec3(ctx.backfacing ? 1.0f : 0.0f); break;
    case GOp::Gray: r.rgb = Vec3(luminance(v(0))); break;
    case GOp::Average: r.rgb = Vec3((v(0).x + v(0).y + v(0).z) * (1.0f / 3)); break;
    case GOp::Alpha: r.rgb = Vec3(in(0).a); break;
    case GOp::Channel: r.rgb = Vec3(v(0)[std::min(2, mode::kChannel.of(n.mode))]); break;
    case GOp::Combine: r.rgb = Vec3(f(0), f(1), f(2)); break;
    case GOp::Image: {
      Vec3 uv = v(0);
      // Cycles' order for 8-bit images: associated colour (p[1]: straight texels associated per
      // texel), divided by alpha only when the Alpha output is used (p[0]), then decoded to
      // linear. Float images: premultiplied data (p[2]) is divided.
      const ImageTexture& im = *images[n.tex];
      bool associate = !im.is_float && n.p[1] != 0;
      bool unassociate = im.is_float ? n.p[2] != 0 : n.p[0] != 0;
      r = im.lookup_raw(uv.x, uv.y, TexInterp(mode::kImageInterp.of(n.mode)),
                        TexExtend(mode::kImageExtension.of(n.mode)), associate);
      if (unassociate && r.a > 0 && r.a != 1) r.rgb = r.rgb / r.a;
      r.rgb = im.decode(r.rgb);
      break;
    }
    case GOp::Mapping: r.rgb = mapping(mode::kMapping.of(n.mode), v(0), n.p); break;
    case GOp::Math: {
      float m = math_op(mode::kMath.of(n.mode), f(0), f(1), f(2));
      if (n.p[0] != 0) m = clampf(m, 0, 1);
      r.rgb = Vec3(m);
      break;
    }
    case GOp::VecMath: r = vec_math(mode::kVecMath.of(n.mode), v(0), v(1), v(2), f(3)); break;
    case GOp::Mix: {
      Vec3 t = v(0);
      if (n.p[1] != 0) t = vmin(vmax(t, Vec3(0)), Vec3(1));
      Vec3 c;
      if (mode::kBlend.of(n.mode) == B_MIX)
        c = v(1) * (Vec3(1) - t) + v(2) * t;  // per component: non-uniform vector mix
      else c = blend(mode::kBlend.of(n.mode), t.x, v(1), v(2));
      if (n.p[0] != 0) c = vmin(vmax(c, Vec3(0)), Vec3(1));
      r.rgb = c;
      break;
    }
    case GOp::Invert: r.rgb = v(1) * (1 - f(0)) + (Vec3(1) - v(1)) * f(0); break;
    case GOp::HSV: {
      Vec3 c = v(4), h = rgb_to_hsv(c);
      h.x = fractf(h.x + f(0) + 0.5f);
      h.y = clampf(h.y * f(1), 0, 1);
      h.z *= f(2);
      Vec3 o = hsv_to_rgb(h);
      r.rgb = vmax(o * f(3) + c * (1 - f(3)), Vec3(0));
      break;
    }
    case GOp::Gamma: {
      Vec3 c = v(0);
      for (int k = 0; k < 3; ++k)
        if (c[k] > 0) c[k] = std::pow(c[k], f(1));
      r.rgb = c;
      break;
    }
    case GOp::BrightContrast: {
      float a = 1 + f(2), b = f(1) - f(2) * 0.5f;
      r.rgb = vmax(v(0) * a + Vec3(b), Vec3(0));
      break;
    }
    case GOp::Lut: {
      const std::vector<float>& lut = luts[n.tex];
      if (mode::kLut.of(n.mode) == 0) {  // ColorRamp: float in [0, 1] -> RGBA
        float x = f(0);
        r.rgb = Vec3(lut_fetch(lut, 4, 0, x, 0, 1), lut_fetch(lut, 4, 1, x, 0, 1), lut_fetch(lut, 4, 2, x, 0, 1));
        r.a = lut_fetch(lut, 4, 3, x, 0, 1);
      } else {  // RGB / vector curves: per channel over [p0, p1], mixed by Fac
        Vec3 c = v(1), o;
        for (int k = 0; k < 3; ++k) o[k] = lut_fetch(lut, 3, k, c[k], n.p[0], n.p[1]);
        r.rgb = c * (1 - f(0)) + o * f(0);
      }
      break;
    }
    case GOp::ColorConvert: {
      Vec3 c = v(0);
      const int conv = mode::kColorConvert.of(n.mode);  // RGB_TO_HSV, HSV_TO_RGB, RGB_TO_HSL, HSL_TO_RGB
      r.rgb = conv == 0 ? rgb_to_hsv(c) : conv == 1 ? hsv_to_rgb(c) : conv == 2 ? rgb_to_hsl(c) : hsl_to_rgb(c);
      break;
    }
    case GOp::Fresnel: {
      Vec3 N = n.in[1] >= 0 ? normalize(v(1)) : ctx.N;
      float eta = std::max(f(0), 1e-5f);
      eta = ctx.backfacing ? 1 / eta : eta;
      r.rgb = Vec3(fresnel_dielectric_cos(dot(ctx.I, N), eta));
      break;
    }
    case GOp::LayerWeight: {
      Vec3 N = n.in[1] >= 0 ? normalize(v(1)) : ctx.N;
      float b = f(0), res;
      if (mode::kLayerWeight.of(n.mode) == 0) {  // FRESNEL
        float eta = std::max(1 - b, 1e-5f);
        eta = ctx.backfacing ? eta : 1 / eta;
        res = fresnel_dielectric_cos(dot(ctx.I, N), eta);
      } else {
        res = std::fabs(dot(ctx.I, N));
        if (b != 0.5f) {
          b = clampf(b, 0, 1 - 1e-5f);
          b = b < 0.5f ? 2 * b : 0.5f / (1 - b);
          res = std::pow(res, b);
        }
        res = 1 - res;
      }
      r.rgb = Vec3(res);
      break;
    }
    case GOp::Checker: {
      Vec3 p = v(0) * f(3);
      int xi = std::abs(floor_int((p.x + 0.000001f) * 0.999999f));
      int yi = std::abs(floor_int((p.y + 0.000001f) * 0.999999f));
      int zi = std::abs(floor_int((p.z + 0.000001f) * 0.999999f));
      bool first = ((xi % 2 == yi % 2) == bool(zi % 2));
      r.rgb = first ? v(1) : v(2);
      r.a = first ? 1.0f : 0.0f;  // the Fac output
      break;
    }
    case GOp::Gradient: r.rgb = Vec3(clampf(gradient(mode::kGradient.of(n.mode), v(0)), 0, 1)); break;
    case GOp::NormalMap: {
      Vec3 c = v(1) * 2 - Vec3(1), N;
      const int space = mode::kNormalMap.of(n.mode);
      if (space == 0) {  // tangent space (MikkTSpace tangent of UV layer p[0])
        Vec3 T;
        float sign;
        if (!ctx.tangent(floor_int(n.p[0]), &T, &sign)) {
          r.rgb = ctx.N;
          break;
        }
        Vec3 nrm = ctx.N;
        Vec3 B = cross(nrm, T) * sign;
        N = c.x * T + c.y * B + c.z * nrm;
      } else if (space == 1) {  // object space
        N = ctx.object_normal_to_world(c);
      } else {
        N = c;
      }
      N = dot(N, N) > 0 ? normalize(N) : ctx.N;
      float s = f(0);
      if (s != 1) {
        s = std::max(s, 0.0f);
        Vec3 m = ctx.N + (N - ctx.N) * s;
        N = dot(m, m) > 0 ? normalize(m) : ctx.N;
      }
      r.rgb = N;
      break;
    }
    case GOp::Clamp: {
      float x = f(0), a = f(1), b = f(2);
      r.rgb = Vec3(mode::kClamp.of(n.mode) == 1 && a > b ? clampf(x, b, a) : clampf(x, a, b));  // RANGE
      break;
    }
    case GOp::MapRange: {
      float x = f(0), fmin = f(1), fmax = f(2), tmin = f(3), tmax = f(4), t = 0;
      const int interp = mode::kMapRange.of(n.mode);
      if (fmax != fmin) {
        t = (x - fmin) / (fmax - fmin);
        if (interp == 1) t = n.p[1] > 0 ? std::floor(t * (n.p[1] + 1)) / n.p[1] : 0;  // STEPPED
        else if (interp == 2) {
          t = clampf(t, 0, 1);
          t = (3 - 2 * t) * t * t;
        } else if (interp == 3) {
          t = clampf(t, 0, 1);
          t = t * t * t * (t * (t * 6 - 15) + 10);
        }
      }
      float res = tmin + t * (tmax - tmin);
      if (n.p[0] != 0 && interp < 2) res = tmax > tmin ? clampf(res, tmin, tmax) : clampf(res, tmax, tmin);
      r.rgb = Vec3(res);
      break;
    }
    case GOp::Bump: {
      // Cycles' bump: perturb N by the surface gradient of the height, here from finite
      // differences along the tangent plane (no ray differentials: smooth heights match).
      Vec3 N = n.in[3] >= 0 && dot(v(3), v(3)) > 0 ? normalize(v(3)) : ctx.N;
      int hi = n.in[0];
      if (hi < 0) {
        r.rgb = N;
        break;
      }
      float hc = out[hi].rgb.x, eps = ctx.bump_eps;
      Frame fr(N);
      Vec3 dPdx = fr.s * eps, dPdy = fr.t * eps;
      ShadeContext cx, cy;
      ctx.shifted(dPdx, &cx);
      ctx.shifted(dPdy, &cy);
      float hx = eval_shifted(size_t(hi), cx, images, out), hy = eval_shifted(size_t(hi), cy, images, out);
      Vec3 Rx = cross(dPdy, N), Ry = cross(N, dPdx);
      float det = dot(dPdx, Rx);
      Vec3 surfgrad = Rx * (hx - hc) + Ry * (hy - hc);
      float dist = f(2) * (mode::kBumpInvert.of(n.mode) ? -1.0f : 1.0f), strength = std::max(f(1), 0.0f);
      Vec3 No = std::fabs(det) * N - surfgrad * (dist * (det < 0 ? -1.0f : 1.0f));
      No = dot(No, No) > 0 ? normalize(No) : N;
      No = No * strength + N * (1 - strength);
      r.rgb = dot(No, No) > 0 ? normalize(No) : N;
      break;
    }
    case GOp::NoiseTex: {
      // in: vector, (W, Scale, Detail), (Roughness, Lacunarity, Distortion), (Offset, Gain, -)
      proc::NoiseParams np;
      np.dims = mode::kNoiseDims.of(n.mode);
      np.type = mode::kNoiseType.of(n.mode);
      np.normalize = mode::kNoiseNormalize.of(n.mode);
      bool want_color = mode::kNoiseColor.of(n.mode);
      Vec3 a = v(1), b = v(2), c = v(3);
      np.scale = a.y, np.detail = a.z, np.roughness = b.x, np.lacunarity = b.y, np.distortion = b.z;
      np.offset = c.x, np.gain = c.y;
      Vec3 col;
      float fac = proc::noise_texture(np, v(0), a.x, want_color ? &col : nullptr);
      r.rgb = want_color ? col : Vec3(fac);
      r.a = fac;  // the Fac output
      break;
    }
    case GOp::WhiteNoise: {
      bool want_color = mode::kWhiteColor.of(n.mode);
      Vec3 col;
      float val = proc::white_noise(mode::kWhiteDims.of(n.mode), v(0), f(1), want_color ? &col : nullptr);
      r.rgb = want_color ? col : Vec3(val);
      r.a = val;  // the Value output
      break;
    }
    case GOp::Voronoi: {
      // in: vector, (W, Scale, Detail), (Roughness, Lacunarity, Smoothness), (Exponent, Randomness, -)
      proc::VoronoiParams vp;
      vp.dims = mode::kVoronoiDims.of(n.mode);
      vp.feature = mode::kVoronoiFeature.of(n.mode);
      vp.metric = mode::kVoronoiMetric.of(n.mode);
      vp.normalize = mode::kVoronoiNormalize.of(n.mode);
      vp.int_hash = !mode::kVoronoiLegacyHash.of(n.mode);
      Vec3 a = v(1), b = v(2), c = v(3);
      vp.scale = a.y, vp.detail = a.z, vp.roughness = b.x, vp.lacunarity = b.y, vp.smoothness = b.z;
      vp.exponent = c.x, vp.randomness = c.y;
      proc::VoronoiResult res = proc::voronoi_texture(vp, v(0), a.x);
      if (mode::kVoronoiPosition.of(n.mode)) {  // Position (rgb) and W (alpha)
        r.rgb = res.position;
        r.a = res.w;
      } else {  // Color (rgb) and Distance or Radius (alpha)
        r.rgb = res.color;
        r.a = vp.feature == proc::VF_N_SPHERE_RADIUS ? res.radius : res.distance;
      }
      break;
    }
    case GOp::Wave: {
      // in: vector, (Scale, Distortion, Detail), (Detail Scale, Detail Roughness, Phase Offset)
      proc::WaveParams wp;
      wp.type = mode::kWaveType.of(n.mode);
      wp.bands_dir = mode::kWaveBands.of(n.mode);
      wp.rings_dir = mode::kWaveRings.of(n.mode);
      wp.profile = mode::kWaveProfile.of(n.mode);
      Vec3 a = v(1), b = v(2);
      wp.scale = a.x, wp.distortion = a.y, wp.detail = a.z;
      wp.detail_scale = b.x, wp.detail_roughness = b.y, wp.phase = b.z;
      float w = proc::wave_texture(wp, v(0));
      r.rgb = Vec3(w);
      r.a = w;
      break;
    }
    case GOp::Tangent: {  // Tangent node: radial (axis p0) or a UV map's tangent (layer p0)
      Vec3 T;
      float sign;
      if (mode::kTangent.of(n.mode) == 1) {  // UV_MAP
        if (!ctx.tangent(floor_int(n.p[0]), &T, &sign)) T = Vec3(0);
      } else {
        T = ctx.radial_tangent(floor_int(n.p[0]));
        T = cross(ctx.N, cross(T, ctx.N));  // onto the tangent plane, like Blender
      }
      r.rgb = dot(T, T) > 0 ? normalize(T) : Vec3(0);
      break;
    }
    case GOp::Count: break;
  }
  return r;
}

}  // namespace vxpg
