// What a path carries from one vertex to the next, shared by both integrators (integrator.cpp,
// integrator_guided.cpp): the ray, the throughput, the bounce counts against Cycles' limits, and
// the last real vertex, against whose continuation pdf the emission the ray finds is weighted.
#pragma once
#include "integrator.h"

namespace vxpg {

struct PathState {
  Ray ray;
  Color beta{1};
  int bounce = 0, n_diffuse = 0, n_glossy = 0, n_transmission = 0;
  bool terminal = false;      // a bounce limit was reached: only emission at the next vertex
  bool prev_singular = true;  // camera rays count as singular: no MIS against NEE
  float prev_pdf = 0;         // continuation pdf of the ray's direction at the last vertex
  Vec3 prev_p, prev_n{0};     // the last real vertex and its shading normal (light-tree pmf)
  // Transparent surfaces are passed straight through without a bounce; light-pdf distances for
  // MIS stay measured from the last real vertex.
  float t_acc = 0;
  int transparent_hits = 0;

  explicit PathState(const Ray& camera_ray) : ray(camera_ray), prev_p(camera_ray.o) {}

  bool camera_ray() const { return bounce == 0; }

  // On through a transparent surface hit at distance t; false: too many in a row, the path ends.
  bool pass(const SurfacePoint& sp, float t) {
    if (++transparent_hits > kMaxTransparentHits) return false;
    t_acc += t;
    continue_past(sp, t, &ray);
    return true;
  }

  // Scatter at sp into wi (the lobe flags and continuation pdf of the technique that drew it):
  // bounce counts and limits, the new last vertex and the next ray.
  void scatter(const RenderSettings& s, const SurfacePoint& sp, const Vec3& wi, uint32_t flags, float pdf) {
    if (flags & kLobeDiffuse) ++n_diffuse;
    if (flags & kLobeGlossy) ++n_glossy;
    if (flags & kLobeTransmission) ++n_transmission;
    ++bounce;
    if (bounce > s.max_bounces || n_diffuse > s.diffuse_bounces || n_glossy > s.glossy_bounces ||
        n_transmission > s.transmission_bounces)
      terminal = true;
    prev_singular = (flags & kLobeSingular) != 0;
    prev_pdf = pdf;
    prev_p = sp.p;
    prev_n = sp.ns;
    t_acc = 0;
    ray = Ray{offset_ray_origin(sp.p, sp.ng, wi), wi};
  }

  // MIS weight of emission from light li found t along the ray (t_acc added: from prev_p).
  float emitter_weight(const Scene& scene, int li, float t) const {
    return emitter_mis(scene, li, prev_p, prev_n, ray.d, t + t_acc, prev_pdf, prev_singular);
  }
};

}  // namespace vxpg
