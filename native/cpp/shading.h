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
  const auto& lights = scene.lights();
  Vec3 o = offset_ray_origin(sp.p, sp.ng, bs.wi);
  Hit h;
  bool hit = scene.intersect(o, bs.wi, 0, kInf, &h);
  float tg = hit ? h.t : kInf;
  Color Le(0);
  for (int li : scene.analytic_lights()) {
    float t = intersect_light(lights[li], o, bs.wi);
    if (t < tg) {
      Color e = light_emitted(lights[li], o, bs.wi, t);
      if (!is_black(e)) Le += e * emitter_mis(scene, li, sp.p, bs.wi, t, bs.pdf, singular);
    }
  }
  if (!hit) {
    for (int li : scene.infinite_lights()) {
      Color e = infinite_emitted(lights[li], bs.wi);
      if (!is_black(e)) Le += e * emitter_mis(scene, li, sp.p, bs.wi, kInf, bs.pdf, singular);
    }
  } else {
    SurfacePoint s2 = scene.surface(h, bs.wi);
    const Material& m = scene.material(s2.material);
    const Color& e = dot(-bs.wi, s2.ng) >= 0 ? m.front.emission : m.back.emission;
    if (!is_black(e)) Le += e * emitter_mis(scene, s2.light, sp.p, bs.wi, h.t, bs.pdf, singular);
  }
  return L + bs.weight * Le;
}

}  // namespace vxpg
