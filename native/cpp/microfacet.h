// Isotropic GGX / Trowbridge-Reitz microfacet distribution with visible-normal sampling
// (Heitz 2018) and Fresnel terms. All vectors in the local shading frame (z = normal).
#pragma once
#include "math.h"
#include "sampling.h"

namespace vxpg {

// Below this alpha a lobe is treated as a perfect (delta) reflector/refractor.
constexpr float kSingularAlpha = 1e-4f;
// Blender's convention: alpha = roughness^2, clamped so rough lobes stay numerically stable.
inline float roughness_to_alpha(float r) { return std::max(sqr(clampf(r, 0.0f, 1.0f)), 0.0f); }

// alpha_x along the shading frame's s (the tangent), alpha_y along t; isotropic when equal.
struct GGX {
  float ax, ay;
  explicit GGX(float a) : ax(a), ay(a) {}
  GGX(float x, float y) : ax(x), ay(y) {}
  float D(const Vec3& wm) const {
    if (wm.z <= 0) return 0;
    float t = sqr(wm.x / ax) + sqr(wm.y / ay) + wm.z * wm.z;
    return 1 / (kPi * ax * ay * t * t);
  }
  float lambda(const Vec3& w) const {
    float c2 = w.z * w.z;
    if (c2 <= 0) return 0;
    float a2t2 = (sqr(ax * w.x) + sqr(ay * w.y)) / c2;
    return (std::sqrt(1 + a2t2) - 1) / 2;
  }
  float G1(const Vec3& w) const { return 1 / (1 + lambda(w)); }
  float G(const Vec3& wo, const Vec3& wi) const { return 1 / (1 + lambda(wo) + lambda(wi)); }
  // Density of visible normals seen from w (w.z > 0 assumed by callers via abs).
  float D_visible(const Vec3& w, const Vec3& wm) const {
    float cz = std::fabs(w.z);
    if (cz == 0) return 0;
    return G1(w) / cz * D(wm) * std::fabs(dot(w, wm));
  }
  // Sample a visible normal for w in the upper hemisphere (Heitz 2018, stretched space).
  Vec3 sample_wm(Vec3 w, Vec2 u) const {
    Vec3 wh = normalize(Vec3(ax * w.x, ay * w.y, w.z));
    if (wh.z < 0) wh = -wh;
    Vec3 t1 = (wh.z < 0.99999f) ? normalize(cross(Vec3(0, 0, 1), wh)) : Vec3(1, 0, 0);
    Vec3 t2 = cross(wh, t1);
    Vec2 p = sample_uniform_disk_concentric(u);
    float h = std::sqrt(1 - p.x * p.x);
    float s = (1 + wh.z) / 2;
    p.y = (1 - s) * h + s * p.y;
    float pz = safe_sqrt(1 - p.x * p.x - p.y * p.y);
    Vec3 nh = t1 * p.x + t2 * p.y + wh * pz;
    return normalize(Vec3(ax * nh.x, ay * nh.y, std::max(1e-6f, nh.z)));
  }
};

inline Vec3 reflect(const Vec3& wo, const Vec3& n) { return -wo + n * (2 * dot(wo, n)); }

// Refract wi about n (same side as wi); eta = eta_t / eta_i. Returns false on total internal reflection.
inline bool refract(const Vec3& wi, Vec3 n, float eta, float* etap, Vec3* wt) {
  float cos_i = dot(n, wi);
  if (cos_i < 0) {
    eta = 1 / eta;
    cos_i = -cos_i;
    n = -n;
  }
  float sin2_i = std::max(0.0f, 1 - cos_i * cos_i);
  float sin2_t = sin2_i / (eta * eta);
  if (sin2_t >= 1) return false;
  float cos_t = safe_sqrt(1 - sin2_t);
  *wt = -wi / eta + n * (cos_i / eta - cos_t);
  if (etap) *etap = eta;
  return true;
}

// Unpolarised Fresnel reflectance of a dielectric interface; cos_i signed (negative = inside).
inline float fresnel_dielectric(float cos_i, float eta) {
  cos_i = clampf(cos_i, -1, 1);
  if (cos_i < 0) {
    eta = 1 / eta;
    cos_i = -cos_i;
  }
  float sin2_t = (1 - cos_i * cos_i) / (eta * eta);
  if (sin2_t >= 1) return 1;
  float cos_t = safe_sqrt(1 - sin2_t);
  float r_parl = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
  float r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
  return (r_parl * r_parl + r_perp * r_perp) / 2;
}

// Cycles' generalized Schlick for a dielectric with F0 scaled by tint (exponent = -ior):
// F = F0t + (1 - F0t) (F(cos) - F0) / (1 - F0); tint = 1 gives the plain dielectric Fresnel.
inline Color tinted_fresnel(const Color& tint, float cos_i, float eta) {
  float F0 = sqr((eta - 1) / (eta + 1)), F = fresnel_dielectric(cos_i, eta);
  float s = F0 < 1 ? (F - F0) / (1 - F0) : 1;
  Color F0t = tint * F0;
  return F0t + (Color(1) - F0t) * s;
}

inline Color fresnel_schlick(const Color& f0, float cos_i) {
  float m = clampf(1 - std::fabs(cos_i), 0, 1);
  float m5 = (m * m) * (m * m) * m;
  return f0 + (Color(1) - f0) * m5;
}

}  // namespace vxpg
