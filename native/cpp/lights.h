// Light sources: Blender's point (sphere), spot, sun, area (rectangle / ellipse), the world
// background, and emissive triangles. Every light can be sampled from a shading point (NEE)
// and returns the solid-angle pdf for MIS when a BSDF ray reaches it.
#pragma once
#include <vector>
#include "envmap.h"
#include "light_tree.h"
#include "math.h"
#include "sampling.h"

namespace vxpg {

enum class LightType : uint8_t { Point, Spot, Sun, Rect, Ellipse, World, Triangle };

struct Light {
  LightType type = LightType::Point;
  Color L{0};           // radiance (intensity [W/sr] for zero-radius point/spot, irradiance for a delta sun)
  Vec3 pos;             // centre
  Vec3 axis_u, axis_v;  // area: half-extent vectors; triangle: edges p1-p0, p2-p0
  Vec3 n{0, 0, 1};      // area/triangle: emitting normal; sun: direction towards the sun; spot: axis
  float radius = 0, area = 0;
  float cos_spread = -1;  // sun: cos of the half angle
  float spot_cos = -1, spot_smooth = 0;
  Color L_back{0};             // triangle: radiance of the back side
  int sides = 1;               // triangle: emission sampling sides mask (1 front, 2 back)
  float power = 0;             // importance for light selection
  bool visible_camera = true;  // Blender's object ray visibility for camera rays
  // World: an HDRI (owned by the Scene) whose radiance is L * env->eval(d) and which is sampled
  // by its own importance; nullptr: the constant colour L, sampled uniformly.
  const EnvMap* env = nullptr;
  bool delta() const {
    return ((type == LightType::Point || type == LightType::Spot) && radius <= 0) ||
           (type == LightType::Sun && cos_spread >= 1.0f);
  }
  bool infinite() const { return type == LightType::Sun || type == LightType::World; }
};

struct LightSample {
  Vec3 wi;
  float dist = kInf;  // distance to the sampled point (kInf for infinite lights)
  Color Le{0};
  float pdf = 0;  // solid angle, excluding light selection; 1 for delta lights
  bool delta = false;
};

// Sample light l from point p. Returns false if it cannot contribute.
bool sample_light(const Light& l, const Vec3& p, Vec2 u, LightSample* s);
// pdf (solid angle, no selection) of sampling direction wi from p towards light l, with the
// emitter reached at distance t; 0 if the light would not sample it.
float light_pdf(const Light& l, const Vec3& p, const Vec3& wi, float t);
// Radiance seen along a ray that reaches analytic light l at distance t (0 if it misses).
Color light_emitted(const Light& l, const Vec3& o, const Vec3& d, float t);
// Ray/analytic-light intersection (sphere, rectangle, ellipse). Returns hit distance or kInf.
float intersect_light(const Light& l, const Vec3& o, const Vec3& d);
// Radiance of an infinite light (world / sun disc) in direction d.
Color infinite_emitted(const Light& l, const Vec3& d);
float spot_attenuation(const Light& l, const Vec3& dir_from_light);

// Light selection for NEE. Infinite lights (world, sun) are picked by power; the finite ones
// either by a light tree (light_tree.h: power, distance and orientation seen from the shading
// point, Cycles' default) or, with the tree off, by power alone (pbrt's PowerLightSampler).
// (p, n) is the shading point and its normal; n = 0 drops the receiver cosine.
class LightSampler {
 public:
  void build(const std::vector<Light>& lights, bool use_tree);
  int sample(float u, const Vec3& p, const Vec3& n, float* pmf) const;
  float pmf(const Vec3& p, const Vec3& n, int i) const;
  bool empty() const { return cdf_.empty(); }
  const LightTree& tree() const { return tree_; }

 private:
  // Power distribution over entries: lights outside the tree, and the tree itself as one entry.
  std::vector<int> entry_;  // light index, or -1 for the tree
  std::vector<float> cdf_;
  std::vector<float> pmf_;  // per light: its entry's probability (lights outside the tree)
  std::vector<uint8_t> in_tree_;
  float p_tree_ = 0;
  LightTree tree_;
};

}  // namespace vxpg
