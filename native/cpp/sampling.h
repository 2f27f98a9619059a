// Warping functions from the unit square and their densities (pbrt-v4 ch. A.5 naming).
#pragma once
#include "math.h"

namespace vxpg {

struct Vec2 {
  float x = 0, y = 0;
};

// sin and cos of t in [-pi/4, pi/4] by their Taylor polynomials (truncation below 3e-8, float
// rounding level): the concentric mapping needs no more, and libm's sincosf, with its range
// reduction, was ~40 instructions of every BSDF sample.
inline void sincos_quarter(float t, float* s, float* c) {
  const float t2 = t * t;
  *s = t * (1 + t2 * (-1.0f / 6 + t2 * (1.0f / 120 + t2 * (-1.0f / 5040 + t2 * (1.0f / 362880)))));
  *c = 1 + t2 * (-0.5f + t2 * (1.0f / 24 + t2 * (-1.0f / 720 + t2 * (1.0f / 40320))));
}

inline Vec2 sample_uniform_disk_concentric(Vec2 u) {
  float a = 2 * u.x - 1, b = 2 * u.y - 1;
  if (a == 0 && b == 0) return {0, 0};
  float s, c;
  if (std::fabs(a) > std::fabs(b)) {  // phi = pi/4 b/a
    sincos_quarter((kPi / 4) * (b / a), &s, &c);
    return {a * c, a * s};
  }
  sincos_quarter((kPi / 4) * (a / b), &s, &c);  // phi = pi/2 - pi/4 a/b: cos and sin swap
  return {b * s, b * c};
}

inline Vec3 sample_cosine_hemisphere(Vec2 u) {
  Vec2 d = sample_uniform_disk_concentric(u);
  return {d.x, d.y, safe_sqrt(1 - d.x * d.x - d.y * d.y)};
}
inline float cosine_hemisphere_pdf(float cos_theta) { return std::max(cos_theta, 0.0f) * kInvPi; }

inline Vec3 sample_uniform_sphere(Vec2 u) {
  float z = 1 - 2 * u.x;
  float r = safe_sqrt(1 - z * z), phi = 2 * kPi * u.y;
  return {r * std::cos(phi), r * std::sin(phi), z};
}
constexpr float kUniformSpherePdf = 1.0f / (4 * kPi);

// Uniform direction in the cone around +z with cos(half angle) = cos_max.
inline Vec3 sample_uniform_cone(Vec2 u, float cos_max) {
  float cos_t = (1 - u.x) + u.x * cos_max;
  float sin_t = safe_sqrt(1 - cos_t * cos_t), phi = 2 * kPi * u.y;
  return {sin_t * std::cos(phi), sin_t * std::sin(phi), cos_t};
}
inline float uniform_cone_pdf(float cos_max) { return 1.0f / (2 * kPi * (1 - cos_max)); }

// Barycentrics (b1, b2) uniform over a triangle.
inline Vec2 sample_uniform_triangle(Vec2 u) {
  float b0, b1;
  if (u.x < u.y) {
    b0 = u.x / 2;
    b1 = u.y - b0;
  } else {
    b1 = u.y / 2;
    b0 = u.x - b1;
  }
  return {b1, 1 - b0 - b1};
}

inline float power_heuristic(float fpdf, float gpdf) {
  float f = fpdf * fpdf, g = gpdf * gpdf;
  if (std::isinf(f)) return 1.0f;
  return f + g > 0 ? f / (f + g) : 0.0f;
}

}  // namespace vxpg
