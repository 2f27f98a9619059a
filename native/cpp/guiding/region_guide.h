// Whole-path guiding tables (guiding_estimator PATH). A *source region* is a coarse cell of the
// voxel grid (region_size voxels per side) split by the major axis of the facing geometric
// normal, so a floor and the wall beside it learn apart. Each region learns, from the finished
// paths of earlier passes, how much f·cos·L_i arrived through each target voxel: every
// continuation from a vertex x in the region that reached voxel v adds (f·cos/p)·L_i, one-sample
// estimates of ∫_{ω→v} f·cos·L_i dω. Only what was reached is learned, so occluded voxels
// (the far room behind a wall) get no mass: the tables are visibility-aware by construction.
//
// Learning is starved if every (region, voxel) pair learns alone, so the table factorises:
//   P(v | r) = P(T(v) | r) · P(v | T(v)),
// T(v) being the coarse cell (region_size voxels per side) that holds voxel v. P(T | r) is learned
// per source region from its own records; P(v | T) by the summed records of every region that
// reached v (pooled: which surfaces of a coarse cell are bright). A direction is then drawn
// uniform in the solid angle of the voxel's geometry box seen from x. The density is *defective*:
// a draw whose first opaque hit is not in its target voxel is rejected, so for a direction w the
// pdf is P(v_hit(w) | r) / Ω_{v_hit}(x), v_hit being the voxel of the ray's first hit (zero for
// the own voxel, misses and transparent hits). sample() and pdf() share box_faces(), so they agree.
#pragma once
#include <algorithm>
#include <cstdint>
#include <memory>
#include <unordered_map>
#include <vector>
#include "box_sampler.h"

namespace vxpg {

using BoxMap = std::unordered_map<int64_t, Box>;

struct PathRecord {       // one continuation: from region `region` it reached voxel `cell` with `value`
  int32_t region;         // region key (< 2^31: coarse cells x 6)
  int32_t cell;           // voxel of the hit (< 2^24)
  int32_t target;         // coarse cell of `cell` (coarse_key of the hit point)
  float value;            // max RGB of (f·cos/p)·L_i
  float c;                // BSDF selection probability used (1: no table)
  float p_bsdf, p_guide;  // the two densities of the drawn direction
  float weight;           // 1 / probability that this continuation was recorded
};

// The BSDF selection probability c of a region is learned from its own records (guiding_bsdf_
// fraction fixes it instead). For each candidate c' the second moment of the continuation
// estimator, ∫ (f L)² / p_c', is estimated from samples drawn with the c in use:
//   M(c') = Σ value² · p_c / p_c'   (value = f L / p_c),
// and the candidate with the least M · cost wins. Cost: a region whose guide is on pays a guide
// pdf for every continuation (kGuideOnCost) and more for each guided draw (kGuideDrawCost), both
// relative to a BSDF continuation (measured: a guided door_ajar sample costs ~1.9x an unguided
// one at a guided fraction of ~0.3). c' = 1 switches the region's guide off; such a region probes
// with kProbeFraction every kProbeEvery-th generation so that it can come back once its table
// has improved.
constexpr int kFractions = 5;
constexpr float kFractionCandidates[kFractions] = {1.0f, 0.85f, 0.7f, 0.5f, 0.3f};
constexpr float kProbeFraction = 0.9f;
constexpr int kProbeEvery = 3;
constexpr float kGuideOnCost = 0.3f;
constexpr float kGuideDrawCost = 0.7f;

// Values by a non-negative integer key: a flat array while the key range is small (fast, no
// hashing on the per-record path), a hash map beyond.
template <class T>
class KeyedStore {
 public:
  void init(int64_t range) {
    dense_ = range <= (int64_t(1) << 22);
    flat_.clear();
    used_.clear();
    map_.clear();
    if (dense_) flat_.assign(size_t(range), T());
  }
  T& operator[](int64_t k) {
    if (!dense_) return map_[k];
    if (!used_flag(k)) used_.push_back(k);
    return flat_[size_t(k)];
  }
  const T* find(int64_t k) const {
    if (dense_) return &flat_[size_t(k)];
    auto it = map_.find(k);
    return it == map_.end() ? nullptr : &it->second;
  }
  template <class F>
  void for_each(F f) const {  // every key written so far (any order)
    if (dense_)
      for (int64_t k : used_) f(k, flat_[size_t(k)]);
    else
      for (const auto& kv : map_) f(kv.first, kv.second);
  }

 private:
  bool used_flag(int64_t k) {  // first write to k?
    if (size_t(k) >= seen_.size()) seen_.resize(flat_.size(), 0);
    if (seen_[size_t(k)]) return true;
    seen_[size_t(k)] = 1;
    return false;
  }
  bool dense_ = false;
  std::vector<T> flat_;
  std::vector<uint8_t> seen_;
  std::vector<int64_t> used_;
  std::unordered_map<int64_t, T> map_;
};

// Summed values by small non-negative int keys: open addressing with linear probing (one cache
// line per look-up instead of a binary search, no shifting on insertion).
class TargetSums {
 public:
  double& operator[](int32_t key) {
    if (2 * (size_ + 1) > int(keys_.size())) grow();
    size_t mask = keys_.size() - 1;
    for (size_t i = slot(key, mask);; i = (i + 1) & mask) {
      if (keys_[i] == key) return vals_[i];
      if (keys_[i] < 0) {
        keys_[i] = key;
        ++size_;
        return vals_[i];
      }
    }
  }
  // (key, sum) pairs sorted by key.
  std::vector<std::pair<int32_t, double>> sorted() const {
    std::vector<std::pair<int32_t, double>> out;
    out.reserve(size_);
    for (size_t i = 0; i < keys_.size(); ++i)
      if (keys_[i] >= 0) out.emplace_back(keys_[i], vals_[i]);
    std::sort(out.begin(), out.end());
    return out;
  }

