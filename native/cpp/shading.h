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

// MIS weight of emission from light `li` reached by a BSDF ray from p (pdf bsdf_pdf).
inline float emitter_mis(const Scene& scene, int li, const Vec3& p, const Vec3& d, float t, float bsdf_pdf,
                         bool singular) {
  if (singular || li < 0) return 1.0f;
  float lp = scene.light_sampler().pmf(li) * light_pdf(scene.lights()[li], p, d, t);
  return power_heuristic(bsdf_pdf, lp);
}

// Emission a ray (o, d) collects before its geometry hit at t_geo: analytic lights it crosses
// (lights are not in the BVH and do not occlude) and, if it escapes, the infinite lights; each
// weighted by weight(light index, distance).
template <class Weight>
inline Color emission_along_ray(const Scene& scene, const Vec3& o, const Vec3& d, float tmin, float t_geo,
                                bool camera_ray, bool infinite, Weight weight) {
  Color L(0);
  const auto& lights = scene.lights();
  for (int li : scene.analytic_lights()) {
    if (camera_ray && !lights[li].visible_camera) continue;
    float t = intersect_light(lights[li], o, d);
    if (t < t_geo && t >= tmin) {
      Color e = light_emitted(lights[li], o, d, t);
      if (!is_black(e)) L += e * weight(li, t);
    }
  }
  if (infinite && !(t_geo < kInf)) {
    for (int li : scene.infinite_lights()) {
      Color e = infinite_emitted(lights[li], d);
      if (!is_black(e)) L += e * weight(li, kInf);
    }
  }
  return L;
}

// Radiance a surface emits towards the origin of a ray with direction d (side by winding).
inline const Color& surface_emission(const Scene& scene, const SurfacePoint& sp, const Vec3& d) {
  const Material& m = scene.material(sp.material);
  return dot(-d, sp.ng) >= 0 ? m.front.emission : m.back.emission;
}

// Light sample with MIS at a surface point (the path tracer's NEE).
inline Color direct_light_nee(const Scene& scene, const SurfacePoint& sp, const Bsdf& bsdf, const Vec3& wo, Rng& rng) {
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
  float lpdf = pmf * ls.pdf;
  float w = ls.delta ? 1.0f : power_heuristic(lpdf, bpdf);
  return f * ls.Le * (w / lpdf);
}

// Reflected direct light at a surface point towards wo, by MIS of one light sample and one BSDF
// sample (whose ray is traced for the emission it reaches): exactly the direct-light part the
// path tracer computes at a vertex and the emission it finds one vertex later.
inline Color direct_light_mis(const Scene& scene, const SurfacePoint& sp, const Bsdf& bsdf, const Vec3& wo, Rng& rng) {
  Color L = direct_light_nee(scene, sp, bsdf, wo, rng);
  BsdfSample bs;
  float u_lobe = rng.uniform();
  Vec2 u2{rng.uniform(), rng.uniform()};
  if (!bsdf.sample(wo, u_lobe, u2, &bs)) return L;
  bool singular = (bs.flags & kLobeSingular) != 0;
  auto w = [&](int li, float t) { return emitter_mis(scene, li, sp.p, bs.wi, t, bs.pdf, singular); };
  Vec3 o = offset_ray_origin(sp.p, sp.ng, bs.wi);
  Hit h;
  bool hit = scene.intersect(o, bs.wi, 0, kInf, &h);
  Color Le = emission_along_ray(scene, o, bs.wi, 0, hit ? h.t : kInf, false, true, w);
  if (hit) {
    SurfacePoint s2 = scene.surface(h, bs.wi);
    const Color& e = surface_emission(scene, s2, bs.wi);
    if (!is_black(e)) Le += e * w(s2.light, h.t);
  }
  return L + bs.weight * Le;
}

}  // namespace vxpg
