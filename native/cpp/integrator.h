// Unidirectional path tracer: NEE with MIS (power heuristic) for every light, Russian roulette
// and Cycles-style bounce limits (NEE at bounces 0..N, emission reached up to bounce N+1).
// With a Guide, the first bounce (and optionally the second) combines the BSDF sample with a
// VXPG guided sample by MIS for the reflected direct light D(y); see integrator.cpp.
#pragma once
#include "adaptive_sampling.h"
#include "guiding/guide.h"
#include "rng.h"
#include "scene.h"
#include "shading.h"

namespace vxpg {

enum class SamplingPattern : uint8_t {
  SobolBurley,  // Owen-scrambled Sobol' in 2D groups (sobol.h), Cycles' default pattern
  Random,       // independent PCG32 numbers
};

enum class RouletteRule : uint8_t {
  Cycles,      // survive with q = min(sqrt(max beta), 1): Cycles' rule, kept for parity tests
  Throughput,  // survive with q = min(max beta, 0.95): Mitsuba 3's rule (no eta^2: opaque paths)
};

struct RenderSettings {
  SamplingPattern sampling_pattern = SamplingPattern::SobolBurley;
  RouletteRule roulette = RouletteRule::Cycles;
  int roulette_depth = 2;  // first bounce at which Russian roulette may end a path (docs/light-sampling.md)
  int max_bounces = 12, diffuse_bounces = 4, glossy_bounces = 4, transmission_bounces = 12;
  bool film_transparent = false;
  uint64_t seed = 0;
  int filter_type = 1;  // 0 box, 1 Blackman-Harris
  float filter_width = 1.5f;
  GuideSettings guide;
  AdaptiveSamplingSettings adaptive;
};

struct PathAux {  // first-hit data for the denoising / data / guiding debug passes
  bool hit = false;
  Vec3 normal;  // world space shading normal, facing the camera ray
  Color albedo{0};
  int64_t bounce_voxel = -1;  // voxel of the first BSDF bounce's hit
  float guide_pdf = 0;        // guide pdf of the first-bounce BSDF direction
  int guided_attempts = 0, guided_accepts = 0;
  float importance = 0;  // E_v of the primary hit's voxel
  int64_t region = -1;   // PATH estimator: source region of the primary hit
  PassWork work;         // rays and guide queries of this path (the adaptive trial's cost)
};

struct PathResult {
  Color L{0};
  float alpha = 1;
};

struct GuideContext {
  Guide* guide = nullptr;  // nullptr: plain path tracing
  size_t pixel = 0;
  int tile = 0;
};

// Dispatches to trace_path_guided for the PATH estimator.
PathResult trace_path(const Scene& scene, const RenderSettings& s, const Ray& camera_ray, Rng& rng, PathAux* aux,
                      const GuideContext& gc = GuideContext());
// The PATH estimator (integrator_guided.cpp): BSDF / region-guide mixture at every vertex.
PathResult trace_path_guided(const Scene& scene, const RenderSettings& s, const Ray& camera_ray, Rng& rng, PathAux* aux,
                             const GuideContext& gc);

// Russian roulette at a vertex of bounce `bounce`: false ends the path; a surviving path's
// throughput is divided by its survival probability, so the estimate stays unbiased.
inline bool roulette_survives(const RenderSettings& s, int bounce, Color& beta, Rng& rng) {
  if (bounce < s.roulette_depth) return true;
  const float m = std::max(0.0f, max_comp(beta));
  const float q = s.roulette == RouletteRule::Cycles ? std::min(std::sqrt(m), 1.0f) : std::min(m, 0.95f);
  if (!(rng.uniform() < q)) return false;
  beta = beta / q;
  return true;
}

// MIS weight of technique a against b; written as 1 / (1 + (b/a)^k) so extreme pdfs neither
// underflow nor overflow.
inline float mis_weight(float a, float b, bool balance) {
  if (!(a > 0)) return 0.0f;
  if (!(b > 0)) return 1.0f;
  float r = b / a;
  if (std::isinf(r)) return 0.0f;
  return balance ? 1.0f / (1.0f + r) : 1.0f / (1.0f + r * r);
}

}  // namespace vxpg
