#include "box_sampler.h"

#include <array>

namespace vxpg {

bool spherical_rect_init(const Vec3& o, const Vec3& s, const Vec3& ex, const Vec3& ey, SphericalRect* r) {
  float exl = length(ex), eyl = length(ey);
  if (!(exl > 0) || !(eyl > 0)) return false;
  r->o = o;
  r->x = ex / exl;
  r->y = ey / eyl;
  r->z = cross(r->x, r->y);
  Vec3 d = s - o;
  r->z0 = dot(d, r->z);
  if (r->z0 > 0) { r->z0 = -r->z0; r->z = -r->z; }
  if (!(r->z0 < 0)) return false;  // o in the rectangle's plane
  r->x0 = dot(d, r->x);
  r->y0 = dot(d, r->y);
  r->x1 = r->x0 + exl;
  r->y1 = r->y0 + eyl;
  // Double precision for the angles: small distant faces otherwise lose all digits.
  auto vec = [](double a, double b, double c) { return std::array<double, 3>{a, b, c}; };
  auto crossd = [](const std::array<double, 3>& a, const std::array<double, 3>& b) {
    return std::array<double, 3>{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  };
  auto norm = [](std::array<double, 3> a) {
    double l = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    if (l > 0) for (double& c : a) c /= l;
    return a;
  };
  auto dotd = [](const std::array<double, 3>& a, const std::array<double, 3>& b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  };
  auto v00 = vec(r->x0, r->y0, r->z0), v01 = vec(r->x0, r->y1, r->z0), v10 = vec(r->x1, r->y0, r->z0),
       v11 = vec(r->x1, r->y1, r->z0);
  auto n0 = norm(crossd(v00, v10)), n1 = norm(crossd(v10, v11)), n2 = norm(crossd(v11, v01)),
       n3 = norm(crossd(v01, v00));
  auto ang = [&](const std::array<double, 3>& a, const std::array<double, 3>& b) {
    return std::acos(std::max(-1.0, std::min(1.0, -dotd(a, b))));
  };
  double g0 = ang(n0, n1), g1 = ang(n1, n2), g2 = ang(n2, n3), g3 = ang(n3, n0);
  double k = 2 * M_PI - g2 - g3;
  double S = g0 + g1 - k;
  r->b0 = n0[2];
  r->b1 = n2[2];
  r->k = k;
  r->S = S;
  // No solid-angle threshold here: box_faces() already decided which faces count.
  return S > 0 && std::isfinite(S);
}

Vec3 spherical_rect_sample(const SphericalRect& r, Vec2 u) {
  double au = u.x * r.S + r.k;
  double fu = (std::cos(au) * r.b0 - r.b1) / std::sin(au);
  double cu = (fu > 0 ? 1.0 : -1.0) / std::sqrt(fu * fu + r.b0 * r.b0);
  cu = std::max(-1.0, std::min(1.0, cu));
  double xu = -(cu * r.z0) / std::sqrt(std::max(1e-30, 1 - cu * cu));
  xu = std::max(double(r.x0), std::min(double(r.x1), xu));
  double d = std::sqrt(xu * xu + double(r.z0) * r.z0);
  double h0 = r.y0 / std::sqrt(d * d + double(r.y0) * r.y0);
  double h1 = r.y1 / std::sqrt(d * d + double(r.y1) * r.y1);
  double hv = h0 + u.y * (h1 - h0), hv2 = hv * hv;
  double yv = hv2 < 1 - 1e-12 ? hv * d / std::sqrt(1 - hv2) : r.y1;
  Vec3 p = r.x * float(xu) + r.y * float(yv) + r.z * r.z0;
  return normalize(p);
}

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
