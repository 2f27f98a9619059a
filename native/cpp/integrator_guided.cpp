// The PATH guiding estimator: at every guidable vertex (non-delta, no transmission lobe) the path
// continues from a one-sample MIS mixture of the BSDF (probability c) and the region guide
// (guiding/region_guide.h). The throughput is f·cos / p_mix with
//   p_mix(w) = c p_bsdf(w) + (1 - c) p_guide(w),
// p_guide being the guide's defective density, which depends on the first opaque hit of w; so the
// update waits until the continuation ray is traced (PendingContinuation). A guided draw whose hit
// is not in its target voxel ends the path: E = Σ_t c_t ∫ p_t f L / p_mix = ∫ f L wherever
// c p_bsdf > 0, unbiased. Light MIS at the vertex and for emission the continuation reaches uses
// the mixture pdf as the "BSDF side" (for emissive meshes with the guide term of the emitter's
// voxel; analytic lights are not geometry the guide aims at, so their weights use c p_bsdf: any
// partition of unity evaluated identically by both techniques is unbiased).
// Learning: after the path ends, each continuation records (f·cos/p)·L_i = ΔL / β into its region.
#include "path_state.h"

namespace vxpg {
namespace {

constexpr int kMaxRecorded = 64;

bool guidable(const Bsdf& b) { return b.has_non_singular() && !b.has_transmission(); }

// The mixture at one vertex: BSDF (probability c) and a guide, which is the vertex's region table
// or, at the primary vertex with guiding_primary_tables = SUPERPIXEL, the paper's superpixel
// distribution (conditioned on the superpixel drawn for this path sample).
struct MixVertex {
  int table = -1;  // region table
  int sp = -1;     // superpixel (primary vertex only)
  float c = 1;     // BSDF selection probability
  Vec3 x;
  int64_t own = -1;

  bool guided() const { return table >= 0 || sp >= 0; }
  float guide_pdf(const Guide& G, const Vec3& w, int64_t cell) const {
    if (sp >= 0) return G.pdf_cell(sp, x, own, w, cell);
    return table >= 0 ? G.regions().pdf(table, x, own, w, cell) : 0.0f;
  }
  // Continuation-technique pdf of direction w whose first opaque hit lies in `cell`.
  float pdf(const Guide& G, float p_bsdf, const Vec3& w, int64_t cell) const {
    if (!guided()) return p_bsdf;
    return c * p_bsdf + (1 - c) * guide_pdf(G, w, cell);
  }
};

// A continuation whose throughput update waits for its ray's hit.
struct PendingContinuation {
  bool active = false, guided = false;
  int64_t target = -1;  // guided draws: the voxel aimed at
  float p_guide = 0;    // guided draws: the guide pdf of the drawn direction (= pdf() if accepted)
  Color f{0};           // f·cos at the direction
  float p_bsdf = 0;
  int bounce = 0;   // index of the vertex it leaves from (statistics)
  int record = -1;  // its learning record, if any
};

struct LearningRecord {
  int64_t region, cell, target;
  Color beta;                // throughput at the vertex, before f·cos/p
  Color L_mark;              // radiance gathered before the continuation's contributions
  float c, p_bsdf, p_guide;  // the mixture that drew it (for learning c)
  float weight;              // 1 / recording probability
};

// A path's learning records, in uninitialised storage (no per-path clearing of kMaxRecorded).
class LearningRecords {
 public:
  LearningRecords() {}  // user-provided: value-initialisation must not zero the slots
  // A record for a continuation from `region` with throughput beta, kept with probability p_rec
  // (then weighted 1 / p_rec); -1 if not kept.
  int add(Rng& rng, int64_t region, const Color& beta, float p_rec) {
    if (n_ >= kMaxRecorded || !(p_rec >= 1 || rng.uniform() < p_rec)) return -1;
    slot_[n_].r = LearningRecord{region, -1, -1, beta, Color(0), 1, 0, 0, 1 / p_rec};
    return n_++;
  }
  LearningRecord& operator[](int i) { return slot_[i].r; }
  // After the path: what each continuation brought back, per unit throughput at its vertex.
  void learn(Guide& G, int tile, const Color& L, PathAux* aux) {
    for (int i = 0; i < n_; ++i) {
      const LearningRecord& r = slot_[i].r;
      if (r.cell < 0) continue;
      Color dL = L - r.L_mark;
      float v = 0;
      for (int k = 0; k < 3; ++k)
        if (r.beta[k] > 0) v = std::max(v, dL[k] / r.beta[k]);
      if (!(v > 0 && std::isfinite(v))) continue;
      if (aux) ++aux->work.records;
      G.record_path(tile, PathRecord{int32_t(r.region), int32_t(r.cell), int32_t(r.target), v, r.c, r.p_bsdf, r.p_guide,
                                     r.weight});
    }
  }

