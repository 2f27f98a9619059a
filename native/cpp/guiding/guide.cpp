#include "guide.h"

#include <algorithm>
#include <chrono>
#include <thread>

#include "../parallel.h"
#include "../shading.h"

namespace vxpg {
namespace {

int clip_polygon(const Vec3* in, int n, Vec3* out, int axis, float val, bool keep_greater) {
  int m = 0;
  for (int i = 0; i < n; ++i) {
    const Vec3& a = in[i];
    const Vec3& b = in[(i + 1) % n];
    float da = keep_greater ? a[axis] - val : val - a[axis];
    float db = keep_greater ? b[axis] - val : val - b[axis];
    if (da >= 0) out[m++] = a;
    if ((da >= 0) != (db >= 0)) {
      float t = da / (da - db);
      out[m++] = a + (b - a) * t;
    }
  }
  return m;
}

inline int sample_cdf(const float* cdf, int n, float u) {
  if (n <= 0) return -1;
  float total = cdf[n - 1];
  if (!(total > 0)) return -1;
  int i = int(std::upper_bound(cdf, cdf + n, u * total) - cdf);
  return std::min(i, n - 1);
}

inline float cdf_pmf(const float* cdf, int n, int i) {
  if (i < 0 || i >= n || !(cdf[n - 1] > 0)) return 0;
  return (cdf[i] - (i > 0 ? cdf[i - 1] : 0)) / cdf[n - 1];
}

}  // namespace

bool rebuild_scheduled(int pass) { return pass == 1 || pass == 2 || pass == 4 || (pass >= 8 && pass % 8 == 0); }

Guide::Guide(std::shared_ptr<const Scene> scene, const Camera& camera, const GuideSettings& s, int width, int height,
             uint64_t seed, int threads, const std::atomic<bool>* stop, GuideCache* cache)
    : scene_(std::move(scene)),
      cam_(camera),
      stop_(stop),
      set_(s),
      width_(width),
      height_(height),
      seed_(seed),
      threads_(std::max(1, threads)) {
  set_.resolution = std::max(8, std::min(256, set_.resolution));
  set_.superpixel_size = std::max(4, set_.superpixel_size);
  set_.supervoxels = std::max(1, std::min(256, set_.supervoxels));
  grid_.fit(scene_->bounds_min(), scene_->bounds_max(), set_.resolution);
  init_pixels();                       // primary hits are also what fit_to_primary needs
  if (stop_ && stop_->load()) return;  // abandoned: the renderer throws Cancelled
  if (set_.fit_to_primary) {
    Box b;
    for (const GuidePixel& p : pixels_)
      if (p.valid) b.expand(p.p);
    if (!b.empty()) {
      Vec3 m = b.extent() * set_.fit_margin + Vec3(1e-3f);
      grid_.fit(b.lo - m, b.hi + m, set_.resolution);
    }
  }
  build_geometry_boxes(cache);
  if (stop_ && stop_->load()) return;
  if (path_mode()) regions_.init(grid_, boxes_, set_.region_size, set_.bsdf_fraction, set_.learn_bsdf_fraction);
}

void Guide::build_geometry_boxes(GuideCache* cache) {
  const Scene& sc = *scene_;
  if (cache && cache->boxes && cache->scene == &sc && cache->version == sc.geometry_version() &&
      cache->grid.n == grid_.n && cache->grid.cell == grid_.cell && cache->grid.origin.x == grid_.origin.x &&
      cache->grid.origin.y == grid_.origin.y && cache->grid.origin.z == grid_.origin.z) {
    boxes_ = cache->boxes;
    ++cache->hits;
    return;
  }
  const auto& insts = sc.instances();
  std::vector<size_t> start(insts.size() + 1, 0);
  for (size_t i = 0; i < insts.size(); ++i) start[i + 1] = start[i] + sc.mesh(insts[i].mesh).num_tris;
  const size_t total = start.back();
  const int T = threads_;
  std::vector<std::unordered_map<int64_t, Box>> local(T);
  const float cell = grid_.cell, eps = 1e-5f * cell, pad = 1e-4f * cell;
  auto work = [&](int t) {
    auto& out = local[t];
    size_t lo = total * t / T, hi = total * (t + 1) / T;
    size_t inst = std::upper_bound(start.begin(), start.end(), lo) - start.begin() - 1;
    for (size_t g = lo; g < hi; ++g) {
      if ((g & 1023) == 0 && stop_ && stop_->load()) return;
      while (g >= start[inst + 1]) ++inst;
      Vec3 v[3];
      sc.triangle(int(inst), g - start[inst], &v[0], &v[1], &v[2]);
      if (!is_finite(v[0]) || !is_finite(v[1]) || !is_finite(v[2])) continue;
      if (length(cross(v[1] - v[0], v[2] - v[0])) <= 0) continue;
      Box tb;
      for (auto& p : v) tb.expand(p);
      int lo_c[3], hi_c[3];
      bool outside = false;
      for (int a = 0; a < 3; ++a) {
        lo_c[a] = std::max(0, floor_int((tb.lo[a] - eps - grid_.origin[a]) / cell));
        hi_c[a] = std::min(grid_.n - 1, floor_int((tb.hi[a] + eps - grid_.origin[a]) / cell));
        if (lo_c[a] > hi_c[a]) outside = true;
      }
      if (outside) continue;
      for (int k = lo_c[2]; k <= hi_c[2]; ++k)
        for (int j = lo_c[1]; j <= hi_c[1]; ++j)
          for (int i = lo_c[0]; i <= hi_c[0]; ++i) {
            Vec3 cmin = grid_.cell_min(i, j, k), cmax = cmin + Vec3(cell);
            Vec3 a[12], b[12];
            a[0] = v[0];
            a[1] = v[1];
            a[2] = v[2];
            int n = 3;
            for (int ax = 0; ax < 3 && n > 0; ++ax) {
              n = clip_polygon(a, n, b, ax, cmin[ax] - eps, true);
              n = clip_polygon(b, n, a, ax, cmax[ax] + eps, false);
            }
            if (n == 0) continue;
            Box cb;
            for (int q = 0; q < n; ++q) cb.expand(a[q]);
            cb.lo = vmax(cb.lo, cmin) - Vec3(pad);
            cb.hi = vmin(cb.hi, cmax) + Vec3(pad);
            int64_t id = i + int64_t(grid_.n) * (j + int64_t(grid_.n) * k);
            auto it = out.find(id);
            if (it == out.end()) out.emplace(id, cb);
            else it->second.merge(cb);
          }
    }
  };
  ThreadErrors errors;
  std::vector<std::thread> pool;
  for (int t = 0; t < T; ++t) pool.emplace_back([&, t] { errors.run([&] { work(t); }); });
  for (auto& th : pool) th.join();
  errors.rethrow();
  auto boxes = std::make_shared<BoxMap>(std::move(local[0]));
  for (int t = 1; t < T; ++t)
    for (auto& kv : local[t]) {
      auto it = boxes->find(kv.first);
      if (it == boxes->end()) boxes->emplace(kv.first, kv.second);
      else it->second.merge(kv.second);
    }
  boxes_ = boxes;
  if (cache && !(stop_ && stop_->load())) {  // an abandoned build is incomplete: never cache it
    cache->scene = &sc;
    cache->version = sc.geometry_version();
    cache->grid = grid_;
    cache->boxes = boxes_;
    ++cache->builds;
  }
}

void Guide::init_pixels() {
  const Scene& sc = *scene_;
  const Camera& cam = cam_;
  pixels_.assign(size_t(width_) * height_, GuidePixel());
  parallel_for(threads_, size_t(height_), [&](size_t y) {
    if (stop_ && stop_->load()) return;  // Esc: the rows left stay invalid; the guide is discarded
    for (int x = 0; x < width_; ++x) {
      GuidePixel& gp = pixels_[y * width_ + x];
      Ray ray;
      cam.generate_ray(x + 0.5f, float(y) + 0.5f, &ray);
      Hit h;
      if (!sc.intersect(ray, &h)) continue;
      const Vec3 d = ray.d;
      SurfacePoint sp = sc.surface(h, d);
      gp.valid = true;
      gp.p = sp.p;
      bool front = dot(-d, sp.ng) >= 0;
      gp.ng = front ? sp.ng : -sp.ng;
      gp.ns = front ? sp.ns : -sp.ns;
      gp.wo = -d;
      gp.material = sp.material;
      gp.inst = sp.inst;
      gp.prim = sp.prim;
      gp.b1 = sp.b1;
      gp.b2 = sp.b2;
    }
  });
  if (stop_ && stop_->load()) return;  // Esc: skip the superpixels (a serial pass over every pixel)
  // Superpixels: SLIC-style, centres at tile centres, one assignment pass over 3x3 tiles.
  const int S = set_.superpixel_size;
  sp_x_ = (width_ + S - 1) / S;
  sp_y_ = (height_ + S - 1) / S;
  n_sp_ = sp_x_ * sp_y_;
  std::vector<int> centre(n_sp_, -1);
  for (int ty = 0; ty < sp_y_; ++ty)
    for (int tx = 0; tx < sp_x_; ++tx) {
      int x0 = tx * S, y0 = ty * S, x1 = std::min(width_, x0 + S), y1 = std::min(height_, y0 + S);
      int cx = std::min(x0 + S / 2, (x0 + x1) / 2), cy = std::min(y0 + S / 2, (y0 + y1) / 2);
      int best = -1;
      long bd = -1;
      // Background centre: move it to the nearest valid pixel of its tile (or drop the superpixel).
      for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) {
          if (!pixels_[size_t(y) * width_ + x].valid) continue;
          long dd = long(x - cx) * (x - cx) + long(y - cy) * (y - cy);
          if (best < 0 || dd < bd) {
            best = y * width_ + x;
            bd = dd;
          }
        }
      centre[ty * sp_x_ + tx] = best;
    }
  float extent = grid_.cell * grid_.n;
  // Eq. 2 with the reference's constants, made scale-free: positions relative to a 10-unit scene.
  float wu = set_.w_u * sqr(extent / 10.0f) * sqr(32.0f / S);
  sp_members_.assign(n_sp_, {});
  for (size_t i = 0; i < pixels_.size(); ++i) {
    GuidePixel& gp = pixels_[i];
    if (!gp.valid) continue;
    int px = int(i % width_), py = int(i / width_);
    int tx = px / S, ty = py / S;
    float D[9];
    int id[9];
    bool pen[9];
    int nc = 0;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        int ux = tx + dx, uy = ty + dy;
        if (ux < 0 || uy < 0 || ux >= sp_x_ || uy >= sp_y_) continue;
        int c = centre[uy * sp_x_ + ux];
        if (c < 0) continue;
        const GuidePixel& cp = pixels_[c];
        int cxp = c % width_, cyp = c / width_;
        Vec3 dp = gp.p - cp.p;
        D[nc] = dot(dp, dp) + wu * float((px - cxp) * (px - cxp) + (py - cyp) * (py - cyp));
        pen[nc] = dot(gp.ng, cp.ng) <= 0.01f;  // Eq. 3: normals that disagree are last resorts
        id[nc] = uy * sp_x_ + ux;
        ++nc;
      }
    if (nc == 0) {
      gp.valid = false;
      continue;
    }
    int order[9];
    for (int k = 0; k < nc; ++k) order[k] = k;
    std::sort(order, order + nc, [&](int a, int b) {
      if (pen[a] != pen[b]) return !pen[a];
      return D[a] < D[b] || (D[a] == D[b] && id[a] < id[b]);
    });
    gp.label = id[order[0]];
    sp_members_[gp.label].push_back(int(i));
    int nf = set_.fuzzy ? std::min(nc, 4) : 1;
    if (D[order[0]] <= 0) nf = 1;  // the centre pixel itself
    float wsum = 0;
    for (int k = 0; k < nf; ++k) {
      gp.cand[k] = id[order[k]];
      gp.w[k] = nf == 1 ? 1.0f : 1.0f / std::max(D[order[k]], 1e-20f);
      wsum += gp.w[k];
    }
    for (int k = 0; k < nf; ++k) gp.w[k] /= wsum;
  }
  stats_.superpixels = n_sp_;
}

