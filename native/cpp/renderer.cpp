#include "renderer.h"

#include "cancel.h"

#include "parallel.h"

#include <chrono>
#include <ctime>
#include <stdexcept>
#include <thread>
#if defined(__SSE2__)
#include <pmmintrin.h>
#include <xmmintrin.h>
#endif

namespace vxpg {

constexpr int kTile = 16;
// Work weights of the adaptive trial, in rays (with their shading, at the median scene's cost
// per ray) per guide query and per learning record: fitted by bench/bench_guiding_cost.py
// (bench/results/guiding_cost.md; PATH fits the measured CPU time within 6.5 % median).
constexpr double kPathEvalWeight = 0.47, kPathRecordWeight = 0.50;
constexpr double kPaperEvalWeight = 2.47, kPaperRecordWeight = 0.0;

double process_cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + ts.tv_nsec * 1e-9;
}

void Film::allocate(int w, int h) {
  width = w;
  height = h;
  size_t n = size_t(w) * size_t(h);
  combined.assign(4 * n, 0.0f);
  count.assign(n, 0.0f);
  normal.assign(3 * n, 0.0f);
  albedo.assign(3 * n, 0.0f);
  dnormal.assign(3 * n, 0.0f);
  depth.assign(n, 1e10f);
  position.assign(3 * n, 0.0f);
  object_index.assign(n, 0.0f);
  supervoxel.assign(3 * n, 0.0f);
  importance.assign(n, 0.0f);
  guide_pdf.assign(n, 0.0f);
  attempts.assign(n, 0.0f);
  accepts.assign(n, 0.0f);
}

size_t Film::bytes() const {
  size_t n = 0;
  for (const auto* v : {&combined, &count, &normal, &albedo, &dnormal, &depth, &position, &object_index, &supervoxel,
                        &importance, &guide_pdf, &attempts, &accepts})
    n += v->capacity();
  return n * sizeof(float);
}

size_t Renderer::memory_bytes() const {
  return film_.bytes() + convergence_.memory_bytes() + (guide_ ? guide_->memory_bytes() : 0) +
         (trial_ ? trial_->memory_bytes() : 0);
}

size_t Renderer::bytes_per_pixel(const RenderSettings& s) {
  size_t b = Film::kFloatsPerPixel * sizeof(float);
  if (s.adaptive.enabled && s.adaptive.threshold > 0) b += PixelConvergence::kBytesPerPixel;
  if (s.guide.enabled) {
    b += sizeof(GuidePixel);
    b += kRecordsPerPixel * (s.guide.estimator == GuideEstimator::Path ? sizeof(PathRecord) : sizeof(Injection));
    if (s.guide.adaptive) b += GuidingTrial::kBytesPerPixel;
  }
  return b;
}

// Stable pseudo-random colour for an id (debug passes).
static Color hash_color(int64_t id) {
  if (id < 0) return Color(0);
  uint64_t h = mix64(uint64_t(id) * 0x9e3779b97f4a7c15ULL + 0x1234567ULL);
  return Color(0.15f + 0.85f * float(h & 0xFF) / 255, 0.15f + 0.85f * float((h >> 8) & 0xFF) / 255,
               0.15f + 0.85f * float((h >> 16) & 0xFF) / 255);
}

Renderer::Renderer(std::shared_ptr<Scene> scene, const RenderSettings& settings, int threads, const Camera* camera,
                   const std::atomic<bool>* stop, GuideCache* cache)
    : scene_(std::move(scene)), stop_(stop), settings_(settings) {
  if (!scene_ || !scene_->committed()) throw std::runtime_error("Renderer: scene is not committed");
  camera_ = camera ? *camera : scene_->camera();
  const Camera& c = camera_;
  if (c.width <= 0 || c.height <= 0) throw std::runtime_error("Renderer: resolution must be positive");
  filter_.build(settings_.filter_type == 0 ? FilterType::Box : FilterType::BlackmanHarris, settings_.filter_width);
  convergence_ = PixelConvergence(settings_.adaptive, c.width, c.height, kTile);
  tiles_x_ = (c.width + kTile - 1) / kTile;
  tiles_y_ = (c.height + kTile - 1) / kTile;
  if (settings_.guide.enabled) {
    int nt = threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency()));
    guide_ = std::make_unique<Guide>(scene_, c, settings_.guide, c.width, c.height, settings_.seed, nt, stop_, cache);
    if (stop_ && stop_->load()) throw Cancelled("cancelled while preparing the guide");
    if (settings_.guide.adaptive) {
      const GuideSettings& g = settings_.guide;
      const bool path = guide_->path_mode();
      double q = g.adaptive_query_cost >= 0 ? g.adaptive_query_cost : path ? kPathEvalWeight : kPaperEvalWeight;
      double rc = g.adaptive_record_cost >= 0 ? g.adaptive_record_cost : path ? kPathRecordWeight : kPaperRecordWeight;
      trial_ = std::make_unique<GuidingTrial>(c.width, c.height, g.adaptive_warmup, g.adaptive_passes, q, rc);
    }
  }
  // After the guide's set-up, which Esc can stop: a 4K film is ~0.9 GB to zero-fill (0.5 s here)
  // that a cancelled render would only free again.
  film_.allocate(c.width, c.height);
}

