// Small vector/frame math used by every part of the core (pbrt-style, float only).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>

namespace vxpg {

constexpr float kPi = 3.14159265358979323846f;
constexpr float kInvPi = 0.31830988618379067154f;
constexpr float kInf = 1e30f;
constexpr float kOneMinusEpsilon = 0x1.fffffep-1f;  // largest float below 1: keeps a rescaled u in [0, 1)

struct Vec3 {
  float x = 0, y = 0, z = 0;
  Vec3() = default;
  constexpr Vec3(float a, float b, float c) : x(a), y(b), z(c) {}
  explicit constexpr Vec3(float a) : x(a), y(a), z(a) {}
  float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
  Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  Vec3 operator*(const Vec3& o) const { return {x * o.x, y * o.y, z * o.z}; }
  Vec3 operator/(const Vec3& o) const { return {x / o.x, y / o.y, z / o.z}; }
  Vec3 operator*(float s) const { return {x * s, y * s, z * s}; }
  Vec3 operator/(float s) const {
    float r = 1.0f / s;
    return {x * r, y * r, z * r};
  }
  Vec3 operator-() const { return {-x, -y, -z}; }
  Vec3& operator+=(const Vec3& o) {
    x += o.x;
    y += o.y;
    z += o.z;
    return *this;
  }
  Vec3& operator*=(const Vec3& o) {
    x *= o.x;
    y *= o.y;
    z *= o.z;
    return *this;
  }
  Vec3& operator*=(float s) {
    x *= s;
    y *= s;
    z *= s;
    return *this;
  }
};
using Color = Vec3;

inline Vec3 operator*(float s, const Vec3& v) { return v * s; }
inline float dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline float length(const Vec3& v) { return std::sqrt(dot(v, v)); }
inline Vec3 normalize(const Vec3& v) {
  float l = length(v);
  return l > 0 ? v / l : Vec3(0, 0, 1);
}
inline float max_comp(const Vec3& v) { return std::max(v.x, std::max(v.y, v.z)); }
inline float min_comp(const Vec3& v) { return std::min(v.x, std::min(v.y, v.z)); }
inline Vec3 vmin(const Vec3& a, const Vec3& b) { return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)}; }
inline Vec3 vmax(const Vec3& a, const Vec3& b) { return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)}; }
inline float luminance(const Color& c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }
inline bool is_black(const Color& c) { return c.x == 0 && c.y == 0 && c.z == 0; }
inline bool is_finite(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
inline float clampf(float v, float lo, float hi) { return std::min(hi, std::max(lo, v)); }
// floor(v) as an int for indexing: NaN gives 0 and values beyond +-2^30 clamp there (a plain
// int() of them is undefined behaviour; 2^30 leaves room for the +1 and wrap arithmetic after).
inline int floor_int(float v) {
  float f = std::floor(v);
  if (!(f > -1073741824.0f)) return f != f ? 0 : -1073741824;
  return f < 1073741824.0f ? int(f) : 1073741824;
}
inline float sqr(float v) { return v * v; }
inline float safe_sqrt(float v) { return std::sqrt(std::max(0.0f, v)); }

// Orthonormal basis with z = n (Duff et al. 2017, branchless).
struct Frame {
  Vec3 s, t, n;
  Frame() : s(1, 0, 0), t(0, 1, 0), n(0, 0, 1) {}
  explicit Frame(const Vec3& nn) : n(nn) {
    float sign = std::copysign(1.0f, n.z);
    float a = -1.0f / (sign + n.z);
    float b = n.x * n.y * a;
    s = Vec3(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
    t = Vec3(b, sign + n.y * n.y * a, -n.y);
  }
  Vec3 to_local(const Vec3& v) const { return {dot(v, s), dot(v, t), dot(v, n)}; }
  Vec3 to_world(const Vec3& v) const { return s * v.x + t * v.y + n * v.z; }
};

// Row-major 4x4 affine transform (Blender's matrix_world layout).
struct Xform {
  float m[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  Vec3 point(const Vec3& p) const {
    return {m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3], m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
            m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]};
  }
  Vec3 vector(const Vec3& v) const {
    return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[4] * v.x + m[5] * v.y + m[6] * v.z,
            m[8] * v.x + m[9] * v.y + m[10] * v.z};
  }
  // Normals transform with the inverse transpose: n' = (M^-1)^T n.
  Xform normal_matrix() const {
    const float a = m[0], b = m[1], c = m[2], d = m[4], e = m[5], f = m[6], g = m[8], h = m[9], i = m[10];
    float A = e * i - f * h, B = -(d * i - f * g), C = d * h - e * g;
    float D = -(b * i - c * h), E = a * i - c * g, F = -(a * h - b * g);
    float G = b * f - c * e, H = -(a * f - c * d), I = a * e - b * d;
    float det = a * A + b * B + c * C;
    float s = std::fabs(det) > 1e-30f ? 1.0f / det : 0.0f;
    Xform r;  // cofactor matrix / det == inverse transpose
    r.m[0] = A * s;
    r.m[1] = B * s;
    r.m[2] = C * s;
    r.m[3] = 0;
    r.m[4] = D * s;
    r.m[5] = E * s;
    r.m[6] = F * s;
    r.m[7] = 0;
    r.m[8] = G * s;
    r.m[9] = H * s;
    r.m[10] = I * s;
    r.m[11] = 0;
    return r;
  }
};

}  // namespace vxpg
