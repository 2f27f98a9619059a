// The guiding voxel grid: a cube of N^3 half-open cells. voxel(p) is the ONE function used for
// light injection, guided-sample acceptance and pdf lookup, so cells partition space exactly.
#pragma once
#include <cstdint>
#include "../math.h"

namespace vxpg {

struct VoxelGrid {
  Vec3 origin{0};  // min corner
  float cell = 1;  // cell side
  int n = 64;      // cells per axis (32..256; flat index fits in 32 bits)

  void fit(const Vec3& bmin, const Vec3& bmax, int res) {
    n = res;
    Vec3 c = (bmin + bmax) * 0.5f;
    float h = 0.5f * max_comp(bmax - bmin);
    h = h * 1.001f + 1e-4f * (1 + max_comp(vmax(Vec3(std::fabs(c.x), std::fabs(c.y), std::fabs(c.z)), Vec3(0))));
    origin = c - Vec3(h);
    cell = 2 * h / n;
  }
  // Flat cell index of p, or -1 outside the grid. Cells are half-open [lo, hi).
  int64_t voxel(const Vec3& p) const {
    float fx = (p.x - origin.x) / cell, fy = (p.y - origin.y) / cell, fz = (p.z - origin.z) / cell;
    if (!(fx >= 0 && fy >= 0 && fz >= 0)) return -1;
    int64_t i = int64_t(fx), j = int64_t(fy), k = int64_t(fz);
    if (i >= n || j >= n || k >= n) return -1;
    return i + int64_t(n) * (j + int64_t(n) * k);
  }
  void coords(int64_t v, int* i, int* j, int* k) const {
    *i = int(v % n);
    *j = int((v / n) % n);
    *k = int(v / (int64_t(n) * n));
  }
  Vec3 cell_min(int i, int j, int k) const { return origin + Vec3(float(i), float(j), float(k)) * cell; }
};

struct Box {
  Vec3 lo{kInf}, hi{-kInf};
  bool empty() const { return !(lo.x <= hi.x && lo.y <= hi.y && lo.z <= hi.z); }
  void expand(const Vec3& p) {
    lo = vmin(lo, p);
    hi = vmax(hi, p);
  }
  void merge(const Box& b) {
    lo = vmin(lo, b.lo);
    hi = vmax(hi, b.hi);
  }
  Vec3 extent() const { return hi - lo; }
};

}  // namespace vxpg