void Guide::begin_pass(int pass, int ntiles) {
  pass_ = pass;
  tile_records_.assign(ntiles, {});
  if (path_mode()) {
    tile_path_records_.resize(ntiles);  // keep each tile's capacity: no reallocation every pass
    for (auto& v : tile_path_records_) v.clear();
    tile_counts_.assign(ntiles, PathGuideCounts());
    merged_tiles_ = 0;
    pass_records_ = 0;
    // Rebuild when the records have doubled (and early on): O(log) rebuilds.
    if (pass <= 4 || stats_.injections >= stats_.injections_at_last_rebuild * 2 + 1) rebuild_regions();
    if (primary_superpixels() && rebuild_scheduled(pass) && !acc_.empty()) rebuild_voxels();
    return;
  }
  if (set_.reference_mode) {
    reference_injection(pass);
    rebuild();
  } else if (rebuild_scheduled(pass) && !acc_.empty()) {
    rebuild();
  }
}

bool Guide::merge_next_tile() {
  if (!path_mode() || merged_tiles_ >= int(tile_path_records_.size())) return false;
  auto t0 = std::chrono::steady_clock::now();
  std::vector<PathRecord>& recs = tile_path_records_[merged_tiles_];
  regions_.add(recs);
  stats_.merge_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  pass_records_ += recs.size();
  stats_.path.add(tile_counts_[merged_tiles_]);
  recs.clear();
  ++merged_tiles_;
  return true;
}