 private:
  static size_t slot(int32_t key, size_t mask) { return (uint32_t(key) * 2654435761u) & mask; }
  void grow() {
    std::vector<int32_t> k = std::move(keys_);
    std::vector<double> v = std::move(vals_);
    keys_.assign(std::max<size_t>(16, 2 * k.size()), -1);
    vals_.assign(keys_.size(), 0.0);
    size_ = 0;
    for (size_t i = 0; i < k.size(); ++i)
      if (k[i] >= 0) (*this)[k[i]] = v[i];
  }
  std::vector<int32_t> keys_;
  std::vector<double> vals_;
  int size_ = 0;
};

class RegionGuide {
 public:
  // fixed_fraction in (0, 1]: use it everywhere instead of learning c per region.
  void init(const VoxelGrid& grid, std::shared_ptr<const BoxMap> boxes, int region_size, float default_fraction,
            bool learn_fraction);
  // Region key of a vertex at x with facing geometric normal n (-1 outside the grid).
  int64_t region_key(const Vec3& x, const Vec3& n) const { return region_key(coarse_key(x), n); }
  int64_t region_key(int64_t coarse, const Vec3& n) const;
  // Coarse cell holding point p (-1 outside the grid); the same cell as coarse_of(voxel(p)).
  int64_t coarse_key(const Vec3& p) const;
  // Table index of a region, -1 if it has not learned enough to guide.
  int table(int64_t key) const;
  bool sample(int table, const Vec3& x, int64_t own, float u_v, float u_f, Vec2 u, Vec3* wi, int64_t* target,
              float* pdf) const;
  // Guided density of direction wi whose first opaque hit lies in voxel `cell`.
  float pdf(int table, const Vec3& x, int64_t own, const Vec3& wi, int64_t cell) const;
  // Accumulate records (callers merge in a fixed order: deterministic sums).
  void add(const std::vector<PathRecord>& recs);
  void rebuild();
  bool ready() const { return !tables_.empty(); }
  int num_tables() const { return int(tables_.size()); }
  size_t num_entries() const { return target_.size(); }

  // BSDF selection probability of a table (1: the guide is off there).
  float bsdf_fraction(int table) const { return tables_[table].c; }
  // Probability of recording a continuation from a region (-1: no table): once a region has
  // learned from many records, later ones are subsampled (and weighted), so learning costs
  // O(kRecordBudget) per region and pass generation instead of one record per vertex.
  float record_probability(int table) const {
    if (table < 0) return 1.0f;
    float p = std::min(1.0f, kRecordBudget / float(std::max<uint32_t>(1, tables_[table].records)));
    return p;
  }
  static constexpr float kRecordBudget = 512.0f;
  static constexpr double kClampFactor = 32.0;

  static constexpr int kMinRecords = 16;         // nonzero records a region needs before it guides
  static constexpr float kTrustRecords = 64.0f;  // unlearned c: 1 - (1 - c0) n / (n + this)
  static constexpr int kMinMomentRecords = 32;   // guided-era records before c is learned

 private:
  struct Table {          // one source region's distribution over coarse targets
    uint32_t begin, end;  // range in target_ / target_cdf_ (targets sorted)
    float total;
    float c;           // BSDF selection probability
    uint32_t records;  // records it was learned from
  };
  struct RegionStats {
    uint32_t records = 0;                  // nonzero records, all time
    double value_sum = 0, weight_sum = 0;  // (clamped) values and record weights, all time
    uint32_t moment_records = 0;           // records drawn while a table was in use, this generation
    uint32_t off_generations = 0;          // consecutive generations with the guide off
    double moment[kFractions] = {};
    TargetSums targets;  // coarse target -> summed value
  };
  struct Coarse {         // one coarse target cell's distribution over its voxels
    uint32_t begin, end;  // range in vox_cell_ / vox_box_ / vox_cdf_
    float total;
  };
  int64_t coarse_of(int64_t cell) const;
  float choose_fraction(RegionStats* st) const;  // resets the region's moments
  int voxel_slot(int64_t cell) const;            // index into vox_* or -1

  VoxelGrid grid_;
  std::shared_ptr<const BoxMap> boxes_;
  int region_size_ = 4, coarse_n_ = 16;
  // Running sums (never reset: tables of pass k use passes < k).
  KeyedStore<double> vox_acc_;     // voxel -> summed value over all regions
  KeyedStore<RegionStats> stats_;  // per source region
  float default_fraction_ = 0.5f;
  bool learn_fraction_ = true;
  // Tables.
  std::vector<Table> tables_;
  std::unordered_map<int64_t, int> table_index_;
  std::vector<int32_t> dense_table_;  // region key -> table for coarse grids up to 64^3
  std::vector<int64_t> target_;       // coarse target cells
  std::vector<int> target_coarse_;    // their Coarse index
  std::vector<float> target_cdf_;
  std::vector<Coarse> coarse_;
  std::vector<int64_t> vox_cell_;
  std::vector<int> vox_coarse_;  // Coarse index of each voxel
  std::vector<Box> vox_box_;
  std::vector<float> vox_cdf_;
  std::vector<int32_t> dense_slot_;               // voxel -> slot for grids up to 128^3
  std::unordered_map<int64_t, int> sparse_slot_;  // larger grids
};

}  // namespace vxpg
