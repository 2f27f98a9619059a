// Voxel Path Guiding (Lu et al. 2024) for the CPU path tracer. Narrow interface to the integrator:
// choose_superpixel / sample / pdf at the first bounce, sample_global / pdf_global at the second,
// record() for light injection. Tables used in sample pass k depend only on passes < k
// (progressive mode) or on a separate injection sample of pass k (reference mode).
#pragma once
#include <atomic>
#include <cstdint>
#include <memory>
#include <unordered_map>
#include <vector>
#include "../scene.h"
#include "adaptive.h"
#include "box_sampler.h"
#include "region_guide.h"

namespace vxpg {

enum class GuideEstimator : uint8_t {
  Paper,  // the paper's extra guided sample for D(y) at the first bounce (docs/guiding.md §7)
  Path,   // one-sample MIS mixture of BSDF and region guide continuing the path at every vertex
};

struct GuideSettings {
  bool enabled = true;  // the add-on's defaults (tests/test_errors.py checks they agree)
  GuideEstimator estimator = GuideEstimator::Path;
  int region_size = 4;               // PATH: source-region side in voxels
  float bsdf_fraction = 0.5f;        // PATH: BSDF selection probability (fixed, or the start of learning)
  bool learn_bsdf_fraction = true;   // PATH: learn it per region (region_guide.h)
  bool primary_superpixels = false;  // PATH: the paper's superpixel tables guide the primary vertex
  bool adaptive = true;              // the frame-level trial of guided against unguided passes (adaptive.h)
  int adaptive_warmup = 2;           // guided passes before the trial measures
  int adaptive_passes = 4;           // the most measured passes of each strategy (short: see adaptive.h)
  float adaptive_query_cost = -1;    // work of a guide query / a learning record in rays; < 0: the
  float adaptive_record_cost = -1;   // estimator's measured weights (renderer.cpp)
  int resolution = 64;
  bool fit_to_primary = false;  // fit the grid to the primary hits (plus margin) instead of the scene
  float fit_margin = 0.1f;      // relative margin around the primary-hit bounds
  int superpixel_size = 32;
  int supervoxels = 32;
  bool fuzzy = true;
  bool reference_mode = false;  // per-pass separate injection sample + full rebuild (the paper's pipeline)
  bool second_bounce = false;   // global voxel guiding at the second bounce
  bool balance_heuristic = false;
  bool global_only = false;  // ablation: no superpixels / supervoxels, global voxel CDF at bounce 1
  float w_u = 3.5e-5f;       // pixel-distance weight of Eq. 2 (scene units^2 per px^2), scaled by scene size
  float w_e = 1.0f;          // importance weight of Eq. 4 (on E / mean E)
};

// Geometry boxes depend only on the scene's geometry and the grid, not on the camera or the
// lighting: the viewport keeps one cache so that a camera or material change reuses them.
struct GuideCache {
  const Scene* scene = nullptr;
  uint64_t version = 0;
  VoxelGrid grid;
  std::shared_ptr<const BoxMap> boxes;
  int hits = 0, builds = 0;
};

struct Injection {  // one first-bounce BSDF sample's reflected direct light
  int64_t cell;
  float value;  // max RGB of the unweighted direct-light estimate at y
  Vec3 y, ny;
};

struct GuidePixel {  // primary hit through the pixel centre + fuzzy superpixel candidates
  bool valid = false;
  Vec3 p, ng, ns, wo;
  int material = 0;
  int inst = -1;  // hit record (textured materials)
  uint32_t prim = 0;
  float b1 = 0, b2 = 0;
  int cand[4] = {-1, -1, -1, -1};
  float w[4] = {0, 0, 0, 0};
  int label = -1;
};

constexpr int kStatBounces = 8;  // per-bounce statistics; deeper bounces count in the last slot

// Per-tile counters of the PATH estimator (written by one thread, summed at end_pass).
struct PathGuideCounts {
  uint64_t continuations = 0, guided = 0;  // non-delta continuations at guidable vertices; guide draws
  uint64_t attempts[kStatBounces] = {}, accepts[kStatBounces] = {};
  void add(const PathGuideCounts& o) {
    continuations += o.continuations;
    guided += o.guided;
    for (int i = 0; i < kStatBounces; ++i) {
      attempts[i] += o.attempts[i];
      accepts[i] += o.accepts[i];
    }
  }
};

struct GuideStats {
  int rebuilds = 0, populated = 0, clusters = 0, superpixels = 0;
  int region_tables = 0;          // PATH: source regions that guide
  uint64_t region_entries = 0;    // PATH: (region, voxel) entries over all tables
  PathGuideCounts path;           // PATH: summed over finished passes
  double merge_seconds = 0;       // PATH: merging learning records (controlling thread)
  double merge_tail_seconds = 0;  // PATH: of which after the pass's tiles were done (render threads idle)
  std::vector<uint64_t> injections_per_pass;
  double build_seconds = 0;
  uint64_t injections = 0;
  uint64_t primary_injections = 0;          // PATH with primary superpixels: injections of the paper's tables
  int last_rebuild_pass = -1;               // the pass whose tables were built last
  uint64_t injections_at_last_rebuild = 0;  // injections merged when they were built
};

class Guide {
 public:
  // stop: set by another thread to abandon the set-up early (the guide is then unusable and its
  // renderer is discarded). cache: see GuideCache.
  Guide(std::shared_ptr<const Scene> scene, const Camera& camera, const GuideSettings& s, int width, int height,
        uint64_t seed, int threads, const std::atomic<bool>* stop = nullptr, GuideCache* cache = nullptr);

