#include "spherical_rect.h"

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
  // Double precision for the angles: small distant faces otherwise lose all digits. In the local
  // frame the edge planes' normals have closed forms (Urena et al., Alg. 1): n0 = (0, z0, -y0),
  // n1 = (-z0, 0, x1), n2 = (0, -z0, y1), n3 = (z0, 0, -x0), each normalised; neighbours share only
  // their z component, so each corner angle acos(-n_i . n_j) is acos(-n_i.z n_j.z).
  const double z0 = r->z0, z02 = z0 * z0;
  const double n0z = -r->y0 / std::sqrt(z02 + double(r->y0) * r->y0);
  const double n1z = r->x1 / std::sqrt(z02 + double(r->x1) * r->x1);
  const double n2z = r->y1 / std::sqrt(z02 + double(r->y1) * r->y1);
  const double n3z = -r->x0 / std::sqrt(z02 + double(r->x0) * r->x0);
  auto ang = [](double a, double b) { return std::acos(std::max(-1.0, std::min(1.0, -a * b))); };
  double g0 = ang(n0z, n1z), g1 = ang(n1z, n2z), g2 = ang(n2z, n3z), g3 = ang(n3z, n0z);
  double k = 2 * M_PI - g2 - g3;
  double S = g0 + g1 - k;
  r->b0 = n0z;
  r->b1 = n2z;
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