// Render threads flush denormals to zero (FTZ/DAZ, as Cycles' render threads): throughput and
// pdf products deep in a path can underflow into the slow denormal range for no visible gain.
// The flags are per thread and these threads end with their pass, so nothing else is affected.
static void flush_denormals() {
#if defined(__SSE2__)
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
  _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
#endif
}

Color superpixel_color(const Guide& g, size_t pixel) {
  const GuidePixel& gp = g.pixel(pixel);
  Color c(0);
  for (int k = 0; k < 4; ++k)
    if (gp.cand[k] >= 0) c += hash_color(gp.cand[k]) * gp.w[k];
  return c;
}

std::vector<FilmPass> Renderer::passes() const {
  const Film& f = film_;
  const size_t n = size_t(f.width) * f.height;
  std::vector<float> comb(4 * n), nrm(3 * n), alb(3 * n), dn(3 * n);
  for (size_t i = 0; i < n; ++i) {
    float c = f.count[i], inv = c > 0 ? 1 / c : 0;
    for (int k = 0; k < 4; ++k) comb[4 * i + k] = f.combined[4 * i + k] * inv;
    Vec3 nv(f.normal[3 * i], f.normal[3 * i + 1], f.normal[3 * i + 2]);
    float l = length(nv);
    for (int k = 0; k < 3; ++k) {
      nrm[3 * i + k] = l > 0 ? nv[k] / l : 0;
      alb[3 * i + k] = f.albedo[3 * i + k] * inv;
      dn[3 * i + k] = f.dnormal[3 * i + k] * inv;
    }
  }
  std::vector<FilmPass> out{{"Combined", 4, std::move(comb)},        {"Depth", 1, f.depth},
                            {"Normal", 3, std::move(nrm)},           {"Position", 3, f.position},
                            {"Denoising Albedo", 3, std::move(alb)}, {"Denoising Normal", 3, std::move(dn)},
                            {"Object Index", 1, f.object_index},     {"Sample Count", 1, f.count}};
  if (!guide_) return out;
  std::vector<float> spc(3 * n), svc(3 * n), imp(n), gp(n), acc(n);
  for (size_t i = 0; i < n; ++i) {
    float c = f.count[i], inv = c > 0 ? 1 / c : 0;
    Color sc = superpixel_color(*guide_, i);
    for (int k = 0; k < 3; ++k) {
      spc[3 * i + k] = sc[k];
      svc[3 * i + k] = f.supervoxel[3 * i + k] * inv;
    }
    imp[i] = f.importance[i] * inv;
    gp[i] = f.guide_pdf[i] * inv;
    acc[i] = f.attempts[i] > 0 ? f.accepts[i] / f.attempts[i] : 0;
  }
  out.push_back({"VXPG Superpixel", 3, std::move(spc)});
  out.push_back({"VXPG Supervoxel", 3, std::move(svc)});
  out.push_back({"VXPG Voxel Importance", 1, std::move(imp)});
  out.push_back({"VXPG Guide PDF", 1, std::move(gp)});
  out.push_back({"VXPG Guided Acceptance", 1, std::move(acc)});
  return out;
}

// What pass k samples from may depend on passes < k: the guide's tables, the adaptive trial's
// decision. In one Sobol sequence over all passes, pass k's points are stratified against, so
// correlated with, the points that shaped that dependence, and the image is biased (measured:
// +0.2 % on the Cornell box, PATH with c = 0.3, 64 seeds, z = 6; 0 with independent numbers).
// So each change of that dependence starts a generation: a fresh Owen scramble whose sample
// indices restart at 0, independent of every earlier point. Unguided renders: one generation,
// the plain sequence. (The RANDOM pattern is independent across passes anyway.)
void Renderer::begin_sample_generation(int pass) {
  const int64_t key = (guide_ ? int64_t(guide_->generation()) : 0) * 4 + (trial_ ? int(trial_->decision()) : 0);
  if (pass > 0 && key == gen_key_) return;
  gen_key_ = key;
  if (pass == 0) {
    gen_seed_ = settings_.seed;
    gen_start_ = 0;
    return;
  }
  ++gen_count_;
  gen_seed_ = mix64(settings_.seed + 0x9e3779b97f4a7c15ULL * uint64_t(gen_count_));
  gen_start_ = pass;
}

