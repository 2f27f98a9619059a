#include "integrator.h"

namespace vxpg {

// Guided vertices split incident radiance as L_i(x, w) = L_e(y) + D(y) + H(y) (docs/guiding.md §7):
// L_e by the usual light MIS at x; D (reflected direct light at y = hit(w)) by two-sample MIS
// between the BSDF sample and the guided sample, each estimating D with the same MIS direct-light
// estimator at y (light sample + BSDF sample's emission); H by the BSDF path continuation alone.
// On the BSDF side that estimator is the path's own NEE at y and the emission one vertex later,
// both scaled by the BSDF sample's guiding MIS weight.
PathResult trace_path(const Scene& scene, const RenderSettings& s, Vec3 o, Vec3 d, float tmin, float tmax, Rng& rng,
                      PathAux* aux, const GuideContext& gc) {
  if (gc.guide && gc.guide->path_mode()) return trace_path_guided(scene, s, o, d, tmin, tmax, rng, aux, gc);
  PathResult res;
  Color beta(1);
  bool prev_singular = true;  // camera rays count as singular: no MIS against NEE
  float prev_pdf = 0;
  Vec3 prev_p = o, prev_n(0);  // last real vertex and its shading normal (light-tree pmf)
  int bounce = 0, n_diffuse = 0, n_glossy = 0, n_transmission = 0;
  bool terminal = false;  // a bounce limit was reached: only emission at the next vertex
  Guide* guide = gc.guide;
  const bool balance = s.guide.balance_heuristic;
  // Guiding state carried from a guided vertex to the next one.
  bool from_guided = false;  // previous vertex was guided: NEE here estimates D, weight w_b
  float emit_scale = 1;      // guiding MIS weight of the emission reached at this vertex
  int sp = -1;               // fuzzy superpixel of this pixel sample (drawn once)
  int guided_level = -1;     // 0: superpixel guide at x1, 1: global guide at x2
  Vec3 gx;                   // guided vertex position
  int64_t gown = -1;         // its voxel
  float g_pb = 0;            // BSDF pdf of the continuation direction (non-singular)
  bool g_singular = false;
  bool record = false;
  // Transparent surfaces are passed straight through without a bounce; light-pdf distances for
  // MIS stay measured from the last real vertex.
  float t_acc = 0;
  bool passed_transparent = false;
  int transparent_hits = 0;

  auto mis_emitter = [&](int li, const Vec3& dir, float t) -> float {
    return emit_scale * emitter_mis(scene, li, prev_p, prev_n, dir, t + t_acc, prev_pdf, prev_singular);
  };

  for (;;) {
    Hit h;
    bool hit = scene.intersect(o, d, tmin, tmax, &h);
    if (aux) ++aux->work.rays;
    const bool camera_ray = bounce == 0;
    const bool transparent_bg = camera_ray && s.film_transparent;
    res.L += beta * emission_along_ray(scene, o, d, tmin, hit ? h.t : kInf, camera_ray, !transparent_bg,
                                       [&](int li, float t) { return mis_emitter(li, d, t); });
    if (!hit) {
      if (transparent_bg) res.alpha = 0;
      break;
    }
    SurfacePoint sp_hit = scene.surface(h, d);
    Vec3 wo = -d;
    Bsdf bsdf;
    Shaded sh;
    shade_surface(scene, sp_hit, wo, &bsdf, &sh);
    const bool front = sh.front;
    if (!is_black(sh.emission)) res.L += beta * sh.emission * mis_emitter(sp_hit.light, d, h.t);

    if (pass_through(sh.transparency, rng, &beta)) {
      if (++transparent_hits > kMaxTransparentHits) break;
      t_acc += h.t;
      continue_past(sp_hit, h.t, d, &o, &tmin, &tmax);
      passed_transparent = true;
      continue;
    }

    // Arriving from a guided vertex: the BSDF sample's MIS weight for D(y). The guided technique
    // rejects transparent y (and cannot see past them), so its pdf is 0 there.
    float w_direct = 1;
    if (from_guided) {
      float pg = 0;
      if (!g_singular && guide->ready() && !passed_transparent && !scene.material(sp_hit.material).transparent()) {
        if (aux) ++aux->work.guide_evals;
        pg = guided_level == 0 ? guide->pdf(sp, gx, gown, d, sp_hit.p) : guide->pdf_global(gx, gown, d, sp_hit.p);
      }
      w_direct = g_singular ? 1.0f : mis_weight(g_pb, pg, balance);
      if (aux && guided_level == 0) {
        aux->guide_pdf = pg;
        aux->bounce_voxel = guide->voxel(sp_hit.p);
      }
    }
    emit_scale = 1;
    if (terminal) break;
    if (bounce == 0 && aux) {
      aux->hit = true;
      aux->normal = front ? sp_hit.ns : -sp_hit.ns;
      aux->albedo = bsdf.albedo();
      if (guide) aux->importance = guide->importance_of(guide->voxel(sp_hit.p));
    }
    if (bsdf.empty()) break;

    if (!roulette_survives(s, bounce, beta, rng)) break;

    // Next-event estimation (at the vertex after a guided one it is part of D, weighted by w_b).
    Color nee = direct_light_nee(scene, sp_hit, bsdf, wo, rng);
    if (from_guided) {
      res.L += beta * nee * w_direct;
      emit_scale = w_direct;  // the emission the next BSDF ray finds completes D(y)
      if (record) {
        if (aux) ++aux->work.records;
        Vec3 ny = front ? sp_hit.ng : -sp_hit.ng;
        guide->record(gc.tile, Injection{guide->voxel(sp_hit.p), max_comp(nee), sp_hit.p, ny});
      }
    } else {
      res.L += beta * nee;
    }
    from_guided = false;
    record = false;

    // Is this a guided vertex? Only where every lobe's next bounce is within the limits, so that
    // D(y) is the same quantity for both techniques; never for delta or transmissive BSDFs.
    bool guide_here = false;
    if (guide && (bounce == 0 || (bounce == 1 && s.guide.second_bounce && guided_level == 0)) &&
        bsdf.has_non_singular() && !bsdf.has_transmission() && bounce + 1 <= s.max_bounces &&
        n_diffuse + 1 <= s.diffuse_bounces && n_glossy + 1 <= s.glossy_bounces) {
      guide_here = true;
      guided_level = bounce;
      gx = sp_hit.p;
      gown = guide->voxel(gx);
      record = bounce == 0 && guide->records_injections();
      if (bounce == 0) sp = guide->ready() ? guide->choose_superpixel(gc.pixel, rng.uniform()) : -1;
      // The guided sample: accepted only if its first hit lies in the voxel it aimed at.
      float u_c = rng.uniform(), u_v = rng.uniform(), u_f = rng.uniform();
      Vec2 ug = rng.uniform2();
      Vec3 wg;
      int64_t target;
      float pg;
      bool ok = guide->ready() &&
                (bounce == 0 ? (sp >= 0 && guide->sample(sp, gx, gown, u_c, u_v, u_f, ug, &wg, &target, &pg))
                             : guide->sample_global(gx, gown, u_v, u_f, ug, &wg, &target, &pg));
      if (aux && guide->ready()) ++aux->work.guide_evals;
      if (ok) {
        if (aux && bounce == 0) ++aux->guided_attempts;
        float pb;
        Color f = bsdf.eval(wo, wg, &pb);
        Hit hg;
        Vec3 og = offset_ray_origin(gx, sp_hit.ng, wg);
        if (aux && !is_black(f)) ++aux->work.rays;
        if (!is_black(f) && scene.intersect(og, wg, 0, kInf, &hg)) {
          SurfacePoint sy = scene.surface(hg, wg);
          if (guide->voxel(sy.p) == target && !scene.material(sy.material).transparent()) {
            if (aux && bounce == 0) ++aux->guided_accepts;
            Bsdf by;
            surface_bsdf(scene, sy, -wg, &by);
            Color D = direct_light_mis(scene, sy, by, -wg, rng);
            res.L += beta * f * D * (mis_weight(pg, pb, balance) / pg);
          }
        }
      }
    }

    // Continue the path by sampling the BSDF.
    BsdfSample bs;
    float u_lobe = rng.uniform();
    Vec2 u2 = rng.uniform2();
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
    prev_p = sp_hit.p;
    prev_n = sp_hit.ns;
    t_acc = 0;
    passed_transparent = false;
    if (guide_here) {
      from_guided = true;
      g_pb = bs.pdf;
      g_singular = prev_singular;
    }
    o = offset_ray_origin(sp_hit.p, sp_hit.ng, bs.wi);
    d = bs.wi;
    tmin = 0;
    tmax = kInf;
  }
  return res;
}

}  // namespace vxpg