  const GuideSettings& settings() const { return set_; }
  int64_t voxel(const Vec3& p) const { return grid_.voxel(p); }
  // Tables usable: the region tables (PATH) or the voxel / superpixel tables (PAPER).
  bool ready() const { return path_mode() ? regions_ready_ : ready_; }
  // PATH with the paper's superpixel tables at the primary vertex (fed by the NEE at vertex 1).
  bool primary_superpixels() const { return path_mode() && set_.primary_superpixels; }
  bool superpixels_ready() const { return ready_; }

  // Called by the renderer around every sample pass.
  void begin_pass(int pass, int ntiles);
  void end_pass();
  void record(int tile, const Injection& inj) { tile_records_[tile].push_back(inj); }
  bool records_injections() const { return !set_.reference_mode; }

  // PATH estimator: tables, learning records and counters of one tile.
  const RegionGuide& regions() const { return regions_; }
  bool path_mode() const { return set_.estimator == GuideEstimator::Path; }
  void record_path(int tile, const PathRecord& r) { tile_path_records_[tile].push_back(r); }
  PathGuideCounts& tile_counts(int tile) { return tile_counts_[tile]; }
  // Merge the next finished tile's records (tiles in order: deterministic sums). The renderer's
  // controlling thread calls it during the pass for tiles already rendered, so learning overlaps
  // rendering; end_pass merges the rest. Returns false when no tile is left.
  bool merge_next_tile();
  int merged_tiles() const { return merged_tiles_; }

  // First bounce (superpixel-conditioned distribution).
  int choose_superpixel(size_t pixel, float u) const;
  bool sample(int s, const Vec3& x, int64_t own, float u_c, float u_v, float u_f, Vec2 u, Vec3* wi, int64_t* target,
              float* pdf) const;
  float pdf(int s, const Vec3& x, int64_t own, const Vec3& wi, const Vec3& y) const;
  // The same for a direction whose first opaque hit lies in voxel `cell` (-1: none).
  float pdf_cell(int s, const Vec3& x, int64_t own, const Vec3& wi, int64_t cell) const;
  // Second bounce / ablation: global voxel distribution (no visibility, no clusters).
  bool sample_global(const Vec3& x, int64_t own, float u_v, float u_f, Vec2 u, Vec3* wi, int64_t* target,
                     float* pdf) const;
  float pdf_global(const Vec3& x, int64_t own, const Vec3& wi, const Vec3& y) const;

