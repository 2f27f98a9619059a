// Unidirectional path tracer: NEE with MIS (power heuristic) for every light, Russian roulette
// and Cycles-style bounce limits (NEE at bounces 0..N, emission reached up to bounce N+1).
#pragma once
#include "rng.h"
#include "scene.h"

namespace vxpg {

struct RenderSettings {
  int max_bounces = 12, diffuse_bounces = 4, glossy_bounces = 4, transmission_bounces = 12;
  bool film_transparent = false;
  uint64_t seed = 0;
  int filter_type = 1;  // 0 box, 1 Blackman-Harris
  float filter_width = 1.5f;
};

struct PathAux {     // first-hit data for the denoising / data passes
  bool hit = false;
  Vec3 normal;       // world space shading normal, facing the camera ray
  Color albedo{0};
};

struct PathResult {
  Color L{0};
  float alpha = 1;
};

PathResult trace_path(const Scene& scene, const RenderSettings& s, Vec3 o, Vec3 d, float tmin, float tmax, Rng& rng,
                      PathAux* aux);

// Offset a ray origin off the surface to the side of the new direction.
inline Vec3 offset_ray_origin(const Vec3& p, const Vec3& ng, const Vec3& w) {
  float scale = 1e-5f * (1 + std::max(std::fabs(p.x), std::max(std::fabs(p.y), std::fabs(p.z))));
  return p + ng * (dot(w, ng) > 0 ? scale : -scale);
}

}  // namespace vxpg