 private:
  union Slot {
    LearningRecord r;
    Slot() {}
  } slot_[kMaxRecorded];
  int n_ = 0;
};

// The guiding state of one path: the vertex its ray left (prev), the continuation waiting for
// that ray's hit, and the learning records; one method per step of a vertex.
struct GuidedPath {
  const Scene& scene;
  const RenderSettings& s;
  Guide& G;
  const RegionGuide& R;
  PathGuideCounts& counts;
  PathAux* aux;
  MixVertex prev;  // the vertex the current ray left
  PendingContinuation pend;
  LearningRecords rec;

  // The voxel whose guide mass counts for a light point in the MIS weights: an emissive mesh's
  // own voxel (it is geometry the guide can aim at); none for analytic and infinite lights, which
  // are not geometry (the same rule for NEE and emission: the weights partition unity).
  int64_t light_cell(const Light& l, const Vec3& y, float dist) const {
    return l.type == LightType::Triangle && dist < kInf ? G.voxel(y) : -1;
  }

  // MIS weight of emission from light li found t along the path's ray, against prev's mixture.
  float emitter_weight(const PathState& ps, int li, float t) const {
    if (ps.prev_singular || li < 0) return 1.0f;
    float tt = t + ps.t_acc;
    const Vec3& dir = ps.ray.d;
    int64_t cell = prev.guided() ? light_cell(scene.lights()[li], ps.prev_p + dir * tt, tt) : -1;
    if (aux && cell >= 0) ++aux->work.guide_evals;
    return emitter_mis(scene, li, ps.prev_p, ps.prev_n, dir, tt, prev.pdf(G, ps.prev_pdf, dir, cell), false);
  }

  // The pending continuation, now that its ray's hit is known: the throughput update with the
  // mixture pdf, and its learning record's mixture. false: the path ends (a guided draw whose
  // hit is not in its target voxel, or a zero mixture pdf).
  bool resolve(PathState& ps, bool hit, const SurfacePoint& sp_hit, const Color& L) {
    pend.active = false;
    bool opaque = hit && !scene.material(sp_hit.material).transparent();
    int64_t cell = opaque ? G.voxel(sp_hit.p) : -1;
    if (pend.guided) {
      int b = std::min(pend.bounce, kStatBounces - 1);
      ++counts.attempts[b];
      if (aux) ++aux->guided_attempts;
      if (cell < 0 || cell != pend.target) return false;  // rejected: the defective density ends the path
      ++counts.accepts[b];
      if (aux) ++aux->guided_accepts;
    }
    // An accepted draw's guide pdf is the one sample() returned (same faces, same voxel).
    if (aux && !pend.guided && prev.guided()) ++aux->work.guide_evals;
    float p_guide = pend.guided ? pend.p_guide : prev.guide_pdf(G, ps.ray.d, cell);
    float p_mix = prev.guided() ? prev.c * pend.p_bsdf + (1 - prev.c) * p_guide : pend.p_bsdf;
    if (aux && pend.bounce == 0) {
      aux->bounce_voxel = cell;
      aux->guide_pdf = p_guide;
    }
    if (!(p_mix > 0)) return false;
    if (pend.record >= 0) {
      LearningRecord& lr = rec[pend.record];
      lr.cell = cell;
      lr.target = cell >= 0 ? R.coarse_key(sp_hit.p) : -1;
      lr.L_mark = L;
      lr.c = prev.sp >= 0 ? 1.0f : prev.c;  // a superpixel draw is no evidence for the region's c
      lr.p_bsdf = pend.p_bsdf;
      lr.p_guide = p_guide;
    }
    ps.beta *= pend.f / p_mix;
    return is_finite(ps.beta) && !is_black(ps.beta);
  }

