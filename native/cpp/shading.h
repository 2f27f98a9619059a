// Surface shading helpers shared by the integrator and the guide's injection / table passes.
#pragma once
#include "rng.h"
#include "scene.h"

namespace vxpg {

inline Vec3 offset_ray_origin(const Vec3& p, const Vec3& ng, const Vec3& w) {
  float scale = 1e-5f * (1 + std::max(std::fabs(p.x), std::max(std::fabs(p.y), std::fabs(p.z))));
  return p + ng * (dot(w, ng) > 0 ? scale : -scale);
}

// The BSDF of a surface point seen from direction wo (pointing away from the surface).
inline void surface_bsdf(const Scene& scene, const SurfacePoint& sp, const Vec3& wo, Bsdf* b, bool* front_out = nullptr) {
  bool front = dot(wo, sp.ng) >= 0;
  const Material& mat = scene.material(sp.material);
  b->frame = Frame(sp.ns);
  b->ng = sp.ng;
  build_bsdf(front ? mat.front : mat.back, std::fabs(dot(wo, sp.ns)), b);
  if (front_out) *front_out = front;
}

// One light sample at a surface point, without MIS: an unbiased estimate of the reflected
// direct light (from every light NEE can sample) towards wo.
inline Color direct_light_unweighted(const Scene& scene, const SurfacePoint& sp, const Bsdf& bsdf, const Vec3& wo,
                                     Rng& rng) {
  const LightSampler& ls_sampler = scene.light_sampler();
  float u_light = rng.uniform();
  Vec2 u2{rng.uniform(), rng.uniform()};
  if (ls_sampler.empty() || !bsdf.has_non_singular()) return Color(0);
  float pmf;
  int li = ls_sampler.sample(u_light, &pmf);
  LightSample ls;
  if (li < 0 || !sample_light(scene.lights()[li], sp.p, u2, &ls)) return Color(0);
  float bpdf;
  Color f = bsdf.eval(wo, ls.wi, &bpdf);
  if (is_black(f)) return Color(0);
  Vec3 so = offset_ray_origin(sp.p, sp.ng, ls.wi);
  float tfar = ls.dist >= kInf ? kInf : ls.dist * (1 - 1e-4f);
  if (scene.occluded(so, ls.wi, 0, tfar)) return Color(0);
  return f * ls.Le / (pmf * ls.pdf);
}

// True if light sampling could have produced the emitter reached by a ray (used to drop the
// BSDF-hit emission that an unweighted light sample already covers).
inline bool nee_covers(const Scene& scene, int light, const Vec3& p, const Vec3& d, float t) {
  if (light < 0) return false;
  if (scene.light_sampler().pmf(light) <= 0) return false;
  return light_pdf(scene.lights()[light], p, d, t) > 0;
}

}  // namespace vxpg
