// Light tree: many-light selection for next-event estimation. A binary tree over the finite
// lights (area, sphere, spot, emissive triangles); each node bounds its lights' positions, total
// power and emission directions. From a shading point (p, n) the sampler descends from the root,
// choosing each child in proportion to an importance that is an upper-bound style estimate of
// what the child's lights can deliver there: power / distance², times the cosines of the best
// case angle towards the emitters and at the receiver. Cycles and pbrt-v4 (BVHLightSampler) do
// the same; this file keeps only the parts that pay for our light types.
//
// Zero importance is given only where no light below the node can reach p (behind one-sided
// emitters, outside spot cones), so skipping such nodes keeps NEE unbiased; pmf() walks the
// light's recorded root-to-leaf path and repeats the sampler's choices, so the value MIS uses is
// the probability with which sample() picks that light from the same (p, n).
#pragma once
#include <cstdint>
#include <vector>
#include "math.h"

namespace vxpg {

struct Light;

// What a node knows of its lights: where they are, their power, and the cone of directions in
// which they emit (axis w; every emitter normal within theta_o of w, each emitting up to
// theta_e away from its normal).
struct LightBounds {
  Vec3 lo{kInf}, hi{-kInf};
  float phi = 0;
  Vec3 w{0, 0, 1};
  float cos_o = 1, cos_e = 1;
  bool two_sided = false;
};

// The form of a node's bounds the sampler reads on every NEE: bounding sphere and sin(theta_o)
// precomputed, since importance() runs twice per tree level per shading point.
struct LightCone {
  Vec3 c;        // bounding sphere centre
  float r2 = 0;  // and squared radius
  Vec3 w{0, 0, 1};
  float phi = 0, cos_o = 1, sin_o = 0, cos_e = 1;
  bool two_sided = false;

  explicit LightCone(const LightBounds& b = {});
  // Importance at p with receiver normal n (n = 0: no receiver cosine, e.g. volumes).
  float importance(const Vec3& p, const Vec3& n) const;
};

LightBounds light_bounds(const Light& l);                       // of one finite light
LightBounds merge(const LightBounds& a, const LightBounds& b);  // of their union

class LightTree {
 public:
  // Build over lights[ids] (finite lights with positive power only).
  void build(const std::vector<Light>& lights, const std::vector<int>& ids);
  bool empty() const { return nodes_.empty(); }
  // A light index drawn from (p, n) with its probability in *pmf; -1 if no light can reach p.
  int sample(float u, const Vec3& p, const Vec3& n, float* pmf) const;
  // Probability that sample() returns light `light` from (p, n); 0 for lights not in the tree.
  float pmf(const Vec3& p, const Vec3& n, int light) const;
  int depth() const { return depth_; }
  size_t size() const { return nodes_.size(); }

 private:
  struct Node {
    LightCone cone;
    int second = -1;  // interior: index of the second child (the first follows the node)
    int light = -1;   // leaf: the light index
  };
  // nb: each node's full bounds, merged bottom-up during the build only (the cones come from them).
  int build_node(const std::vector<LightBounds>& lb, std::vector<int>& ids, int begin, int end, int depth,
                 uint64_t trail, std::vector<LightBounds>& nb);
  std::vector<Node> nodes_;
  std::vector<uint64_t> trail_;  // per light: bit k = 1 where the path takes the second child at depth k
  std::vector<int8_t> leaf_depth_;
  int depth_ = 0;
};

}  // namespace vxpg