void Guide::end_pass() {
  if (path_mode()) {
    auto t0 = std::chrono::steady_clock::now();
    while (merge_next_tile()) {}
    stats_.merge_tail_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    stats_.injections += pass_records_;
    stats_.injections_per_pass.push_back(pass_records_);
    if (primary_superpixels())  // the superpixel tables' injections (vertex 1's NEE)
      for (size_t t = 0; t < tile_records_.size(); ++t)
        stats_.primary_injections += merge(tile_records_[t], uint64_t(pass_));
    return;
  }
  if (set_.reference_mode) return;
  uint64_t merged = 0;
  for (size_t t = 0; t < tile_records_.size(); ++t) merged += merge(tile_records_[t], uint64_t(pass_));
  stats_.injections += merged;
  stats_.injections_per_pass.push_back(merged);
  tile_records_.clear();
}

uint64_t Guide::merge(const std::vector<Injection>& recs, uint64_t salt) {
  uint64_t merged = 0;
  for (const Injection& r : recs) {
    if (r.cell < 0 || !(r.value > 0) || !std::isfinite(r.value)) continue;  // lit samples only (reference)
    VoxelAcc& a = acc_[r.cell];
    a.sum += r.value;
    a.count += 1;
    // Reservoir of 4 representative hit points per voxel.
    uint32_t k = a.seen++;
    if (k < 4) {
      a.rep[k] = r.y;
      a.rep_n[k] = r.ny;
    } else {
      Rng rng(seed_ ^ 0x5bd1e995u, uint64_t(r.cell), (salt << 32) + k);
      uint32_t j = rng.next() % (k + 1);
      if (j < 4) {
        a.rep[j] = r.y;
        a.rep_n[j] = r.ny;
      }
    }
    ++merged;
  }
  return merged;
}

