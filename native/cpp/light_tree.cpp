#include "light_tree.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include "lights.h"

namespace vxpg {

namespace {

// cos(max(0, a - b)) from the cosines and sines of angles a, b in [0, pi].
inline float cos_sub_clamped(float cos_a, float sin_a, float cos_b, float sin_b) {
  return cos_a > cos_b ? 1.0f : cos_a * cos_b + sin_a * sin_b;
}
inline float sin_sub_clamped(float cos_a, float sin_a, float cos_b, float sin_b) {
  return cos_a > cos_b ? 0.0f : sin_a * cos_b - cos_a * sin_b;
}

// Rotate unit vector a towards unit vector b (not parallel) by angle t.
inline Vec3 rotate_towards(const Vec3& a, const Vec3& b, float t) {
  Vec3 k = cross(a, b);
  float kl = length(k);
  Vec3 perp = cross(k / kl, a);
  return normalize(a * std::cos(t) + perp * std::sin(t));
}

// Solid-angle measure of the emission of a node, for the split cost: the cone of normals
// widened by the emission spread (pbrt-v4's M_Omega).
float orientation_measure(const LightBounds& b) {
  const float th_o = std::acos(std::clamp(b.cos_o, -1.0f, 1.0f));
  const float th_e = std::acos(std::clamp(b.cos_e, -1.0f, 1.0f));
  const float th_w = std::min(th_o + th_e, kPi);
  const float sin_o = safe_sqrt(1 - b.cos_o * b.cos_o);
  return 2 * kPi * (1 - b.cos_o) +
         kPi / 2 * (2 * th_w * sin_o - std::cos(th_o - 2 * th_w) - 2 * th_o * sin_o + b.cos_o);
}

float surface_area(const LightBounds& b) {
  Vec3 d = vmax(b.hi - b.lo, Vec3(0));
  return 2 * (d.x * d.y + d.y * d.z + d.z * d.x);
}

}  // namespace

LightCone::LightCone(const LightBounds& b)
    : w(b.w),
      phi(b.phi),
      cos_o(b.cos_o),
      sin_o(safe_sqrt(1 - b.cos_o * b.cos_o)),
      cos_e(b.cos_e),
      two_sided(b.two_sided) {
  if (b.phi > 0) {
    c = (b.lo + b.hi) * 0.5f;
    r2 = 0.25f * dot(b.hi - b.lo, b.hi - b.lo);
  }
}

float LightCone::importance(const Vec3& p, const Vec3& n) const {
  if (!(phi > 0)) return 0;
  Vec3 to_p = p - c;
  const float dist2 = dot(to_p, to_p);
  // Half angle of the bounding sphere seen from p (everything when p is inside it).
  float cos_b = -1, sin_b = 0;
  if (dist2 > r2) {
    const float sin2 = r2 / dist2;
    sin_b = std::sqrt(sin2);
    cos_b = safe_sqrt(1 - sin2);
  }
  const Vec3 wi = dist2 > 0 ? to_p / std::sqrt(dist2) : Vec3(0, 0, 1);  // from the lights to p
  float cos_w = dot(w, wi);
  if (two_sided) cos_w = std::fabs(cos_w);
  const float sin_w = safe_sqrt(1 - cos_w * cos_w);
  // Best-case angle between an emitter normal and the direction to p.
  const float cos_x = cos_sub_clamped(cos_w, sin_w, cos_o, sin_o);
  const float sin_x = sin_sub_clamped(cos_w, sin_w, cos_o, sin_o);
  const float cos_p = cos_sub_clamped(cos_x, sin_x, cos_b, sin_b);
  if (cos_p <= cos_e) return 0;  // p is outside every emitter's emission: no light can reach it
  float imp = phi * cos_p / std::max(dist2, r2);
  if (n.x != 0 || n.y != 0 || n.z != 0) {  // best-case receiver cosine (either side: transmission)
    float cos_i = std::fabs(dot(wi, n));
    float sin_i = safe_sqrt(1 - cos_i * cos_i);
    imp *= cos_sub_clamped(cos_i, sin_i, cos_b, sin_b);
  }
  return std::max(imp, 0.0f);
}

LightBounds light_bounds(const Light& l) {
  LightBounds b;
  b.phi = std::max(0.0f, l.power);
  switch (l.type) {
    case LightType::Point:
    case LightType::Spot:
      b.lo = l.pos - Vec3(l.radius);
      b.hi = l.pos + Vec3(l.radius);
      b.w = l.type == LightType::Spot ? l.n : Vec3(0, 0, 1);
      // A spot's attenuation follows the direction from its centre: nothing outside its cone.
      b.cos_o = l.type == LightType::Spot ? std::max(-1.0f, l.spot_cos) : -1.0f;
      b.cos_e = 0;
      break;
    case LightType::Rect:
    case LightType::Ellipse:
      for (int i = 0; i < 4; ++i) {
        Vec3 q = l.pos + l.axis_u * ((i & 1) ? 1.0f : -1.0f) + l.axis_v * ((i & 2) ? 1.0f : -1.0f);
        b.lo = vmin(b.lo, q);
        b.hi = vmax(b.hi, q);
      }
      b.w = l.n;  // one-sided: emits towards +n
      b.cos_o = 1;
      b.cos_e = 0;
      break;
    case LightType::Triangle:
      for (Vec3 q : {l.pos, l.pos + l.axis_u, l.pos + l.axis_v}) {
        b.lo = vmin(b.lo, q);
        b.hi = vmax(b.hi, q);
      }
      b.two_sided = l.sides == 3;
      b.w = l.sides == 2 ? -l.n : l.n;
      b.cos_o = 1;
      b.cos_e = 0;
      break;
    default: throw std::invalid_argument("light_bounds: infinite lights are not in the light tree");
  }
  return b;
}

LightBounds merge(const LightBounds& a, const LightBounds& b) {
  if (!(a.phi > 0)) return b;
  if (!(b.phi > 0)) return a;
  LightBounds m;
  m.lo = vmin(a.lo, b.lo);
  m.hi = vmax(a.hi, b.hi);
  m.phi = a.phi + b.phi;
  m.cos_e = std::min(a.cos_e, b.cos_e);
  m.two_sided = a.two_sided || b.two_sided;
  // Smallest cone holding both normal cones.
  const float th_a = std::acos(std::clamp(a.cos_o, -1.0f, 1.0f));
  const float th_b = std::acos(std::clamp(b.cos_o, -1.0f, 1.0f));
  const float th_d = std::acos(std::clamp(dot(a.w, b.w), -1.0f, 1.0f));
  if (std::min(th_d + th_b, kPi) <= th_a) {
    m.w = a.w;
    m.cos_o = a.cos_o;
    return m;
  }
  if (std::min(th_d + th_a, kPi) <= th_b) {
    m.w = b.w;
    m.cos_o = b.cos_o;
    return m;
  }
  const float th_o = 0.5f * (th_a + th_d + th_b);
  if (th_o >= kPi || length(cross(a.w, b.w)) < 1e-6f) {
    m.w = a.w;
    m.cos_o = -1;
    return m;
  }
  m.w = rotate_towards(a.w, b.w, th_o - th_a);
  m.cos_o = std::cos(th_o);
  return m;
}

void LightTree::build(const std::vector<Light>& lights, const std::vector<int>& ids) {
  nodes_.clear();
  trail_.assign(lights.size(), 0);
  leaf_depth_.assign(lights.size(), -1);
  depth_ = 0;
  if (ids.empty()) return;
  std::vector<LightBounds> lb(lights.size());
  for (int i : ids) lb[i] = light_bounds(lights[i]);
  std::vector<int> order = ids;
  nodes_.reserve(2 * ids.size() - 1);
  std::vector<LightBounds> nb;
  nb.reserve(2 * ids.size() - 1);
  build_node(lb, order, 0, int(order.size()), 0, 0, nb);
  for (size_t i = 0; i < nodes_.size(); ++i) nodes_[i].cone = LightCone(nb[i]);
}

// Split [begin, end) by the bucketed cost of pbrt-v4's light BVH (power x orientation measure x
// surface area, the longest axis preferred); halves by count where the cost cannot tell or the
// tree grows deep (the 64-bit trails bound the depth).
int LightTree::build_node(const std::vector<LightBounds>& lb, std::vector<int>& ids, int begin, int end, int depth,
                          uint64_t trail, std::vector<LightBounds>& nb) {
  const int index = int(nodes_.size());
  nodes_.emplace_back();
  nb.emplace_back();
  depth_ = std::max(depth_, depth);
  if (end - begin == 1) {
    const int li = ids[begin];
    nb[index] = lb[li];
    nodes_[index].light = li;
    trail_[li] = trail;
    leaf_depth_[li] = int8_t(depth);
    return index;
  }
  // Boxes only here: the node's full bounds (cone included) are merged from its children's.
  LightBounds all;
  Vec3 clo(kInf), chi(-kInf);
  for (int i = begin; i < end; ++i) {
    all.lo = vmin(all.lo, lb[ids[i]].lo);
    all.hi = vmax(all.hi, lb[ids[i]].hi);
    Vec3 c = lb[ids[i]].lo * 0.5f + lb[ids[i]].hi * 0.5f;  // no overflow for lights near FLT_MAX
    clo = vmin(clo, c);
    chi = vmax(chi, c);
  }
  constexpr int kBuckets = 12, kOrientedSplit = 64;
  const Vec3 ext = all.hi - all.lo;
  const float max_ext = std::max(ext.x, std::max(ext.y, ext.z));
  auto bucket_of = [&](int li, int dim) {
    float c = 0.5f * lb[li].lo[dim] + 0.5f * lb[li].hi[dim];
    float t = kBuckets * (c - clo[dim]) / (chi[dim] - clo[dim]);
    // Clamped, NaN included (extents that overflow to inf): a bucket index is never out of range.
    return t >= 0 ? std::min(kBuckets - 1, int(std::min(t, float(kBuckets)))) : 0;
  };
  float best = kInf;
  int best_dim = -1, best_split = 0;
  for (int dim = 0; dim < 3 && depth < 40; ++dim) {
    if (!(chi[dim] - clo[dim] > 0)) continue;
    // Big nodes split by power x area alone (the cone merges would dominate the build time);
    // orientation enters the cost from kOrientedSplit lights down.
    LightBounds bucket[kBuckets];
    const bool oriented = end - begin <= kOrientedSplit;
    for (int i = begin; i < end; ++i) {
      LightBounds& b = bucket[bucket_of(ids[i], dim)];
      if (oriented) {
        b = merge(b, lb[ids[i]]);
      } else {
        b.lo = vmin(b.lo, lb[ids[i]].lo);
        b.hi = vmax(b.hi, lb[ids[i]].hi);
        b.phi += lb[ids[i]].phi;
        b.cos_o = -1;
        b.cos_e = 0;
      }
    }
    const float kr = ext[dim] > 0 ? max_ext / ext[dim] : 1.0f;
    auto cost = [&](const LightBounds& b) {
      return b.phi * (oriented ? orientation_measure(b) : 1.0f) * kr * surface_area(b);
    };
    // Costs of every split from prefix and suffix sweeps over the buckets.
    float right_cost[kBuckets];
    LightBounds right;
    // (An empty bucket leaves the sums as they were: its split costs the same as its neighbour's.)
    for (int s = kBuckets - 1; s >= 1; --s) {
      const bool same = !(bucket[s].phi > 0) && s + 1 < kBuckets;
      right = merge(right, bucket[s]);
      right_cost[s] = same ? right_cost[s + 1] : right.phi > 0 ? cost(right) : -1.0f;
    }
    LightBounds left;
    for (int s = 1; s < kBuckets; ++s) {
      if (!(bucket[s - 1].phi > 0)) continue;
      left = merge(left, bucket[s - 1]);
      if (right_cost[s] < 0) continue;
      const float c = cost(left) + right_cost[s];
      if (c < best) {
        best = c;
        best_dim = dim;
        best_split = s;
      }
    }
  }
  int mid = begin;
  if (best_dim >= 0) {
    auto it = std::partition(ids.begin() + begin, ids.begin() + end,
                             [&](int li) { return bucket_of(li, best_dim) < best_split; });
    mid = int(it - ids.begin());
  }
  if (mid <= begin || mid >= end) {
    // No useful split (coincident centroids, or deep): by count along the widest centroid axis.
    int dim = 0;
    const Vec3 cs = chi - clo;
    if (cs.y > cs[dim]) dim = 1;
    if (cs.z > cs[dim]) dim = 2;
    mid = begin + (end - begin) / 2;
    std::nth_element(ids.begin() + begin, ids.begin() + mid, ids.begin() + end,
                     [&](int a, int b) { return lb[a].lo[dim] + lb[a].hi[dim] < lb[b].lo[dim] + lb[b].hi[dim]; });
  }
  if (depth >= 63) throw std::runtime_error("light tree: too deep");
  build_node(lb, ids, begin, mid, depth + 1, trail, nb);
  const int second = build_node(lb, ids, mid, end, depth + 1, trail | (uint64_t(1) << depth), nb);
  nb[index] = merge(nb[index + 1], nb[second]);
  nodes_[index].second = second;
  return index;
}

int LightTree::sample(float u, const Vec3& p, const Vec3& n, float* pmf) const {
  if (nodes_.empty()) return -1;
  // A lone light is picked with probability 1, as power sampling would (its own sampler rejects
  // points it cannot light); that skips the importance, 3 % of a one-lamp render's time.
  int i = 0;
  float pm = 1;
  while (nodes_[i].light < 0) {
    const float ia = nodes_[i + 1].cone.importance(p, n);
    const float ib = nodes_[nodes_[i].second].cone.importance(p, n);
    if (!(ia + ib > 0)) return -1;
    const float pa = ia / (ia + ib);
    if (u < pa) {
      u = std::min(u / pa, kOneMinusEpsilon);
      pm *= pa;
      i = i + 1;
    } else {
      u = std::min((u - pa) / (1 - pa), kOneMinusEpsilon);
      pm *= 1 - pa;
      i = nodes_[i].second;
    }
  }
  *pmf = pm;
  return pm > 0 ? nodes_[i].light : -1;
}

float LightTree::pmf(const Vec3& p, const Vec3& n, int light) const {
  if (light < 0 || light >= int(leaf_depth_.size()) || leaf_depth_[light] < 0) return 0;
  const uint64_t trail = trail_[light];
  int i = 0;
  float pm = 1;
  for (int depth = 0; nodes_[i].light < 0; ++depth) {
    const float ia = nodes_[i + 1].cone.importance(p, n);
    const float ib = nodes_[nodes_[i].second].cone.importance(p, n);
    if (!(ia + ib > 0)) return 0;
    const float pa = ia / (ia + ib);
    if ((trail >> depth) & 1) {
      pm *= 1 - pa;
      i = nodes_[i].second;
    } else {
      pm *= pa;
      i = i + 1;
    }
  }
  return pm;
}

}  // namespace vxpg
