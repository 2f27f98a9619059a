// Surface shading helpers shared by the integrator and the guide's injection / table passes.
#pragma once
#include <alloca.h>
#include "rng.h"
#include "scene.h"

namespace vxpg {

inline Vec3 offset_ray_origin(const Vec3& p, const Vec3& ng, const Vec3& w) {
  float scale = 1e-5f * (1 + std::max(std::fabs(p.x), std::max(std::fabs(p.y), std::fabs(p.z))));
  return p + ng * (dot(w, ng) > 0 ? scale : -scale);
}

// A surface point's material evaluated for direction wo: BSDF, emission towards wo and
// pass-through transparency. Textured materials run their node graph here, once per hit.
struct Shaded {
  Color emission{0}, transparency{0};
  bool front = true;
};

inline void shade_surface(const Scene& scene, const SurfacePoint& sp, const Vec3& wo, Bsdf* b, Shaded* out) {
  bool front = dot(wo, sp.ng) >= 0;
  const Material& mat = scene.material(sp.material);
  const MaterialSide& side = front ? mat.front : mat.back;
  out->front = front;
  b->ng = sp.ng;
  if (!mat.needs_graph() || sp.inst < 0) {  // inst < 0: a stored point without its hit record
    b->frame = Frame(sp.ns);
    float c = dot(wo, sp.ns);
    build_bsdf(side, std::fabs(c), b, c < 0);
    out->emission = side.emission;
    out->transparency = side.transparency;
    return;
  }
  // Uninitialised scratch for exactly this graph's nodes (eval writes every entry before use):
  // a default-constructed Rgba[256] would clear 4 KB per shading point.
  Rgba* vals = static_cast<Rgba*>(alloca(mat.graph->nodes.size() * sizeof(Rgba)));
  ShadeContext ctx;
  scene.shade_context(sp, wo, &ctx);
  mat.graph->eval(ctx, scene.images(), vals);
  ShadedSide ss;
  shade_side(side, vals, &ss);
  Vec3 ns = sp.ns;
  if (ss.has_normal) {
    // Graph normals face the viewer (like Cycles' N); the BSDF frame keeps the winding side.
    Vec3 n = normalize(ss.normal);
    if (ctx.backfacing) n = -n;
    if (dot(n, sp.ng) > 1e-4f) ns = n;
  }
  b->frame = Frame(ns);
  // Anisotropic closures orient the frame: s along the (rotated) tangent, projected onto ns.
  for (int i = 0; i < ss.n; ++i) {
    const Closure& c = ss.closures[i];
    if (!(c.anisotropic > 0) || (c.kind != ClosureKind::Principled && c.kind != ClosureKind::Glossy)) continue;
    Vec3 T = c.ref[kParamTangent] >= 0 ? vals[c.ref[kParamTangent]].rgb : ctx.radial_tangent();
    T = T - ns * dot(ns, T);
    if (dot(T, T) > 1e-12f) {
      T = normalize(T);
      float phi = 2 * kPi * c.aniso_rotation;
      if (phi != 0) T = normalize(T * std::cos(phi) + cross(ns, T) * std::sin(phi));
      b->frame.n = ns;
      b->frame.s = T;
      b->frame.t = cross(ns, T);
    }
    break;
  }
  float cos_wo = dot(wo, ns);
  build_bsdf(ss.closures, ss.n, std::fabs(cos_wo), b, cos_wo < 0);
  out->emission = ss.emission;
  out->transparency = ss.transparency;
}

// The BSDF of a surface point seen from direction wo (pointing away from the surface).
inline void surface_bsdf(const Scene& scene, const SurfacePoint& sp, const Vec3& wo, Bsdf* b,
                         bool* front_out = nullptr) {
  Shaded sh;
  shade_surface(scene, sp, wo, b, &sh);
  if (front_out) *front_out = sh.front;
}

// MIS weight of emission from light `li` reached by a BSDF ray from p (pdf bsdf_pdf).
// (p, n: the vertex the ray left and its shading normal, as NEE there saw them.)
inline float emitter_mis(const Scene& scene, int li, const Vec3& p, const Vec3& n, const Vec3& d, float t,
                         float bsdf_pdf, bool singular) {
  if (singular || li < 0) return 1.0f;
  float lp = scene.light_sampler().pmf(p, n, li) * light_pdf(scene.lights()[li], p, d, t);
  return power_heuristic(bsdf_pdf, lp);
}

// Emission a ray collects from ray.tmin up to its geometry hit at t_geo: analytic lights it
// crosses (lights are not in the BVH and do not occlude) and, if it escapes, the infinite lights;
// each weighted by weight(light index, distance).
template <class Weight>
inline Color emission_along_ray(const Scene& scene, const Ray& ray, float t_geo, bool camera_ray, bool infinite,
                                Weight weight) {
  const Vec3 &o = ray.o, &d = ray.d;
  Color L(0);
  const auto& lights = scene.lights();
  for (int li : scene.analytic_lights()) {
    if (camera_ray && !lights[li].visible_camera) continue;
    float t = intersect_light(lights[li], o, d);
    if (t < t_geo && t >= ray.tmin) {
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
inline Color surface_emission(const Scene& scene, const SurfacePoint& sp, const Vec3& d) {
  const Material& m = scene.material(sp.material);
  if (!m.textured_emission()) return dot(-d, sp.ng) >= 0 ? m.front.emission : m.back.emission;
  Bsdf b;
  Shaded sh;
  shade_surface(scene, sp, -d, &b, &sh);
  return sh.emission;
}

// Pass-through transparency of the surface at sp for a ray with direction d.
inline Color surface_transparency(const Scene& scene, const SurfacePoint& sp, const Vec3& d) {
  const Material& m = scene.material(sp.material);
  if (!m.transparent()) return Color(0);
  Bsdf b;
  Shaded sh;
  shade_surface(scene, sp, -d, &b, &sh);
  return sh.transparency;
}

// Transparent BSDF / alpha on a path (Cycles' rule): the ray passes straight through with the
// probability of the mean transparency (true; beta scaled by transparency / p), else the surface
// scatters (false; beta scaled by 1 / (1 - p)). Draws a number only for transparent surfaces.
inline bool pass_through(const Color& transparency, Rng& rng, Color* beta) {
  if (is_black(transparency)) return false;
  float pt = clampf((transparency.x + transparency.y + transparency.z) * (1.0f / 3), 0, 1);
  if (rng.uniform() < pt) {
    *beta *= transparency / pt;
    return true;
  }
  *beta = *beta / (1 - pt);
  return false;
}

// Continue a ray past the surface sp it hit at distance t (what is left of its segment).
inline void continue_past(const SurfacePoint& sp, float t, Ray* ray) {
  ray->o = offset_ray_origin(sp.p, sp.ng, ray->d);
  ray->tmin = 0;
  ray->tmax = ray->tmax >= kInf ? kInf : ray->tmax - t;
}

// Visibility of a shadow ray: 0 or 1, or the product of the transparencies it passes through
// (leaf cards) when the scene has transparent materials (Cycles' transparent shadows).
constexpr int kMaxTransparentHits = 32;
inline Color shadow_transmittance(const Scene& scene, Ray ray) {
  if (!scene.has_transparency()) return scene.occluded(ray) ? Color(0) : Color(1);
  Color T(1);
  for (int i = 0; i < kMaxTransparentHits; ++i) {
    Hit h;
    if (!scene.intersect(ray, &h)) return T;
    SurfacePoint sp = scene.surface(h, ray.d);
    T *= surface_transparency(scene, sp, ray.d);
    if (is_black(T)) return T;
    continue_past(sp, h.t, &ray);
    if (!(ray.tmax > 0)) return T;
  }
  return Color(0);
}

// Light sample with MIS at a surface point (the path tracer's NEE). side_pdf(bsdf_pdf, wi, dist,
// light) gives the pdf of the vertex's continuation technique for the light point at
// sp.p + wi * dist: the BSDF pdf itself, or a guided mixture pdf (integrator_guided.cpp).
template <class SidePdf>
inline Color direct_light_nee(const Scene& scene, const SurfacePoint& sp, const Bsdf& bsdf, const Vec3& wo, Rng& rng,
                              SidePdf side_pdf) {
  const LightSampler& ls_sampler = scene.light_sampler();
  float u_light = rng.uniform();
  Vec2 u2 = rng.uniform2();
  if (ls_sampler.empty() || !bsdf.has_non_singular()) return Color(0);
  float pmf;
  int li = ls_sampler.sample(u_light, sp.p, sp.ns, &pmf);
  LightSample ls;
  if (li < 0 || !sample_light(scene.lights()[li], sp.p, u2, &ls)) return Color(0);
  float bpdf;
  Color f = bsdf.eval(wo, ls.wi, &bpdf);
  if (is_black(f)) return Color(0);
  const float tfar = ls.dist >= kInf ? kInf : ls.dist * (1 - 1e-4f);
  Color vis = shadow_transmittance(scene, Ray{offset_ray_origin(sp.p, sp.ng, ls.wi), ls.wi, 0, tfar});
  if (is_black(vis)) return Color(0);
  float lpdf = pmf * ls.pdf;
  float w = ls.delta ? 1.0f : power_heuristic(lpdf, side_pdf(bpdf, ls.wi, ls.dist, scene.lights()[li]));
  return f * vis * ls.Le * (w / lpdf);
}

inline Color direct_light_nee(const Scene& scene, const SurfacePoint& sp, const Bsdf& bsdf, const Vec3& wo, Rng& rng) {
  return direct_light_nee(scene, sp, bsdf, wo, rng, [](float bpdf, const Vec3&, float, const Light&) { return bpdf; });
}

// Reflected direct light at a surface point towards wo, by MIS of one light sample and one BSDF
// sample (whose ray is traced for the emission it reaches): exactly the direct-light part the
// path tracer computes at a vertex and the emission it finds one vertex later.
inline Color direct_light_mis(const Scene& scene, const SurfacePoint& sp, const Bsdf& bsdf, const Vec3& wo, Rng& rng) {
  Color L = direct_light_nee(scene, sp, bsdf, wo, rng);
  BsdfSample bs;
  float u_lobe = rng.uniform();
  Vec2 u2 = rng.uniform2();
  if (!bsdf.sample(wo, u_lobe, u2, &bs)) return L;
  bool singular = (bs.flags & kLobeSingular) != 0;
  // The BSDF ray's emission, through transparent surfaces as the path tracer would pass them
  // (deterministically weighted here), with MIS distances from sp.
  Ray ray{offset_ray_origin(sp.p, sp.ng, bs.wi), bs.wi};
  Color Le(0), T(1);
  float t_acc = 0;
  for (int i = 0; i <= kMaxTransparentHits; ++i) {
    auto w = [&](int li, float t) { return emitter_mis(scene, li, sp.p, sp.ns, bs.wi, t + t_acc, bs.pdf, singular); };
    Hit h;
    bool hit = scene.intersect(ray, &h);
    Le += T * emission_along_ray(scene, ray, hit ? h.t : kInf, false, true, w);
    if (!hit) break;
    SurfacePoint s2 = scene.surface(h, bs.wi);
    Bsdf b2;
    Shaded sh;
    const Material& m2 = scene.material(s2.material);
    if (!m2.textured_emission() && !m2.transparent()) {
      const Color& e = dot(-bs.wi, s2.ng) >= 0 ? m2.front.emission : m2.back.emission;
      if (!is_black(e)) Le += T * e * w(s2.light, h.t);
      break;
    }
    shade_surface(scene, s2, -bs.wi, &b2, &sh);
    if (!is_black(sh.emission)) Le += T * sh.emission * w(s2.light, h.t);
    T *= sh.transparency;
    if (is_black(T)) break;
    t_acc += h.t;
    ray.o = offset_ray_origin(s2.p, s2.ng, bs.wi);
  }
  return L + bs.weight * Le;
}

}  // namespace vxpg