void Guide::reference_injection(int pass) {
  // The paper's per-frame pipeline: a separate BSDF sample per pixel feeds this pass's tables only.
  acc_.clear();
  const Scene& sc = *scene_;
  const Camera& cam = cam_;
  std::vector<std::vector<Injection>> rows(height_);
  parallel_for(threads_, size_t(height_), [&](size_t y) {
    for (int x = 0; x < width_; ++x) {
      size_t pix = y * width_ + x;
      Rng rng(seed_ ^ 0x9e3779b97f4a7c15ULL, pix, uint64_t(pass));
      Ray ray;
      cam.generate_ray(x + rng.uniform(), float(y) + rng.uniform(), &ray);
      Hit h;
      if (!sc.intersect(ray, &h)) continue;
      const Vec3 d = ray.d;
      SurfacePoint sp = sc.surface(h, d);
      Bsdf b;
      surface_bsdf(sc, sp, -d, &b);
      BsdfSample bs;
      float ul = rng.uniform();
      Vec2 u2{rng.uniform(), rng.uniform()};
      if (!b.sample(-d, ul, u2, &bs)) continue;
      Hit h2;
      if (!sc.intersect(Ray{offset_ray_origin(sp.p, sp.ng, bs.wi), bs.wi}, &h2)) continue;
      SurfacePoint sy = sc.surface(h2, bs.wi);
      Bsdf by;
      surface_bsdf(sc, sy, -bs.wi, &by);
      Color D = direct_light_nee(sc, sy, by, -bs.wi, rng);
      rows[y].push_back(Injection{grid_.voxel(sy.p), max_comp(D), sy.p, dot(sy.ng, bs.wi) < 0 ? sy.ng : -sy.ng});
    }
  });
  for (size_t y = 0; y < rows.size(); ++y) stats_.injections += merge(rows[y], uint64_t(pass));
}

int Guide::populated_index(int64_t cell) const {
  if (cell < 0) return -1;
  if (!dense_index_.empty()) return dense_index_[size_t(cell)];
  auto it = pop_index_.find(cell);
  return it == pop_index_.end() ? -1 : it->second;
}

int Guide::cluster_of(int64_t cell) const {
  int i = populated_index(cell);
  return i < 0 ? -1 : pop_[i].cluster;
}

float Guide::importance_of(int64_t cell) const {
  int i = populated_index(cell);
  return i < 0 ? 0.0f : pop_[i].E;
}

void Guide::rebuild() {
  if (path_mode()) {
    rebuild_regions();
    if (primary_superpixels() && !acc_.empty()) rebuild_voxels();
    return;
  }
  rebuild_voxels();
}