void Renderer::render_tile(int pass, int tile, bool guided, ThreadTally* tally) {
  const Camera& cam = camera_;
  const int W = film_.width, H = film_.height;
  int x0 = (tile % tiles_x_) * kTile, y0 = (tile / tiles_x_) * kTile;
  int x1 = std::min(W, x0 + kTile), y1 = std::min(H, y0 + kTile);
  Vec3 cam_pos = cam.position(), cam_fwd = cam.forward();
  Frame cam_frame;
  cam_frame.s = normalize(cam.cam_to_world.vector(Vec3(1, 0, 0)));
  cam_frame.t = normalize(cam.cam_to_world.vector(Vec3(0, 1, 0)));
  cam_frame.n = normalize(cam.cam_to_world.vector(Vec3(0, 0, 1)));
  const bool measure = trial_ && trial_->measuring(pass);
  if (!convergence_.tile_active(tile)) return;  // adaptive sampling: every pixel converged
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      size_t pix = size_t(y) * W + x;
      if (!convergence_.pixel_active(pix)) continue;
      // Random streams by the pixel's place in the whole frame: a border render draws the same
      // numbers as the full frame there (as Cycles), so its pixels match a full render's.
      const size_t frame_pix = size_t(y + cam.window_y) * cam.frame_width() + size_t(x + cam.window_x);
      Rng rng = settings_.sampling_pattern == SamplingPattern::SobolBurley
                    ? Rng::sobol(gen_seed_, frame_pix, uint32_t(pass - gen_start_))
                    : Rng(settings_.seed, frame_pix, uint64_t(pass));
      // Motion blur: one shutter time per camera sample, shared by all rays of its path (drawn
      // only for scenes with motion so that static renders keep their random streams).
      if (scene_->has_motion()) Scene::set_thread_time(rng.uniform());
      const Vec2 uf = rng.uniform2();
      float fx = x + 0.5f + filter_.sample(uf.x);
      float fy = y + 0.5f + filter_.sample(uf.y);
      Ray ray;
      // The lens sample is drawn only with depth of field, so pinhole renders keep their streams.
      bool has_ray = cam.has_dof() ? cam.generate_ray(fx, fy, rng.uniform2(), &ray) : cam.generate_ray(fx, fy, &ray);
      PathAux aux;
      GuideContext gc{guided ? guide_.get() : nullptr, pix, tile};
      // No ray (outside a fisheye's circle): opaque black like Cycles, which skips the path.
      PathResult r = has_ray ? trace_path(*scene_, settings_, ray, rng, &aux, gc) : PathResult{};
      if (!is_finite(r.L) || !std::isfinite(r.alpha)) {  // never let a NaN reach the film
        r.L = Color(0);
        ++tally->invalid;
      }
      tally->work.add(aux.work);
      if (measure) trial_->add_sample(pix, guided, r.L);
      convergence_.add(pix, int(film_.count[pix]), r.L);
      float* c = &film_.combined[4 * pix];
      c[0] += r.L.x;
      c[1] += r.L.y;
      c[2] += r.L.z;
      c[3] += r.alpha;
      film_.count[pix] += 1;
      if (aux.hit && is_finite(aux.normal)) {
        float* n = &film_.normal[3 * pix];
        n[0] += aux.normal.x;
        n[1] += aux.normal.y;
        n[2] += aux.normal.z;
        float* a = &film_.albedo[3 * pix];
        a[0] += aux.albedo.x;
        a[1] += aux.albedo.y;
        a[2] += aux.albedo.z;
        Vec3 cn = cam_frame.to_local(aux.normal);  // Cycles stores denoising normals in camera space
        float* dn = &film_.dnormal[3 * pix];
        dn[0] += cn.x;
        dn[1] += cn.y;
        dn[2] += -cn.z;
      }
      if (guide_) {
        Color sv = !guide_->ready()      ? Color(0)
                   : guide_->path_mode() ? hash_color(aux.region)
                                         : hash_color(guide_->cluster_of(aux.bounce_voxel));
        float* s = &film_.supervoxel[3 * pix];
        s[0] += sv.x;
        s[1] += sv.y;
        s[2] += sv.z;
        film_.importance[pix] += aux.importance;
        film_.guide_pdf[pix] += aux.guide_pdf;
        film_.attempts[pix] += float(aux.guided_attempts);
        film_.accepts[pix] += float(aux.guided_accepts);
      }
      if (pass == 0) {  // data passes from the pixel-centre ray, like Cycles' sample 0
        cam.generate_ray(x + 0.5f, y + 0.5f, &ray);
        Hit h;
        if (scene_->intersect(ray, &h)) {
          SurfacePoint sp = scene_->surface(h, ray.d);
          film_.depth[pix] = dot(sp.p - cam_pos, cam_fwd);
          film_.position[3 * pix] = sp.p.x;
          film_.position[3 * pix + 1] = sp.p.y;
          film_.position[3 * pix + 2] = sp.p.z;
          film_.object_index[pix] = float(sp.object_index);
        }
      }
    }
  }
}

