#include "lights.h"

#include "spherical_rect.h"
#include "spherical_triangle.h"

namespace vxpg {
namespace {

struct SphereCone {  // the cone a sphere light subtends from p
  Vec3 axis;
  float dist_c, one_minus_cos;
  bool inside;
};

SphereCone sphere_cone(const Light& l, const Vec3& p) {
  Vec3 d = l.pos - p;
  float dc2 = dot(d, d);
  SphereCone c;
  c.dist_c = std::sqrt(dc2);
  c.axis = c.dist_c > 0 ? d / c.dist_c : Vec3(0, 0, 1);
  c.inside = dc2 <= l.radius * l.radius;
  float sin2 = c.inside ? 1 : l.radius * l.radius / dc2;
  c.one_minus_cos = sin2 / (1 + safe_sqrt(1 - sin2));  // 1 - sqrt(1 - sin2), stable for small cones
  return c;
}

// A rectangle light seen from p, for sampling by solid angle: false when p is behind it or the
// solid angle is too small or degenerate for the spherical parametrisation (then: by area).
bool rect_spherical(const Light& l, const Vec3& p, SphericalRect* sr) {
  const Vec3 d = p - l.pos;
  if (!(dot(d, l.n) > 0)) return false;
  // Farther than twice the light's diagonal the area pdf is nearly constant in solid angle too,
  // and much cheaper (no arc cosines): on the Cornell box sampling every point by solid angle
  // costs ~25 % more time for ~6 % less noise (bench/results/noise_per_sample.md).
  if (4 * (dot(l.axis_u, l.axis_u) + dot(l.axis_v, l.axis_v)) < 0.25f * dot(d, d)) return false;
  // Sheared by a non-uniform object scale: not a rectangle any more.
  const float uv = dot(l.axis_u, l.axis_v);
  if (uv * uv > 1e-8f * dot(l.axis_u, l.axis_u) * dot(l.axis_v, l.axis_v)) return false;
  return spherical_rect_init(p, l.pos - l.axis_u - l.axis_v, l.axis_u * 2.0f, l.axis_v * 2.0f, sr);
}

// Solid-angle sampling of an emissive triangle only from points almost in its plane (closer to
// it than a quarter of the longest edge), where area sampling's pdf r^2 / (|cos| A) varies most.
// Measured on cornell_panel (bench/results/noise_per_sample_triangles_*.md, docs/light-
// sampling.md): from every point within twice the longest edge it lowered relMSE per sample by
// 3.5 % but cost 9.5 % of the speed. The same test in light_sample and light_pdf; out of line
// (inlined, it slowed the area path by 5 %).
[[gnu::noinline]] bool tri_spherical(const Light& l, const Vec3& p, SphericalTriangle* st) {
  const Vec3 e2 = l.axis_v - l.axis_u;
  const float edge2 = std::max(dot(l.axis_u, l.axis_u), std::max(dot(l.axis_v, l.axis_v), dot(e2, e2)));
  const float h = dot(p - l.pos, l.n);  // distance to the triangle's plane
  if (edge2 < 16 * h * h) return false;
  return spherical_triangle_init(p, l.pos, l.pos + l.axis_u, l.pos + l.axis_v, st);
}

inline float smoothstepf(float e0, float e1, float x) {
  if (x <= e0) return 0;
  if (x >= e1) return 1;
  float t = (x - e0) / (e1 - e0);
  return t * t * (3 - 2 * t);
}

}  // namespace

float spot_attenuation(const Light& l, const Vec3& dir_from_light) {
  if (l.type != LightType::Spot) return 1;
  float c = dot(dir_from_light, l.n);
  if (l.spot_smooth <= 0) return c > l.spot_cos ? 1.0f : 0.0f;
  return smoothstepf(0, 1, (c - l.spot_cos) / l.spot_smooth);
}

bool sample_light(const Light& l, const Vec3& p, Vec2 u, LightSample* s) {
  switch (l.type) {
    case LightType::Point:
    case LightType::Spot: {
      Vec3 d = l.pos - p;
      float dist = length(d);
      if (!(dist > 0)) return false;
      if (l.radius <= 0) {
        s->wi = d / dist;
        s->dist = dist;
        s->Le = l.L * (spot_attenuation(l, -s->wi) / (dist * dist));
        s->pdf = 1;
        s->delta = true;
        return !is_black(s->Le);
      }
      SphereCone c = sphere_cone(l, p);
      if (c.inside) return false;
      float omc = u.x * c.one_minus_cos;
      float cos_t = 1 - omc, sin_t = safe_sqrt(omc * (2 - omc));
      float phi = 2 * kPi * u.y;
      Frame f(c.axis);
      s->wi = f.to_world(Vec3(sin_t * std::cos(phi), sin_t * std::sin(phi), cos_t));
      float disc = l.radius * l.radius - c.dist_c * c.dist_c * sin_t * sin_t;
      s->dist = c.dist_c * cos_t - safe_sqrt(disc);
      s->pdf = 1 / (2 * kPi * c.one_minus_cos);
      s->Le = l.L * spot_attenuation(l, -c.axis);
      s->delta = false;
      return !is_black(s->Le) && s->dist > 0;
    }
    case LightType::Sun: {
      s->delta = l.delta();
      s->dist = kInf;
      if (s->delta) {
        s->wi = l.n;
        s->pdf = 1;
      } else {
        s->wi = Frame(l.n).to_world(sample_uniform_cone(u, l.cos_spread));
        s->pdf = uniform_cone_pdf(l.cos_spread);
      }
      s->Le = l.L;
      return true;
    }
    case LightType::World:
      s->dist = kInf;
      s->delta = false;
      if (l.env) {
        if (!l.env->sample(u, &s->wi, &s->pdf)) return false;
        s->Le = l.L * l.env->eval(s->wi);
        return !is_black(s->Le);
      }
      s->wi = sample_uniform_sphere(u);
      s->pdf = kUniformSpherePdf;
      s->Le = l.L;
      return true;
    case LightType::Rect:
    case LightType::Ellipse:
    case LightType::Triangle: {
      if (!(l.area > 0)) return false;
      Vec3 q;
      SphericalRect sr;
      SphericalTriangle st;
      const bool by_angle = l.type == LightType::Rect ? rect_spherical(l, p, &sr)
                                                      : l.type == LightType::Triangle && tri_spherical(l, p, &st);
      if (by_angle && l.type == LightType::Rect) {
        float t = 0;
        Vec3 w = spherical_rect_sample(sr, u, &t);
        q = p + w * t;
      } else if (by_angle) {
        Vec3 w = spherical_triangle_sample(st, u);
        float wn = dot(w, l.n);
        if (!(std::fabs(wn) > 1e-7f)) return false;
        q = p + w * (dot(l.pos - p, l.n) / wn);
      } else if (l.type == LightType::Rect) q = l.pos + l.axis_u * (2 * u.x - 1) + l.axis_v * (2 * u.y - 1);
      else if (l.type == LightType::Ellipse) {
        Vec2 d = sample_uniform_disk_concentric(u);
        q = l.pos + l.axis_u * d.x + l.axis_v * d.y;
      } else {
        Vec2 b = sample_uniform_triangle(u);
        q = l.pos + l.axis_u * b.x + l.axis_v * b.y;
      }
      Vec3 d = q - p;
      float dist2 = dot(d, d);
      if (!(dist2 > 0)) return false;
      float dist = std::sqrt(dist2);
      Vec3 wi = d / dist;
      float cos_l = -dot(wi, l.n);
      Color Le;
      if (l.type == LightType::Triangle) {
        int side = cos_l > 0 ? 1 : 2;
        if (!(l.sides & side)) return false;
        Le = cos_l > 0 ? l.L : l.L_back;
      } else {
        if (cos_l <= 0) return false;
        Le = l.L;
      }
      float ac = std::fabs(cos_l);
      if (!(ac > 0)) return false;
      s->wi = wi;
      s->dist = dist;
      s->pdf = !by_angle ? dist2 / (ac * l.area) : l.type == LightType::Rect ? float(1 / sr.S) : 1 / st.area;
      s->Le = Le;
      s->delta = false;
      return !is_black(Le) && std::isfinite(s->pdf);
    }
  }
  return false;
}

float light_pdf(const Light& l, const Vec3& p, const Vec3& wi, float t) {
  switch (l.type) {
    case LightType::Point:
    case LightType::Spot: {
      if (l.radius <= 0) return 0;
      SphereCone c = sphere_cone(l, p);
      return c.inside ? 0 : 1 / (2 * kPi * c.one_minus_cos);
    }
    case LightType::Sun:
      if (l.delta()) return 0;
      return dot(wi, l.n) >= l.cos_spread ? uniform_cone_pdf(l.cos_spread) : 0;
    case LightType::World: return l.env ? l.env->pdf(wi) : kUniformSpherePdf;
    case LightType::Rect:
    case LightType::Ellipse:
    case LightType::Triangle: {
      float cos_l = -dot(wi, l.n);
      if (l.type == LightType::Triangle) {
        if (!(l.sides & (cos_l > 0 ? 1 : 2))) return 0;
      } else if (cos_l <= 0) {
        return 0;
      }
      float ac = std::fabs(cos_l);
      if (!(ac > 0 && l.area > 0)) return 0;
      SphericalRect sr;
      if (l.type == LightType::Rect && rect_spherical(l, p, &sr)) return float(1 / sr.S);
      SphericalTriangle st;  // (the same decision as light_sample's)
      if (l.type == LightType::Triangle && tri_spherical(l, p, &st)) return 1 / st.area;
      return t * t / (ac * l.area);
    }
  }
  return 0;
}

float intersect_light(const Light& l, const Vec3& o, const Vec3& d) {
  switch (l.type) {
    case LightType::Point:
    case LightType::Spot: {
      if (l.radius <= 0) return kInf;
      Vec3 oc = o - l.pos;
      float b = dot(oc, d), c = dot(oc, oc) - l.radius * l.radius;
      if (c <= 0) return kInf;  // origin inside: lights are not seen from within
      float disc = b * b - c;
      if (disc < 0) return kInf;
      float t = -b - std::sqrt(disc);
      return t > 0 ? t : kInf;
    }
    case LightType::Rect:
    case LightType::Ellipse: {
      float denom = dot(d, l.n);
      if (denom >= 0) return kInf;  // one-sided: seen only from the emitting side
      float t = dot(l.pos - o, l.n) / denom;
      if (!(t > 0)) return kInf;
      Vec3 q = o + d * t - l.pos;
      float a = dot(q, l.axis_u) / dot(l.axis_u, l.axis_u);
      float b = dot(q, l.axis_v) / dot(l.axis_v, l.axis_v);
      bool in = l.type == LightType::Rect ? (std::fabs(a) <= 1 && std::fabs(b) <= 1) : (a * a + b * b <= 1);
      return in ? t : kInf;
    }
    default: return kInf;
  }
}

Color light_emitted(const Light& l, const Vec3& o, const Vec3& d, float t) {
  (void)t;
  switch (l.type) {
    case LightType::Point:
    case LightType::Spot: return l.L * spot_attenuation(l, normalize(o - l.pos));
    case LightType::Rect:
    case LightType::Ellipse: return dot(d, l.n) < 0 ? l.L : Color(0);
    default: return Color(0);
  }
}

Color infinite_emitted(const Light& l, const Vec3& d) {
  if (l.type == LightType::World) return l.env ? l.L * l.env->eval(d) : l.L;
  if (l.type == LightType::Sun && !l.delta() && dot(d, l.n) >= l.cos_spread) return l.L;
  return Color(0);
}

void LightSampler::build(const std::vector<Light>& lights, bool use_tree) {
  entry_.clear();
  cdf_.clear();
  pmf_.assign(lights.size(), 0.0f);
  in_tree_.assign(lights.size(), 0);
  p_tree_ = 0;
  double total = 0, tree_power = 0;
  std::vector<int> tree_ids;
  for (size_t i = 0; i < lights.size(); ++i) {
    const float w = lights[i].power;
    if (!(w > 0)) continue;  // never picked
    total += w;
    if (use_tree && !lights[i].infinite()) {
      tree_ids.push_back(int(i));
      in_tree_[i] = 1;
      tree_power += w;
    } else {
      entry_.push_back(int(i));
    }
  }
  tree_.build(lights, tree_ids);
  if (!(total > 0)) return;
  if (!tree_ids.empty()) entry_.push_back(-1);
  double acc = 0;
  for (int e : entry_) {
    const double p = (e < 0 ? tree_power : lights[e].power) / total;
    if (e < 0) p_tree_ = float(p);
    else pmf_[e] = float(p);
    acc += p;
    cdf_.push_back(float(acc));
  }
  cdf_.back() = 1.0f;
}

int LightSampler::sample(float u, const Vec3& p, const Vec3& n, float* pmf) const {
  if (cdf_.empty()) return -1;
  int k = int(std::upper_bound(cdf_.begin(), cdf_.end(), u) - cdf_.begin());
  k = std::min(k, int(cdf_.size()) - 1);
  if (entry_[k] >= 0) {
    *pmf = pmf_[entry_[k]];
    return entry_[k];
  }
  const float lo = k > 0 ? cdf_[k - 1] : 0.0f, width = cdf_[k] - lo;
  const float ut = width > 0 ? std::clamp((u - lo) / width, 0.0f, kOneMinusEpsilon) : 0.0f;
  float tp = 0;
  const int li = tree_.sample(ut, p, n, &tp);
  *pmf = p_tree_ * tp;
  return li >= 0 && *pmf > 0 ? li : -1;
}

float LightSampler::pmf(const Vec3& p, const Vec3& n, int i) const {
  if (i < 0 || i >= int(pmf_.size())) return 0;
  return in_tree_[i] ? p_tree_ * tree_.pmf(p, n, i) : pmf_[i];
}

}  // namespace vxpg