void Guide::rebuild_regions() {
  auto t0 = std::chrono::steady_clock::now();
  ++generation_;
  regions_.rebuild();
  regions_ready_ = regions_.ready();
  if (regions_ready_) ++stats_.rebuilds;
  stats_.last_rebuild_pass = pass_;
  stats_.injections_at_last_rebuild = stats_.injections;
  stats_.region_tables = regions_.num_tables();
  stats_.region_entries = regions_.num_entries();
  stats_.build_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The paper's tables from the accumulated voxels, in its steps: (a) populated voxels and their
// importance, (b, c) visibility signatures against representative shading points, (d) supervoxel
// clusters, (e) per-cluster voxel CDFs, (f) the superpixel x supervoxel matrix. global_only stops
// after one cluster of all voxels (the global tables).
void Guide::rebuild_voxels() {
  auto t0 = std::chrono::steady_clock::now();
  ++generation_;
  const uint64_t rb = uint64_t(stats_.rebuilds + 1);
  const int n = collect_populated();
  cluster_voxels_.clear();
  cluster_cdf_.clear();
  cluster_I_.clear();
  sp_cdf_.clear();
  sp_pmf_.clear();
  sp_total_.assign(n_sp_, 0.0f);
  n_clusters_ = 0;
  if (n == 0) {
    ready_ = false;
    return;
  }
  if (!set_.global_only) {
    cluster_supervoxels(visibility_signatures(rb));
  } else {
    n_clusters_ = 1;
    for (auto& p : pop_) p.cluster = 0;
  }
  build_cluster_cdfs();
  if (!set_.global_only) build_superpixel_tables(rb);
  // A rebuild abandoned on Esc leaves its tables half filled: the guide is not used again (the
  // render stops at its next tile; the renderer is discarded).
  ready_ = !(stop_ && stop_->load());
  stats_.populated = n;
  stats_.clusters = n_clusters_;
  stats_.build_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (path_mode()) return;  // PATH counts and schedules its region rebuilds
  ++stats_.rebuilds;
  stats_.last_rebuild_pass = pass_;
  stats_.injections_at_last_rebuild = stats_.injections;
}

// (a) Populated voxels with geometry, sorted by cell for determinism; importance E = mean radiance
// x the two largest box extents (the largest face). Also the global CDF over them. Returns their count.
int Guide::collect_populated() {
  std::vector<int64_t> cells;
  cells.reserve(acc_.size());
  for (auto& kv : acc_)
    if (kv.second.count > 0 && kv.second.sum > 0) cells.push_back(kv.first);
  std::sort(cells.begin(), cells.end());
  for (const Populated& p : pop_)
    if (!dense_index_.empty()) dense_index_[size_t(p.cell)] = -1;
  pop_.clear();
  pop_index_.clear();
  if (dense_index_.empty() && grid_.n <= 128) dense_index_.assign(size_t(grid_.n) * grid_.n * grid_.n, -1);
  for (int64_t c : cells) {
    auto bit = boxes_->find(c);
    if (bit == boxes_->end() || bit->second.empty()) continue;  // no geometry: never guidable
    const VoxelAcc& a = acc_[c];
    Vec3 e = bit->second.extent();
    float ex[3] = {e.x, e.y, e.z};
    std::sort(ex, ex + 3);
    float E = float(a.sum / a.count) * ex[1] * ex[2];
    if (!(E > 0) || !std::isfinite(E)) continue;
    Populated p;
    p.cell = c;
    p.box = bit->second;
    p.E = E;
    p.cluster = 0;
    p.y = a.rep[0];
    p.ny = a.rep_n[0];
    if (!dense_index_.empty()) dense_index_[size_t(c)] = int(pop_.size());
    else pop_index_[c] = int(pop_.size());
    pop_.push_back(p);
  }
  const int n = int(pop_.size());
  global_cdf_.resize(n);
  double acc = 0;
  for (int i = 0; i < n; ++i) {
    acc += pop_[i].E;
    global_cdf_[i] = float(acc);
  }
  global_total_ = float(acc);
  return n;
}

// (b) 128 stratified representative shading points (16 x 8 cells of the film, jittered per
// rebuild `rb`), then (c) per populated voxel a 128-bit signature: which of them it sees.
std::vector<Guide::VisibilitySig> Guide::visibility_signatures(uint64_t rb) const {
  const Scene& sc = *scene_;
  const int n = int(pop_.size());
  struct Rep {
    bool valid = false;
    Vec3 p, n;
  };
  std::vector<Rep> reps(128);
  for (int k = 0; k < 128; ++k) {
    int cx = k % 16, cy = k / 16;
    Rng rng(seed_ ^ 0x2545f4914f6cdd1dULL, uint64_t(k), rb);
    for (int tries = 0; tries < 8 && !reps[k].valid; ++tries) {
      int x = std::min(width_ - 1, int((cx + rng.uniform()) * width_ / 16));
      int y = std::min(height_ - 1, int((cy + rng.uniform()) * height_ / 8));
      const GuidePixel& gp = pixels_[size_t(y) * width_ + x];
      if (gp.valid) {
        reps[k].valid = true;
        reps[k].p = gp.p;
        reps[k].n = gp.ns;
      }
    }
  }
  // (c) 128-bit visibility signature per populated voxel.
  std::vector<VisibilitySig> sig(n);
  parallel_for(threads_, size_t(n), [&](size_t i) {
    if (stop_ && stop_->load()) return;  // Esc: the tables are left unusable (ready_ false)
    const Populated& v = pop_[i];
    for (int k = 0; k < 128; ++k) {
      const Rep& r = reps[k];
      if (!r.valid) continue;
      Vec3 d = r.p - v.y;
      float dist = length(d);
      if (!(dist > 0)) continue;
      d = d / dist;
      if (dot(v.ny, d) < 0 || dot(r.n, -d) < 0) continue;
      Vec3 o = offset_ray_origin(v.y, v.ny, d);
      if (!sc.occluded(Ray{o, d, 0, dist * (1 - 1e-3f)})) sig[i].b[k >> 6] |= 1ULL << (k & 63);
    }
  });
  return sig;
}

// (d) k-means++ seeding with a fixed cluster count, then one assignment pass (the paper's Eq. 4:
// signature Hamming distance + w_e x importance difference).
void Guide::cluster_supervoxels(const std::vector<VisibilitySig>& sig) {
  const int n = int(pop_.size());
  float meanE = float(global_total_ / n);
  auto dist = [&](int a, int b) {
    return float(sig[a].distance(sig[b])) + set_.w_e * std::fabs(pop_[a].E - pop_[b].E) / meanE;
  };
  Rng krng(seed_ ^ 0x12345678ULL, 77, 0);  // fixed seed: stable clusters across rebuilds
  std::vector<int> cand;
  if (n <= 1024) {
    for (int i = 0; i < n; ++i) cand.push_back(i);
  } else {
    for (int i = 0; i < 1024; ++i) cand.push_back(int(krng.next() % uint32_t(n)));
  }
  int C = std::min<int>(set_.supervoxels, int(cand.size()));
  std::vector<int> seeds{cand[0]};
  std::vector<float> D(cand.size(), kInf);
  while (int(seeds.size()) < C) {
    double tot = 0;
    for (size_t j = 0; j < cand.size(); ++j) {
      D[j] = std::min(D[j], dist(cand[j], seeds.back()));
      tot += double(D[j]) * D[j];
    }
    if (!(tot > 0)) break;  // every candidate coincides with a seed
    double u = krng.uniform() * tot, a = 0;
    size_t pick = cand.size() - 1;
    for (size_t j = 0; j < cand.size(); ++j) {
      a += double(D[j]) * D[j];
      if (a > u) {
        pick = j;
        break;
      }
    }
    seeds.push_back(cand[pick]);
  }
  n_clusters_ = int(seeds.size());
  parallel_for(threads_, size_t(n), [&](size_t i) {
    int best = 0;
    float bd = kInf;
    for (int c = 0; c < n_clusters_; ++c) {
      float dd = dist(int(i), seeds[c]);
      if (dd < bd) {
        bd = dd;
        best = c;
      }
    }
    pop_[i].cluster = best;
  });
}

// (e) Per-cluster voxel CDFs by importance.
void Guide::build_cluster_cdfs() {
  const int n = int(pop_.size());
  cluster_voxels_.assign(n_clusters_, {});
  for (int i = 0; i < n; ++i) cluster_voxels_[pop_[i].cluster].push_back(i);
  cluster_cdf_.assign(n_clusters_, {});
  cluster_I_.assign(n_clusters_, 0.0f);
  for (int c = 0; c < n_clusters_; ++c) {
    double s = 0;
    for (int i : cluster_voxels_[c]) {
      s += pop_[i].E;
      cluster_cdf_[c].push_back(float(s));
    }
    cluster_I_[c] = float(s);
  }
}

// (f) The superpixel x supervoxel matrix: 32 visibility x BSDF trials per pair, normalised per
// superpixel into its pmf and CDF. Esc leaves rows unfilled (ready_ stays false).
void Guide::build_superpixel_tables(uint64_t rb) {
  const Scene& sc = *scene_;
  // (f) superpixel x supervoxel matrix: 32 visibility x BSDF trials per pair.
  sp_pmf_.assign(size_t(n_sp_) * n_clusters_, 0.0f);
  sp_cdf_.assign(size_t(n_sp_) * n_clusters_, 0.0f);
  parallel_for(threads_, size_t(n_sp_), [&](size_t s) {
    const auto& members = sp_members_[s];
    if (members.empty() || (stop_ && stop_->load())) return;
    float* pm = &sp_pmf_[s * n_clusters_];
    for (int c = 0; c < n_clusters_; ++c) {
      const auto& vox = cluster_voxels_[c];
      if (vox.empty()) continue;
      Rng rng(seed_ ^ 0xabcdef12345ULL, s * 1024 + c, rb);
      float M = 0;
      for (int t = 0; t < 32; ++t) {
        const GuidePixel& q = pixels_[members[rng.next() % members.size()]];
        const Populated& v = pop_[vox[rng.next() % vox.size()]];
        const VoxelAcc& a = acc_.at(v.cell);
        uint32_t nrep = std::min<uint32_t>(4, a.seen);
        uint32_t r = rng.next() % std::max<uint32_t>(1, nrep);
        Vec3 y = a.rep[r], ny = a.rep_n[r];
        Vec3 d = y - q.p;
        float dl = length(d);
        if (!(dl > 0)) continue;
        d = d / dl;
        if (dot(ny, -d) <= 1e-4f || dot(q.ng, d) <= 1e-4f) continue;
        if (sc.occluded(Ray{offset_ray_origin(q.p, q.ng, d), d, 0, dl * (1 - 1e-3f)})) continue;
        SurfacePoint sp;
        sp.p = q.p;
        sp.ng = q.ng;
        sp.ns = q.ns;
        sp.material = q.material;
        sp.inst = q.inst;
        sp.prim = q.prim;
        sp.b1 = q.b1;
        sp.b2 = q.b2;
        Bsdf b;
        surface_bsdf(sc, sp, q.wo, &b);
        float pdf;
        M += max_comp(b.eval(q.wo, d, &pdf));
      }
      pm[c] = cluster_I_[c] * M / 32;
    }
    float* cd = &sp_cdf_[s * n_clusters_];
    float acc2 = 0;
    for (int c = 0; c < n_clusters_; ++c) {
      acc2 += pm[c];
      cd[c] = acc2;
    }
    sp_total_[s] = acc2;
    if (acc2 > 0)
      for (int c = 0; c < n_clusters_; ++c) pm[c] /= acc2;
  });
}

int Guide::choose_superpixel(size_t pixel, float u) const {
  if (!ready_) return -1;
  if (set_.global_only) return global_total_ > 0 ? 0 : -1;
  const GuidePixel& gp = pixels_[pixel];
  if (!gp.valid) return -1;
  float w[4], ws = 0;
  for (int k = 0; k < 4; ++k) {
    w[k] = (gp.cand[k] >= 0 && sp_total_[gp.cand[k]] > 0) ? gp.w[k] : 0.0f;
    ws += w[k];
  }
  if (!(ws > 0)) return -1;  // empty distribution: the BSDF sample alone covers everything
  float t = u * ws, a = 0;
  for (int k = 0; k < 4; ++k) {
    if (w[k] <= 0) continue;
    a += w[k];
    if (t < a) return gp.cand[k];
  }
  for (int k = 3; k >= 0; --k)
    if (w[k] > 0) return gp.cand[k];
  return -1;
}

float Guide::voxel_term(int pi, const Vec3& x, int64_t own, const Vec3* wi, BoxFaces* faces) const {
  const Populated& v = pop_[pi];
  if (v.cell == own) return 0;  // the shading point's own voxel is excluded on both sides
  *faces = box_faces(v.box, x);
  if (faces->count == 0 || !(faces->omega > 0)) return 0;
  if (wi && !ray_hits_box(v.box, x, *wi)) return 0;
  return 1 / faces->omega;
}

bool Guide::sample(int s, const Vec3& x, int64_t own, float u_c, float u_v, float u_f, Vec2 u, Vec3* wi,
                   int64_t* target, float* pdf) const {
  if (set_.global_only) return sample_global(x, own, u_v, u_f, u, wi, target, pdf);
  if (s < 0 || !ready_ || !(sp_total_[s] > 0)) return false;
  const float* cdf = &sp_cdf_[size_t(s) * n_clusters_];
  int c = sample_cdf(cdf, n_clusters_, u_c);
  if (c < 0) return false;
  const auto& ccdf = cluster_cdf_[c];
  int k = sample_cdf(ccdf.data(), int(ccdf.size()), u_v);
  if (k < 0) return false;
  int pi = cluster_voxels_[c][k];
  BoxFaces faces;
  float inv_omega = voxel_term(pi, x, own, nullptr, &faces);
  if (!(inv_omega > 0)) return false;
  if (!sample_box_direction(faces, x, u_f, u, wi)) return false;
  *target = pop_[pi].cell;
  *pdf = sp_pmf_[size_t(s) * n_clusters_ + c] * (pop_[pi].E / cluster_I_[c]) * inv_omega;
  return *pdf > 0;
}

float Guide::pdf(int s, const Vec3& x, int64_t own, const Vec3& wi, const Vec3& y) const {
  if (set_.global_only) return pdf_global(x, own, wi, y);
  return pdf_cell(s, x, own, wi, grid_.voxel(y));
}

float Guide::pdf_cell(int s, const Vec3& x, int64_t own, const Vec3& wi, int64_t cell) const {
  if (s < 0 || !ready_ || !(sp_total_[s] > 0)) return 0;
  int pi = populated_index(cell);
  if (pi < 0) return 0;
  BoxFaces faces;
  float inv_omega = voxel_term(pi, x, own, &wi, &faces);
  if (!(inv_omega > 0)) return 0;
  int c = pop_[pi].cluster;
  return sp_pmf_[size_t(s) * n_clusters_ + c] * (pop_[pi].E / cluster_I_[c]) * inv_omega;
}

bool Guide::sample_global(const Vec3& x, int64_t own, float u_v, float u_f, Vec2 u, Vec3* wi, int64_t* target,
                          float* pdf) const {
  if (!ready_ || !(global_total_ > 0)) return false;
  int pi = sample_cdf(global_cdf_.data(), int(global_cdf_.size()), u_v);
  if (pi < 0) return false;
  BoxFaces faces;
  float inv_omega = voxel_term(pi, x, own, nullptr, &faces);
  if (!(inv_omega > 0)) return false;
  if (!sample_box_direction(faces, x, u_f, u, wi)) return false;
  *target = pop_[pi].cell;
  *pdf = pop_[pi].E / global_total_ * inv_omega;
  return *pdf > 0;
}

float Guide::pdf_global(const Vec3& x, int64_t own, const Vec3& wi, const Vec3& y) const {
  if (!ready_ || !(global_total_ > 0)) return 0;
  int pi = populated_index(grid_.voxel(y));
  if (pi < 0) return 0;
  BoxFaces faces;
  float inv_omega = voxel_term(pi, x, own, &wi, &faces);
  return inv_omega > 0 ? pop_[pi].E / global_total_ * inv_omega : 0;
}

std::vector<Guide::VoxelInfo> Guide::voxels() const {
  std::vector<VoxelInfo> out;
  for (const Populated& p : pop_) {
    const VoxelAcc& a = acc_.at(p.cell);
    out.push_back(VoxelInfo{p.cell, p.box, p.E, p.cluster, float(a.sum / std::max(1u, a.count)), a.count});
  }
  return out;
}

std::vector<float> Guide::superpixel_table() const { return sp_pmf_; }

template <class V>
static size_t vec_bytes(const V& v) {
  return v.capacity() * sizeof(typename V::value_type);
}
template <class V>
static size_t nested_bytes(const V& v) {
  size_t b = vec_bytes(v);
  for (const auto& x : v) b += vec_bytes(x);
  return b;
}

size_t Guide::memory_bytes() const {
  constexpr size_t kMapNode = 48;  // an unordered_map node's overhead (next, hash, allocation)
  size_t b = vec_bytes(pixels_) + nested_bytes(tile_records_) + nested_bytes(tile_path_records_) +
             vec_bytes(tile_counts_) + nested_bytes(sp_members_) + vec_bytes(pop_) + vec_bytes(dense_index_) +
             vec_bytes(cluster_I_) + nested_bytes(cluster_voxels_) + nested_bytes(cluster_cdf_) +
             vec_bytes(global_cdf_) + vec_bytes(sp_cdf_) + vec_bytes(sp_pmf_) + vec_bytes(sp_total_);
  b += acc_.size() * (sizeof(std::pair<int64_t, VoxelAcc>) + kMapNode);
  b += pop_index_.size() * (sizeof(std::pair<int64_t, int>) + kMapNode);
  if (boxes_) b += boxes_->size() * (sizeof(std::pair<int64_t, Box>) + kMapNode);
  b += size_t(stats_.region_entries) * 16 + size_t(stats_.region_tables) * 64;
  return b;
}

}  // namespace vxpg
