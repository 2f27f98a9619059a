#include "path_state.h"

namespace vxpg {

// Guided vertices split incident radiance as L_i(x, w) = L_e(y) + D(y) + H(y) (docs/guiding.md §7):
// L_e by the usual light MIS at x; D (reflected direct light at y = hit(w)) by two-sample MIS
// between the BSDF sample and the guided sample, each estimating D with the same MIS direct-light
// estimator at y (light sample + BSDF sample's emission); H by the BSDF path continuation alone.
// On the BSDF side that estimator is the path's own NEE at y and the emission one vertex later,
// both scaled by the BSDF sample's guiding MIS weight.
namespace {

// The paper estimator's guided vertex: x1 (superpixel guide) and, with second_bounce, x2 (global
// guide). Its guided sample estimates D(y) by MIS against the BSDF sample, whose estimate of D is
// the next vertex's NEE plus the emission its ray then finds (both weighted at that vertex).
struct GuidedVertex {
  int level = -1;       // 0: superpixel guide at x1, 1: global guide at x2, -1: none yet
  int sp = -1;          // fuzzy superpixel of this pixel sample (drawn once, at x1)
  Vec3 x;               // position
  int64_t own = -1;     // its voxel
  bool record = false;  // the vertex after it records its NEE for learning (x1)
};

// The BSDF sample's side of that MIS, carried to the vertex after a guided one.
struct AfterGuided {
  bool active = false;
  float p_bsdf = 0;                 // BSDF pdf of the continuation direction
  bool singular = false;            // a delta lobe drew it: the guide could not have
  bool passed_transparent = false;  // the ray passed a transparent surface (a guided ray cannot)
  float emit_scale = 1;             // weight of the emission the next BSDF ray finds (completes D)
};

// Guided vertices: x1, and x2 after a guided x1 with second_bounce; only where every lobe's next
// bounce is within the limits, so that D(y) is the same quantity for both techniques; never for
// delta or transmissive BSDFs.
bool is_guided_vertex(const RenderSettings& s, const PathState& ps, const GuidedVertex& gv, const Bsdf& bsdf) {
  return (ps.bounce == 0 || (ps.bounce == 1 && s.guide.second_bounce && gv.level == 0)) && bsdf.has_non_singular() &&
         !bsdf.has_transmission() && ps.bounce + 1 <= s.max_bounces && ps.n_diffuse + 1 <= s.diffuse_bounces &&
         ps.n_glossy + 1 <= s.glossy_bounces;
}

// The BSDF sample's MIS weight for D(y) at its hit y. The guided technique rejects transparent y
// (and cannot see past them), so its pdf is 0 there.
float bsdf_side_weight(const Scene& scene, const Guide& guide, const GuidedVertex& gv, const AfterGuided& ag,
                       const SurfacePoint& y, const Vec3& d, bool balance, PathAux* aux) {
  float pg = 0;
  if (!ag.singular && guide.ready() && !ag.passed_transparent && !scene.material(y.material).transparent()) {
    if (aux) ++aux->work.guide_evals;
    pg = gv.level == 0 ? guide.pdf(gv.sp, gv.x, gv.own, d, y.p) : guide.pdf_global(gv.x, gv.own, d, y.p);
  }
  if (aux && gv.level == 0) {
    aux->guide_pdf = pg;
    aux->bounce_voxel = guide.voxel(y.p);
  }
  return ag.singular ? 1.0f : mis_weight(ag.p_bsdf, pg, balance);
}

// The guided sample at gv, accepted only if its first hit lies in the voxel it aimed at: its
// MIS-weighted estimate of D, f D w / p_guide (times the path throughput by the caller).
Color guided_direct(const Scene& scene, const Guide& guide, const GuidedVertex& gv, int bounce, const SurfacePoint& sp,
                    const Bsdf& bsdf, const Vec3& wo, Rng& rng, bool balance, PathAux* aux) {
  float u_c = rng.uniform(), u_v = rng.uniform(), u_f = rng.uniform();
  Vec2 ug = rng.uniform2();
  Vec3 wg;
  int64_t target;
  float pg;
  bool ok = guide.ready() &&
            (bounce == 0 ? (gv.sp >= 0 && guide.sample(gv.sp, gv.x, gv.own, u_c, u_v, u_f, ug, &wg, &target, &pg))
                         : guide.sample_global(gv.x, gv.own, u_v, u_f, ug, &wg, &target, &pg));
  if (aux && guide.ready()) ++aux->work.guide_evals;
  if (!ok) return Color(0);
  if (aux && bounce == 0) ++aux->guided_attempts;
  float pb;
  Color f = bsdf.eval(wo, wg, &pb);
  if (is_black(f)) return Color(0);
  if (aux) ++aux->work.rays;
  Hit hg;
  if (!scene.intersect(Ray{offset_ray_origin(gv.x, sp.ng, wg), wg}, &hg)) return Color(0);
  SurfacePoint sy = scene.surface(hg, wg);
  if (guide.voxel(sy.p) != target || scene.material(sy.material).transparent()) return Color(0);
  if (aux && bounce == 0) ++aux->guided_accepts;
  Bsdf by;
  surface_bsdf(scene, sy, -wg, &by);
  return f * direct_light_mis(scene, sy, by, -wg, rng) * (mis_weight(pg, pb, balance) / pg);
}

}  // namespace

PathResult trace_path(const Scene& scene, const RenderSettings& s, const Ray& camera_ray, Rng& rng, PathAux* aux,
                      const GuideContext& gc) {
  if (gc.guide && gc.guide->path_mode()) return trace_path_guided(scene, s, camera_ray, rng, aux, gc);
  PathResult res;
  PathState ps(camera_ray);
  Guide* guide = gc.guide;
  const bool balance = s.guide.balance_heuristic;
  GuidedVertex gv;
  AfterGuided ag;
  auto mis_emitter = [&](int li, float t) { return ag.emit_scale * ps.emitter_weight(scene, li, t); };

  for (;;) {
    Hit h;
    bool hit = scene.intersect(ps.ray, &h);
    if (aux) ++aux->work.rays;
    const bool transparent_bg = ps.camera_ray() && s.film_transparent;
    res.L +=
        ps.beta * emission_along_ray(scene, ps.ray, hit ? h.t : kInf, ps.camera_ray(), !transparent_bg, mis_emitter);
    if (!hit) {
      if (transparent_bg) res.alpha = 0;
      break;
    }
    const Vec3 d = ps.ray.d, wo = -d;
    SurfacePoint sp_hit = scene.surface(h, d);
    Bsdf bsdf;
    Shaded sh;
    shade_surface(scene, sp_hit, wo, &bsdf, &sh);
    if (!is_black(sh.emission)) res.L += ps.beta * sh.emission * mis_emitter(sp_hit.light, h.t);

    if (pass_through(sh.transparency, rng, &ps.beta)) {
      if (!ps.pass(sp_hit, h.t)) break;
      ag.passed_transparent = true;
      continue;
    }

    const float w_direct = ag.active ? bsdf_side_weight(scene, *guide, gv, ag, sp_hit, d, balance, aux) : 1.0f;
    ag.emit_scale = 1;
    if (ps.terminal) break;
    if (ps.bounce == 0 && aux) {
      aux->hit = true;
      aux->normal = sh.front ? sp_hit.ns : -sp_hit.ns;
      aux->albedo = bsdf.albedo();
      if (guide) aux->importance = guide->importance_of(guide->voxel(sp_hit.p));
    }
    if (bsdf.empty()) break;

    if (!roulette_survives(s, ps.bounce, ps.beta, rng)) break;

    // Next-event estimation (at the vertex after a guided one it is part of D, weighted by w_b).
    Color nee = direct_light_nee(scene, sp_hit, bsdf, wo, rng);
    res.L += ps.beta * nee * w_direct;
    if (ag.active) {
      ag.emit_scale = w_direct;  // the emission the next BSDF ray finds completes D(y)
      if (gv.record) {
        if (aux) ++aux->work.records;
        Vec3 ny = sh.front ? sp_hit.ng : -sp_hit.ng;
        guide->record(gc.tile, Injection{guide->voxel(sp_hit.p), max_comp(nee), sp_hit.p, ny});
      }
    }
    ag.active = false;
    gv.record = false;

    const bool guided_here = guide && is_guided_vertex(s, ps, gv, bsdf);
    if (guided_here) {
      gv.level = ps.bounce;
      gv.x = sp_hit.p;
      gv.own = guide->voxel(gv.x);
      gv.record = ps.bounce == 0 && guide->records_injections();
      if (ps.bounce == 0) gv.sp = guide->ready() ? guide->choose_superpixel(gc.pixel, rng.uniform()) : -1;
      res.L += ps.beta * guided_direct(scene, *guide, gv, ps.bounce, sp_hit, bsdf, wo, rng, balance, aux);
    }

    // Continue the path by sampling the BSDF.
    BsdfSample bs;
    float u_lobe = rng.uniform();
    Vec2 u2 = rng.uniform2();
    if (!bsdf.sample(wo, u_lobe, u2, &bs)) break;
    ps.beta *= bs.weight;
    if (!is_finite(ps.beta) || is_black(ps.beta)) break;
    ps.scatter(s, sp_hit, bs.wi, bs.flags, bs.pdf);
    ag.passed_transparent = false;
    if (guided_here) {
      ag.active = true;
      ag.p_bsdf = bs.pdf;
      ag.singular = ps.prev_singular;
    }
  }
  return res;
}

}  // namespace vxpg
