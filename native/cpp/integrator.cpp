#include "integrator.h"

namespace vxpg {

PathResult trace_path(const Scene& scene, const RenderSettings& s, Vec3 o, Vec3 d, float tmin, float tmax, Rng& rng,
                      PathAux* aux) {
  PathResult res;
  Color beta(1);
  bool prev_singular = true;  // camera rays count as singular: no MIS against NEE
  float prev_pdf = 0;
  Vec3 prev_p = o;
  int bounce = 0, n_diffuse = 0, n_glossy = 0, n_transmission = 0;
  bool terminal = false;  // a bounce limit was reached: only emission at the next vertex
  const LightSampler& ls_sampler = scene.light_sampler();
  const std::vector<Light>& lights = scene.lights();

  auto mis_emitter = [&](int li, const Vec3& dir, float t) -> float {
    if (prev_singular || li < 0) return 1.0f;
    float lp = ls_sampler.pmf(li) * light_pdf(lights[li], prev_p, dir, t);
    return power_heuristic(prev_pdf, lp);
  };

  for (;;) {
    Hit h;
    bool hit = scene.intersect(o, d, tmin, tmax, &h);
    float t_geo = hit ? h.t : kInf;
    // Lights are not in the BVH and do not occlude: add every analytic light crossed first.
    for (int li : scene.analytic_lights()) {
      if (bounce == 0 && !lights[li].visible_camera) continue;
      float t = intersect_light(lights[li], o, d);
      if (t < t_geo && t >= tmin) {
        Color Le = light_emitted(lights[li], o, d, t);
        if (!is_black(Le)) res.L += beta * Le * mis_emitter(li, d, t);
      }
    }
    if (!hit) {
      bool camera_ray = bounce == 0;
      if (camera_ray && s.film_transparent) {
        res.alpha = 0;
      } else {
        for (int li : scene.infinite_lights()) {
          Color Le = infinite_emitted(lights[li], d);
          if (!is_black(Le)) res.L += beta * Le * mis_emitter(li, d, kInf);
        }
      }
      break;
    }
    SurfacePoint sp = scene.surface(h, d);
    Vec3 wo = -d;
    bool front = dot(wo, sp.ng) >= 0;
    const Material& mat = scene.material(sp.material);
    const MaterialSide& side = front ? mat.front : mat.back;
    if (!is_black(side.emission)) res.L += beta * side.emission * mis_emitter(sp.light, d, h.t);
    if (terminal) break;

    Bsdf bsdf;
    bsdf.frame = Frame(sp.ns);
    bsdf.ng = sp.ng;
    build_bsdf(side, std::fabs(dot(wo, sp.ns)), &bsdf);
    if (bounce == 0 && aux) {
      aux->hit = true;
      aux->normal = front ? sp.ns : -sp.ns;
      aux->albedo = bsdf.albedo();
    }
    if (bsdf.empty()) break;

    // Russian roulette from bounce 2 on (Cycles: p = min(sqrt(max(throughput)), 1)).
    if (bounce >= 2) {
      float q = std::min(std::sqrt(std::max(0.0f, max_comp(beta))), 1.0f);
      if (!(rng.uniform() < q)) break;
      beta = beta / q;
    }

    // Next-event estimation.
    if (bsdf.has_non_singular() && !ls_sampler.empty()) {
      float pmf;
      float u_light = rng.uniform();
      Vec2 u2{rng.uniform(), rng.uniform()};
      int li = ls_sampler.sample(u_light, &pmf);
      LightSample ls;
      if (li >= 0 && sample_light(lights[li], sp.p, u2, &ls)) {
        float bpdf;
        Color f = bsdf.eval(wo, ls.wi, &bpdf);
        if (!is_black(f)) {
          Vec3 so = offset_ray_origin(sp.p, sp.ng, ls.wi);
          float tfar = ls.dist >= kInf ? kInf : ls.dist * (1 - 1e-4f);
          if (!scene.occluded(so, ls.wi, 0, tfar)) {
            float lpdf = pmf * ls.pdf;
            float w = ls.delta ? 1.0f : power_heuristic(lpdf, bpdf);
            res.L += beta * f * ls.Le * (w / lpdf);
          }
        }
      }
    }

    // Continue the path by sampling the BSDF.
    BsdfSample bs;
    float u_lobe = rng.uniform();
    Vec2 u2{rng.uniform(), rng.uniform()};
    if (!bsdf.sample(wo, u_lobe, u2, &bs)) break;
    beta *= bs.weight;
    if (!is_finite(beta) || is_black(beta)) break;
    if (bs.flags & kLobeDiffuse) ++n_diffuse;
    if (bs.flags & kLobeGlossy) ++n_glossy;
    if (bs.flags & kLobeTransmission) ++n_transmission;
    ++bounce;
    if (bounce > s.max_bounces || n_diffuse > s.diffuse_bounces || n_glossy > s.glossy_bounces ||
        n_transmission > s.transmission_bounces)
      terminal = true;
    prev_singular = (bs.flags & kLobeSingular) != 0;
    prev_pdf = bs.pdf;
    prev_p = sp.p;
    o = offset_ray_origin(sp.p, sp.ng, bs.wi);
    d = bs.wi;
    tmin = 0;
    tmax = kInf;
  }
  return res;
}

}  // namespace vxpg