  // This vertex's mixture: guided only where its region has learned a table (at the primary
  // vertex with SUPERPIXEL tables, the paper's superpixel distribution with a fixed c).
  MixVertex mixture_at(const PathState& ps, const SurfacePoint& sp_hit, int64_t region, size_t pixel, Rng& rng) {
    MixVertex here;
    here.x = sp_hit.p;
    here.own = G.voxel(sp_hit.p);
    here.table = G.ready() && region >= 0 ? R.table(region) : -1;
    if (aux && region >= 0) ++aux->work.guide_evals;  // the region's table lookup
    here.c = here.table >= 0 ? R.bsdf_fraction(here.table) : 1.0f;
    if (here.c >= 1) here.table = -1;  // the guide is off in this region
    if (ps.bounce == 0 && region >= 0 && G.primary_superpixels()) {
      here.table = -1;
      here.sp = G.choose_superpixel(pixel, rng.uniform());
      here.c = here.sp >= 0 ? s.guide.bsdf_fraction : 1.0f;
    }
    return here;
  }

  // The continuation from `here`: the guide with probability 1 - c, else the BSDF. Sets pend (or,
  // for a delta lobe, updates the throughput at once); false: the path ends.
  bool draw_continuation(PathState& ps, const MixVertex& here, const Bsdf& bsdf, const Vec3& wo, Rng& rng, Vec3* wi,
                         uint32_t* flags) {
    float u_sel = rng.uniform(), u_lobe = rng.uniform();
    Vec2 u2 = rng.uniform2();
    pend = PendingContinuation();
    pend.bounce = ps.bounce;
    if (here.guided() && u_sel >= here.c) {
      ++counts.guided;
      if (aux) ++aux->work.guide_evals;
      float u_f = rng.uniform();
      Vec2 ug = rng.uniform2();
      bool drawn =
          here.sp >= 0
              ? G.sample(here.sp, here.x, here.own, u_lobe, rng.uniform(), u_f, ug, wi, &pend.target, &pend.p_guide)
              : R.sample(here.table, here.x, here.own, u_lobe, u_f, ug, wi, &pend.target, &pend.p_guide);
      Color f = drawn ? bsdf.eval(wo, *wi, &pend.p_bsdf) : Color(0);
      *flags = drawn ? bsdf.label(wo, *wi, u2.x) : 0;
      if (is_black(f) || *flags == 0) {  // a draw behind the surface or a failed one: zero, path ends
        ++counts.attempts[std::min(ps.bounce, kStatBounces - 1)];
        if (aux) ++aux->guided_attempts;
        return false;
      }
      pend.active = pend.guided = true;
      pend.f = f;
      return true;
    }
    BsdfSample bs;
    if (!bsdf.sample(wo, u_lobe, u2, &bs)) return false;
    *wi = bs.wi;
    *flags = bs.flags;
    if (bs.flags & kLobeSingular) {
      ps.beta *= bs.weight / here.c;  // the guide has no density on a delta direction
      return is_finite(ps.beta) && !is_black(ps.beta);
    }
    pend.active = true;
    pend.f = bs.weight * bs.pdf;
    pend.p_bsdf = bs.pdf;
    return true;
  }
};

}  // namespace

PathResult trace_path_guided(const Scene& scene, const RenderSettings& s, const Ray& camera_ray, Rng& rng, PathAux* aux,
                             const GuideContext& gc) {
  Guide& G = *gc.guide;
  const RegionGuide& R = G.regions();
  GuidedPath gp{scene, s, G, R, G.tile_counts(gc.tile), aux, MixVertex(), PendingContinuation(), LearningRecords()};
  PathResult res;
  PathState ps(camera_ray);
  auto mis_emitter = [&](int li, float t) { return gp.emitter_weight(ps, li, t); };

  for (;;) {
    Hit h;
    bool hit = scene.intersect(ps.ray, &h);
    if (aux) ++aux->work.rays;
    SurfacePoint sp_hit;
    if (hit) sp_hit = scene.surface(h, ps.ray.d);
    if (gp.pend.active && !gp.resolve(ps, hit, sp_hit, res.L)) break;
    const bool transparent_bg = ps.camera_ray() && s.film_transparent;
    res.L +=
        ps.beta * emission_along_ray(scene, ps.ray, hit ? h.t : kInf, ps.camera_ray(), !transparent_bg, mis_emitter);
    if (!hit) {
      if (transparent_bg) res.alpha = 0;
      break;
    }
    const Vec3 wo = -ps.ray.d;
    Bsdf bsdf;
    Shaded sh;
    shade_surface(scene, sp_hit, wo, &bsdf, &sh);
    if (!is_black(sh.emission)) res.L += ps.beta * sh.emission * mis_emitter(sp_hit.light, h.t);

    if (pass_through(sh.transparency, rng, &ps.beta)) {
      if (!ps.pass(sp_hit, h.t)) break;
      continue;
    }
    if (ps.terminal) break;
    const Vec3 n_face = sh.front ? sp_hit.ng : -sp_hit.ng;
    if (ps.bounce == 0 && aux) {
      aux->hit = true;
      aux->normal = sh.front ? sp_hit.ns : -sp_hit.ns;
      aux->albedo = bsdf.albedo();
      aux->region = R.region_key(sp_hit.p, n_face);
    }
    if (bsdf.empty()) break;

    if (!roulette_survives(s, ps.bounce, ps.beta, rng)) break;

    // Not at the last vertex before the bounce limit: its continuation only collects emission,
    // which NEE already samples better.
    const bool last = ps.bounce + 1 > s.max_bounces;
    const int64_t region = guidable(bsdf) && !last ? R.region_key(sp_hit.p, n_face) : -1;
    const MixVertex here = gp.mixture_at(ps, sp_hit, region, gc.pixel, rng);

    Color nee =
        direct_light_nee(scene, sp_hit, bsdf, wo, rng, [&](float pb, const Vec3& wi, float dist, const Light& l) {
          int64_t cell = gp.light_cell(l, here.x + wi * dist, dist);
          if (aux && here.guided() && cell >= 0) ++aux->work.guide_evals;
          return here.pdf(G, pb, wi, cell);
        });
    res.L += ps.beta * nee;
    // Vertex 1's direct light feeds the superpixel tables (the paper's injection, any technique).
    if (ps.bounce == 1 && G.primary_superpixels() && G.records_injections()) {
      if (aux) ++aux->work.records;
      G.record(gc.tile, Injection{G.voxel(sp_hit.p), max_comp(nee), sp_hit.p, n_face});
    }

    Vec3 wi;
    uint32_t flags;
    if (!gp.draw_continuation(ps, here, bsdf, wo, rng, &wi, &flags)) break;
    if (region >= 0) ++gp.counts.continuations;
    if (gp.pend.active && region >= 0)
      gp.pend.record = gp.rec.add(rng, region, ps.beta, R.record_probability(G.ready() ? R.table(region) : -1));
    ps.scatter(s, sp_hit, wi, flags, gp.pend.p_bsdf);
    gp.prev = here;
  }
  gp.rec.learn(G, gc.tile, res.L, aux);
  return res;
}

}  // namespace vxpg
