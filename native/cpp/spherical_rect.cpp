#include "spherical_rect.h"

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
  if (r->z0 > 0) {
    r->z0 = -r->z0;
    r->z = -r->z;
  }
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
    if (l > 0)
      for (double& c : a) c /= l;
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

Vec3 spherical_rect_sample(const SphericalRect& r, Vec2 u, float* dist) {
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
  if (dist) *dist = length(p);
  return normalize(p);
}

}  // namespace vxpg
