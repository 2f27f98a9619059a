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
#include <cstdint>
#include <memory>
#include <unordered_map>
#include <vector>
#include "box_sampler.h"

namespace vxpg {

using BoxMap = std::unordered_map<int64_t, Box>;

struct PathRecord {  // one continuation: from region `region` it reached voxel `cell` with `value`
  int64_t region;
  int64_t cell;
  float value;       // max RGB of (f·cos/p)·L_i
};

class RegionGuide {
 public:
  void init(const VoxelGrid& grid, std::shared_ptr<const BoxMap> boxes, int region_size);
  // Region key of a vertex at x with facing geometric normal n (-1 outside the grid).
  int64_t region_key(const Vec3& x, const Vec3& n) const;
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
  // Test / dump access: the region keys with tables and a table's voxel probabilities P(v | r).
  std::vector<int64_t> table_keys() const;
  std::vector<std::pair<int64_t, float>> table_entries(int table) const;

  // Trust in a table, records / (records + kTrustRecords): the guide's share of the mixture
  // grows with the evidence, so a region with a handful of records stays close to BSDF sampling.
  float trust(int table) const {
    float n = float(tables_[table].records);
    return n / (n + kTrustRecords);
  }

  static constexpr int kMinRecords = 16;       // nonzero records a region needs before it guides
  static constexpr float kTrustRecords = 64.0f;

 private:
  struct Table {       // one source region's distribution over coarse targets
    uint32_t begin, end;  // range in target_ / target_cdf_ (targets sorted)
    float total;
    uint32_t records;     // nonzero records it was learned from
  };
  struct Coarse {      // one coarse target cell's distribution over its voxels
    uint32_t begin, end;  // range in vox_cell_ / vox_box_ / vox_cdf_
    float total;
  };
  int64_t coarse_of(int64_t cell) const;
  int voxel_slot(int64_t cell) const;  // index into vox_* or -1

  VoxelGrid grid_;
  std::shared_ptr<const BoxMap> boxes_;
  int region_size_ = 4, coarse_n_ = 16;
  // Running sums (never reset: tables of pass k use passes < k).
  std::unordered_map<uint64_t, double> acc_;      // (region << 24 | coarse target) -> summed value
  std::unordered_map<int64_t, double> vox_acc_;   // voxel -> summed value over all regions
  std::unordered_map<int64_t, uint32_t> counts_;  // region -> nonzero records
  // Tables.
  std::vector<Table> tables_;
  std::unordered_map<int64_t, int> table_index_;
  std::vector<int32_t> dense_table_;  // region key -> table for coarse grids up to 64^3
  std::vector<int64_t> target_;     // coarse target cells
  std::vector<int> target_coarse_;  // their Coarse index
  std::vector<float> target_cdf_;
  std::vector<Coarse> coarse_;
  std::vector<int64_t> vox_cell_;
  std::vector<int> vox_coarse_;     // Coarse index of each voxel
  std::vector<Box> vox_box_;
  std::vector<float> vox_cdf_;
  std::vector<int32_t> dense_slot_;              // voxel -> slot for grids up to 128^3
  std::unordered_map<int64_t, int> sparse_slot_; // larger grids
};

}  // namespace vxpg