  // Debug-pass queries.
  int superpixel_label(size_t pixel) const { return pixels_[pixel].label; }
  const GuidePixel& pixel(size_t i) const { return pixels_[i]; }
  int cluster_of(int64_t cell) const;
  float importance_of(int64_t cell) const;
  const GuideStats& stats() const { return stats_; }
  // Changes whenever a table that sampling reads is rebuilt (the renderer's Sobol generations).
  int generation() const { return generation_; }
  // Structure dump (tools/dump_guide.py): populated voxels and their data.
  struct VoxelInfo {
    int64_t cell;
    Box box;
    float E;
    int cluster;
    float mean;
    uint32_t count;
  };
  std::vector<VoxelInfo> voxels() const;
  const VoxelGrid& grid() const { return grid_; }
  std::vector<float> superpixel_table() const;  // (superpixels x clusters) P(c|s)
  int num_superpixels() const { return n_sp_; }
  // Bytes of the per-pixel data, the learning records and the tables (hash maps counted by
  // entries; the region tables by their entries, RegionGuide::entries()).
  size_t memory_bytes() const;
  int num_clusters() const { return n_clusters_; }
  // Rebuild from the current sums immediately (tests, dumps).
  void rebuild();

 private:
  void rebuild_voxels();   // the paper's tables (voxels, supervoxels, superpixels) from acc_
  void rebuild_regions();  // PATH's region tables
  // rebuild_voxels' steps (guide.cpp).
  struct VisibilitySig {  // which of 128 representative shading points a voxel sees
    uint64_t b[2] = {0, 0};
    int distance(const VisibilitySig& o) const {
      return __builtin_popcountll(b[0] ^ o.b[0]) + __builtin_popcountll(b[1] ^ o.b[1]);
    }
  };
  int collect_populated();
  std::vector<VisibilitySig> visibility_signatures(uint64_t rebuild) const;
  void cluster_supervoxels(const std::vector<VisibilitySig>& sig);
  void build_cluster_cdfs();
  void build_superpixel_tables(uint64_t rebuild);
  struct VoxelAcc {
    double sum = 0;
    uint32_t count = 0;
    uint32_t seen = 0;  // reservoir counter
    Vec3 rep[4], rep_n[4];
  };
  struct Populated {
    int64_t cell;
    Box box;
    float E;
    int cluster;
    Vec3 y, ny;
  };
  void build_geometry_boxes(GuideCache* cache);
  void init_pixels();
  void reference_injection(int pass);
  uint64_t merge(const std::vector<Injection>& recs, uint64_t salt);  // returns the injections merged
  int populated_index(int64_t cell) const;
  float voxel_term(int pi, const Vec3& x, int64_t own, const Vec3* wi, BoxFaces* faces) const;

  std::shared_ptr<const Scene> scene_;
  Camera cam_;
  const std::atomic<bool>* stop_ = nullptr;
  GuideSettings set_;
  int width_, height_;
  uint64_t seed_;
  int threads_;
  VoxelGrid grid_;
  std::shared_ptr<const BoxMap> boxes_;        // geometry box per cell holding geometry
  std::unordered_map<int64_t, VoxelAcc> acc_;  // running injection sums
  std::vector<std::vector<Injection>> tile_records_;
  RegionGuide regions_;
  std::vector<std::vector<PathRecord>> tile_path_records_;
  std::vector<PathGuideCounts> tile_counts_;
  int merged_tiles_ = 0;
  uint64_t pass_records_ = 0;
  std::vector<GuidePixel> pixels_;
  int sp_x_ = 0, sp_y_ = 0, n_sp_ = 0;
  std::vector<std::vector<int>> sp_members_;
  // Tables (rebuilt on a schedule).
  bool ready_ = false;          // the paper's tables
  bool regions_ready_ = false;  // PATH's region tables
  std::vector<Populated> pop_;
  std::unordered_map<int64_t, int> pop_index_;
  std::vector<int32_t> dense_index_;  // cell -> populated index for grids up to 128^3 (8 MB)
  int n_clusters_ = 0;
  std::vector<float> cluster_I_;                  // I_c
  std::vector<std::vector<int>> cluster_voxels_;  // populated indices per cluster
  std::vector<std::vector<float>> cluster_cdf_;
  std::vector<float> global_cdf_;
  float global_total_ = 0;
  std::vector<float> sp_cdf_;  // n_sp x n_clusters, cumulative
  std::vector<float> sp_pmf_;  // n_sp x n_clusters
  std::vector<float> sp_total_;
  GuideStats stats_;
  int pass_ = 0;
  int generation_ = 0;
};

bool rebuild_scheduled(int pass);  // passes 1, 2, 4, 8, then every 8

}  // namespace vxpg
