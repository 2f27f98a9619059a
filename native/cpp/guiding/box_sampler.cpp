#include "box_sampler.h"

#include <array>

namespace vxpg {

float rect_solid_angle(const Vec3& x, const Vec3& s, const Vec3& ex, const Vec3& ey) {
  auto tri = [](const double* a, const double* b, const double* c) {
    double la = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    double lb = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
    double lc = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    double bxc[3] = {b[1] * c[2] - b[2] * c[1], b[2] * c[0] - b[0] * c[2], b[0] * c[1] - b[1] * c[0]};
    double num = std::fabs(a[0] * bxc[0] + a[1] * bxc[1] + a[2] * bxc[2]);
    double ab = a[0] * b[0] + a[1] * b[1] + a[2] * b[2], ac = a[0] * c[0] + a[1] * c[1] + a[2] * c[2];
    double bc = b[0] * c[0] + b[1] * c[1] + b[2] * c[2];
    double den = la * lb * lc + ab * lc + ac * lb + bc * la;
    return 2 * std::atan2(num, den);
  };
  double p0[3], p1[3], p2[3], p3[3];
  for (int k = 0; k < 3; ++k) {
    p0[k] = double(s[k]) - x[k];
    p1[k] = p0[k] + ex[k];
    p2[k] = p1[k] + ey[k];
    p3[k] = p0[k] + ey[k];
  }
  return float(tri(p0, p1, p2) + tri(p0, p2, p3));
}

BoxFaces box_faces(const Box& b, const Vec3& x) {
  BoxFaces f;
  Vec3 e = b.extent();
  for (int a = 0; a < 3; ++a) {
    float plane;
    if (x[a] < b.lo[a]) plane = b.lo[a];
    else if (x[a] > b.hi[a]) plane = b.hi[a];
    else continue;  // x is inside this axis' slab: both faces are seen edge-on or from behind
    int a1 = (a + 1) % 3, a2 = (a + 2) % 3;
    Vec3 s = b.lo;
    s[a] = plane;
    Vec3 ex(0), ey(0);
    ex[a1] = e[a1];
    ey[a2] = e[a2];
    float S = rect_solid_angle(x, s, ex, ey);
    if (!(S > kMinFaceSolidAngle) || !std::isfinite(S)) continue;  // skipped on both sides alike
    int i = f.count++;
    f.s[i] = s;
    f.ex[i] = ex;
    f.ey[i] = ey;
    f.S[i] = S;
    f.omega += S;
  }
  return f;
}

bool sample_box_direction(const BoxFaces& f, const Vec3& x, float u_face, Vec2 u, Vec3* wi) {
  if (f.count == 0 || !(f.omega > 0)) return false;
  float t = u_face * f.omega, acc = 0;
  int i = 0;
  for (; i < f.count - 1; ++i) {
    if (t < acc + f.S[i]) break;
    acc += f.S[i];
  }
  SphericalRect r;
  if (!spherical_rect_init(x, f.s[i], f.ex[i], f.ey[i], &r)) return false;
  *wi = spherical_rect_sample(r, u);
  return is_finite(*wi);
}

bool ray_hits_box(const Box& b, const Vec3& x, const Vec3& w) {
  float t0 = 0, t1 = kInf;
  for (int a = 0; a < 3; ++a) {
    float inv = 1.0f / w[a];
    float ta = (b.lo[a] - x[a]) * inv, tb = (b.hi[a] - x[a]) * inv;
    if (ta > tb) std::swap(ta, tb);
    if (std::isnan(ta) || std::isnan(tb)) {  // w[a] == 0 and x on a slab plane
      if (x[a] < b.lo[a] || x[a] > b.hi[a]) return false;
      continue;
    }
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return t1 > 0;
}

}  // namespace vxpg