RenderStats Renderer::render(int samples, double time_limit, int threads, const ProgressFn& progress) {
  using Clock = std::chrono::steady_clock;
  RenderStats st;
  cancel_ = false;
  // Edits to a dynamic scene are refused while this count is non-zero.
  struct ActiveGuard {
    std::atomic<int>& n;
    explicit ActiveGuard(std::atomic<int>& c) : n(c) { ++n; }
    ~ActiveGuard() { --n; }
  } active(scene_->active_renders);
  auto stopped = [&] { return cancel_.load() || (stop_ && stop_->load()); };
  auto t0 = Clock::now();
  double cpu0 = process_cpu_seconds();
  int nthreads = threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency()));
  const int ntiles = tiles_x_ * tiles_y_;
  std::vector<ThreadTally> tally(nthreads);
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  auto last_cb = Clock::now();
  bool cb_cancel = false;
  auto call_progress = [&](float frac) {
    if (progress && !progress(samples_done_, samples, frac)) cb_cancel = true;
    if (cb_cancel) cancel_ = true;
  };
  while (samples_done_ < samples && !stopped() && !convergence_.all_converged()) {
    if (time_limit > 0 && st.samples_done > 0 && elapsed() >= time_limit) break;
    const int pass = samples_done_;
    // Unguided passes of the adaptive trial (or after it chose unguided) leave the guide alone.
    const bool guided = guide_ && (!trial_ || trial_->guided_pass(pass));
    if (guided) guide_->begin_pass(pass, ntiles);  // rebuild on schedule from passes < this one
    begin_sample_generation(pass);
    for (ThreadTally& t : tally) t.work = PassWork();
    std::atomic<int> next{0}, done_tiles{0}, finished{0};
    std::unique_ptr<std::atomic<bool>[]> tile_done(new std::atomic<bool>[ntiles]);
    for (int i = 0; i < ntiles; ++i) tile_done[i] = false;
    ThreadErrors errors;  // an exception in a tile ends the pass and is rethrown below
    std::vector<std::thread> pool;
    pool.reserve(nthreads);
    for (int t = 0; t < nthreads; ++t) {
      pool.emplace_back([&, t] {
        flush_denormals();
        errors.run([&] {
          for (int tile; !stopped() && !errors.failed() && (tile = next.fetch_add(1)) < ntiles;) {
            render_tile(pass, tile, guided, &tally[t]);
            tile_done[tile].store(true, std::memory_order_release);
            done_tiles.fetch_add(1);
          }
        });
        finished.fetch_add(1);
      });
    }
    // The controlling thread polls (no condition_variable::wait_for: keeps the glibc floor low)
    // so that cancellation and progress stay responsive during long passes; meanwhile it merges
    // the guide's learning records of the tiles already finished, in tile order.
    while (finished.load() < nthreads) {
      if (guided)
        while (guide_->merged_tiles() < ntiles && tile_done[guide_->merged_tiles()].load(std::memory_order_acquire) &&
               guide_->merge_next_tile()) {}
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      if (Clock::now() - last_cb > std::chrono::milliseconds(100)) {
        last_cb = Clock::now();
        call_progress(float(done_tiles.load()) / ntiles);
      }
    }
    for (auto& th : pool) th.join();
    errors.rethrow();
    if (done_tiles.load() < ntiles) break;  // cancelled mid-pass: the partial pass stays in the film
    if (guided) guide_->end_pass();         // this pass's injections feed later passes only
    PassWork work;
    for (const ThreadTally& t : tally) work.add(t.work);
    st.work.add(work);
    if (trial_) trial_->end_pass(pass, guided, work);
    ++samples_done_;
    // Convergence is judged only once the guiding trial has decided: the trial compares whole
    // passes of guided and unguided samples over the same pixels.
    if (!trial_ || trial_->decision() != TrialDecision::Trial)
      convergence_.update(samples_done_, film_.combined, film_.count);
    ++st.samples_done;
    if (st.first_sample_seconds < 0) st.first_sample_seconds = elapsed();
    last_cb = Clock::now();
    call_progress(0.0f);
  }
  st.cancelled = stopped();
  st.wall_seconds = elapsed();
  st.cpu_seconds = process_cpu_seconds() - cpu0;
  st.paths = uint64_t(st.samples_done) * film_.width * film_.height;
  for (const ThreadTally& t : tally) st.invalid_samples += t.invalid;
  return st;
}

}  // namespace vxpg
