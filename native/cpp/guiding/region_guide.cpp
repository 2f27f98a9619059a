#include "region_guide.h"

#include <algorithm>

namespace vxpg {

namespace {

inline int sample_range(const float* cdf, int n, float total, float u) {
  return std::min(int(std::upper_bound(cdf, cdf + n, u * total) - cdf), n - 1);
}
inline float range_mass(const float* cdf, int k) { return cdf[k] - (k > 0 ? cdf[k - 1] : 0.0f); }
}  // namespace

void RegionGuide::init(const VoxelGrid& grid, std::shared_ptr<const BoxMap> boxes, int region_size,
                       float default_fraction, bool learn_fraction) {
  grid_ = grid;
  default_fraction_ = clampf(default_fraction, 0.05f, 1.0f);
  learn_fraction_ = learn_fraction;
  boxes_ = std::move(boxes);
  region_size_ = std::max(1, region_size);
  coarse_n_ = (grid_.n + region_size_ - 1) / region_size_;
  vox_acc_.init(int64_t(grid_.n) * grid_.n * grid_.n);
  stats_.init(int64_t(coarse_n_) * coarse_n_ * coarse_n_ * 6);
}

int64_t RegionGuide::coarse_of(int64_t cell) const {
  int i, j, k;
  grid_.coords(cell, &i, &j, &k);
  return i / region_size_ + int64_t(coarse_n_) * (j / region_size_ + int64_t(coarse_n_) * (k / region_size_));
}

int64_t RegionGuide::coarse_key(const Vec3& x) const {
  // The cell coordinates exactly as VoxelGrid::voxel computes them, without the flat index.
  float fx = (x.x - grid_.origin.x) / grid_.cell, fy = (x.y - grid_.origin.y) / grid_.cell,
        fz = (x.z - grid_.origin.z) / grid_.cell;
  if (!(fx >= 0 && fy >= 0 && fz >= 0)) return -1;
  int64_t i = int64_t(fx), j = int64_t(fy), k = int64_t(fz);
  if (i >= grid_.n || j >= grid_.n || k >= grid_.n) return -1;
  int32_t rs = region_size_;
  return int32_t(i) / rs + int64_t(coarse_n_) * (int32_t(j) / rs + int64_t(coarse_n_) * (int32_t(k) / rs));
}

int64_t RegionGuide::region_key(int64_t coarse, const Vec3& n) const {
  if (coarse < 0) return -1;
  Vec3 a(std::fabs(n.x), std::fabs(n.y), std::fabs(n.z));
  int axis = a.x >= a.y && a.x >= a.z ? 0 : (a.y >= a.z ? 1 : 2);
  return coarse * 6 + 2 * axis + (n[axis] < 0 ? 1 : 0);
}

int RegionGuide::table(int64_t key) const {
  if (key < 0) return -1;
  if (!dense_table_.empty()) return dense_table_[size_t(key)];
  auto it = table_index_.find(key);
  return it == table_index_.end() ? -1 : it->second;
}

int RegionGuide::voxel_slot(int64_t cell) const {
  if (cell < 0) return -1;
  if (!dense_slot_.empty()) return dense_slot_[size_t(cell)];
  auto it = sparse_slot_.find(cell);
  return it == sparse_slot_.end() ? -1 : it->second;
}

void RegionGuide::add(const std::vector<PathRecord>& recs) {
  for (const PathRecord& r : recs) {
    if (r.region < 0 || r.cell < 0 || r.target < 0 || !(r.value > 0) || !std::isfinite(r.value)) continue;
    RegionStats& st = stats_[r.region];
    // The tables only need to be roughly right (the pdf is exact whatever they hold): a rare path
    // that found a caustic or a firefly is clamped to kClampFactor x the region's running mean
    // so that it cannot own the region's table.
    double value = r.value;
    if (st.records >= uint32_t(kMinRecords)) value = std::min(value, kClampFactor * st.value_sum / st.weight_sum);
    const double v = value * r.weight;
    st.value_sum += v;
    st.weight_sum += r.weight;
    vox_acc_[r.cell] += v;
    st.targets[r.target] += v;
    ++st.records;
    if (r.c < 1) {  // drawn from a mixture: evidence for choosing c
      double p_used = r.c * r.p_bsdf + (1 - r.c) * r.p_guide, q2 = double(r.value) * r.value * r.weight;
      for (int k = 0; k < kFractions; ++k) {
        double p_k = kFractionCandidates[k] * r.p_bsdf + (1 - kFractionCandidates[k]) * r.p_guide;
        st.moment[k] += p_k > 0 ? q2 * p_used / p_k : 1e30;
      }
      ++st.moment_records;
    }
  }
}

void RegionGuide::rebuild() {
  // (a) Voxels with geometry and mass, grouped by coarse cell (sorted: deterministic).
  std::vector<std::pair<int64_t, int64_t>> vox;  // (coarse, cell)
  vox_acc_.for_each([&](int64_t cell, double sum) {
    auto b = boxes_->find(cell);
    if (sum > 0 && b != boxes_->end() && !b->second.empty()) vox.emplace_back(coarse_of(cell), cell);
  });
  std::sort(vox.begin(), vox.end());
  for (int64_t c : vox_cell_)
    if (!dense_slot_.empty()) dense_slot_[size_t(c)] = -1;
  sparse_slot_.clear();
  if (dense_slot_.empty() && grid_.n <= 128) dense_slot_.assign(size_t(grid_.n) * grid_.n * grid_.n, -1);
  coarse_.clear();
  vox_cell_.clear();
  vox_coarse_.clear();
  vox_box_.clear();
  vox_cdf_.clear();
  std::unordered_map<int64_t, int> coarse_index;
  for (size_t i = 0; i < vox.size();) {
    int64_t cc = vox[i].first;
    Coarse c{uint32_t(vox_cell_.size()), 0, 0};
    double acc = 0;
    for (; i < vox.size() && vox[i].first == cc; ++i) {
      int64_t cell = vox[i].second;
      int slot = int(vox_cell_.size());
      if (!dense_slot_.empty()) dense_slot_[size_t(cell)] = slot;
      else sparse_slot_[cell] = slot;
      acc += *vox_acc_.find(cell);
      vox_cell_.push_back(cell);
      vox_coarse_.push_back(int(coarse_.size()));
      vox_box_.push_back(boxes_->at(cell));
      vox_cdf_.push_back(float(acc));
    }
    c.end = uint32_t(vox_cell_.size());
    c.total = float(acc);
    coarse_index[cc] = int(coarse_.size());
    coarse_.push_back(c);
  }
  // (b) Per source region (in key order): coarse targets by mass, those holding a guidable voxel.
  std::vector<int64_t> regions;
  stats_.for_each([&](int64_t region, const RegionStats& st) {
    if (st.records >= uint32_t(kMinRecords)) regions.push_back(region);
  });
  std::sort(regions.begin(), regions.end());
  tables_.clear();
  table_index_.clear();
  if (coarse_n_ <= 64) dense_table_.assign(size_t(coarse_n_) * coarse_n_ * coarse_n_ * 6, -1);
  target_.clear();
  target_coarse_.clear();
  target_cdf_.clear();
  for (int64_t region : regions) {
    RegionStats& st = stats_[region];
    Table t{uint32_t(target_.size()), 0, 0, choose_fraction(&st), st.records};
    double acc = 0;
    for (const auto& e : st.targets.sorted()) {
      auto ci = coarse_index.find(e.first);
      if (ci == coarse_index.end() || !(e.second > 0)) continue;
      acc += e.second;
      target_.push_back(e.first);
      target_coarse_.push_back(ci->second);
      target_cdf_.push_back(float(acc));
    }
    t.end = uint32_t(target_.size());
    t.total = float(acc);
    if (t.end > t.begin && t.total > 0) {
      table_index_[region] = int(tables_.size());
      if (!dense_table_.empty()) dense_table_[size_t(region)] = int(tables_.size());
      tables_.push_back(t);
    } else {
      target_.resize(t.begin);
      target_coarse_.resize(t.begin);
      target_cdf_.resize(t.begin);
    }
  }
}

float RegionGuide::choose_fraction(RegionStats* st) const {
  if (!learn_fraction_) return default_fraction_;
  float n = float(st->records);
  float c = 1 - (1 - default_fraction_) * n / (n + kTrustRecords);  // before any evidence
  if (st->moment_records >= uint32_t(kMinMomentRecords)) {
    int best = 0;
    double best_m = kInf;
    for (int k = 0; k < kFractions; ++k) {
      const float ck = kFractionCandidates[k];
      double cost = ck >= 1 ? 1.0 : 1 + kGuideOnCost + kGuideDrawCost * (1 - ck);
      double m = st->moment[k] * cost;
      if (m < best_m) {
        best_m = m;
        best = k;
      }
    }
    c = kFractionCandidates[best];
  } else if (st->moment_records > 0 || st->off_generations > 0) {
    // Off (or barely tried) last generation: stay off, probing every kProbeEvery-th generation.
    c = st->off_generations % kProbeEvery == kProbeEvery - 1 ? kProbeFraction : 1.0f;
  }
  st->off_generations = c >= 1 ? st->off_generations + 1 : 0;
  // Each generation of tables is judged on its own samples.
  st->moment_records = 0;
  for (double& m : st->moment) m = 0;
  return c;
}

bool RegionGuide::sample(int ti, const Vec3& x, int64_t own, float u_v, float u_f, Vec2 u, Vec3* wi, int64_t* target,
                         float* pdf) const {
  if (ti < 0) return false;
  const Table& t = tables_[ti];
  // One uniform picks the coarse target, its remainder the voxel within it.
  const float* tcdf = target_cdf_.data() + t.begin;
  int k = sample_range(tcdf, int(t.end - t.begin), t.total, u_v);
  float pT = range_mass(tcdf, k);
  float lo = k > 0 ? tcdf[k - 1] : 0.0f;
  float u2 = clampf((u_v * t.total - lo) / std::max(pT, 1e-30f), 0.0f, 0.99999994f);
  const Coarse& c = coarse_[target_coarse_[t.begin + k]];
  const float* vcdf = vox_cdf_.data() + c.begin;
  int m = sample_range(vcdf, int(c.end - c.begin), c.total, u2);
  size_t e = c.begin + m;
  if (vox_cell_[e] == own) return false;  // the own voxel is excluded on both sides
  BoxFaces faces = box_faces(vox_box_[e], x);
  if (faces.count == 0 || !(faces.omega > 0)) return false;
  if (!sample_box_direction(faces, x, u_f, u, wi)) return false;
  *target = vox_cell_[e];
  *pdf = (pT / t.total) * (range_mass(vcdf, m) / c.total) / faces.omega;
  return *pdf > 0;
}

float RegionGuide::pdf(int ti, const Vec3& x, int64_t own, const Vec3& wi, int64_t cell) const {
  if (ti < 0 || cell < 0 || cell == own) return 0;
  int slot = voxel_slot(cell);
  if (slot < 0) return 0;
  const Table& t = tables_[ti];
  const int ci = vox_coarse_[slot];
  // The region's entry for this voxel's coarse cell (targets sorted by cell = by Coarse index).
  auto first = target_coarse_.begin() + t.begin, last = target_coarse_.begin() + t.end;
  auto it = std::lower_bound(first, last, ci);
  if (it == last || *it != ci) return 0;
  if (!ray_hits_box(vox_box_[slot], x, wi)) return 0;
  BoxFaces faces = box_faces(vox_box_[slot], x);
  if (faces.count == 0 || !(faces.omega > 0)) return 0;
  int k = int(it - target_coarse_.begin()) - int(t.begin);
  const Coarse& c = coarse_[ci];
  float pT = range_mass(target_cdf_.data() + t.begin, k) / t.total;
  float pv = range_mass(vox_cdf_.data() + c.begin, slot - int(c.begin)) / c.total;
  return pT * pv / faces.omega;
}

}  // namespace vxpg
