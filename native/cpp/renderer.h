// Progressive renderer: sample passes over 16x16 tiles on a std::thread pool, an atomic cancel
// flag, a time limit, and film accumulation. Sample s of pixel p always uses the random stream
// (seed, p, s), so the image is independent of thread count and scheduling.
#pragma once
#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>
#include "filter.h"
#include "integrator.h"

namespace vxpg {

struct Film {
  int width = 0, height = 0;
  std::vector<float> combined;                       // RGBA sums
  std::vector<float> count;                          // samples per pixel
  std::vector<float> normal, albedo, dnormal;        // sums (3 per pixel)
  std::vector<float> depth, position, object_index;  // from the pixel-centre ray of sample 0
  // Guiding debug passes.
  std::vector<float> supervoxel, importance, guide_pdf, attempts, accepts;
  static constexpr size_t kFloatsPerPixel = 4 + 1 + 3 * 3 + 1 + 3 + 1 + 3 + 4;  // the vectors above
  void allocate(int w, int h);
  size_t bytes() const;  // what the vectors hold
};

// One averaged pass of the film (sums / sample count; unit normals), rows bottom-up like
// Blender's RenderPass.rect, `channels` floats per pixel.
struct FilmPass {
  std::string name;
  int channels;
  std::vector<float> pixels;
};

struct RenderStats {
  int samples_done = 0;
  double wall_seconds = 0, cpu_seconds = 0;
  double first_sample_seconds = -1;
  bool cancelled = false;
  uint64_t paths = 0, invalid_samples = 0;
  PassWork work;  // rays, guide queries and learning records of the finished passes
};

// Called from the controlling thread (with the Python GIL re-acquired by the binding);
// returns false to cancel. Arguments: samples done, samples total, fraction of current pass.
using ProgressFn = std::function<bool(int, int, float)>;

class Renderer {
 public:
  // camera: the view to render (default: the scene's camera). stop: an external flag that, when
  // set, cancels render() and the guide's set-up (the viewport's thread owns it). cache: guide
  // geometry shared between renderers of the same scene geometry (viewport restarts).
  Renderer(std::shared_ptr<Scene> scene, const RenderSettings& settings, int threads = 0,
           const Camera* camera = nullptr, const std::atomic<bool>* stop = nullptr, GuideCache* cache = nullptr);
  // Render passes [samples_done, samples). May be called again to continue (progressive).
  RenderStats render(int samples, double time_limit, int threads, const ProgressFn& progress);
  void cancel() { cancel_ = true; }
  bool cancel_requested() const { return cancel_ || (stop_ && stop_->load()); }
  const Film& film() const { return film_; }
  // The film as Blender's passes: the standard ones, and with a guide its debug passes.
  std::vector<FilmPass> passes() const;
  int samples_done() const { return samples_done_; }
  const RenderSettings& settings() const { return settings_; }
  const Guide* guide() const { return guide_.get(); }
  const Scene* scene_ptr() const { return scene_.get(); }
  const Camera& camera() const { return camera_; }
  Guide* guide() { return guide_.get(); }
  // The adaptive guiding trial (null when guiding is off or not adaptive).
  const GuidingTrial* trial() const { return trial_.get(); }
  // Adaptive sampling: true once every pixel has converged (render() then returns at once).
  bool converged() const { return convergence_.all_converged(); }
  const PixelConvergence& convergence() const { return convergence_; }
  // Memory: what this render holds now, and what one needs per pixel before it is made (the
  // add-on's up-front guard). The guide's learning records of a pass are counted at
  // kRecordsPerPixel, an allowance measured on the sample scenes (0.3-1 per pixel and pass).
  size_t memory_bytes() const;
  static size_t bytes_per_pixel(const RenderSettings& s);
  static constexpr size_t kRecordsPerPixel = 2;

 private:
  struct ThreadTally {     // one render thread's counts
    uint64_t invalid = 0;  // non-finite samples (whole render() call)
    PassWork work;         // this pass's work
  };
  void render_tile(int pass, int tile, bool guided, ThreadTally* tally);
  void begin_sample_generation(int pass);
  std::shared_ptr<Scene> scene_;
  Camera camera_;
  const std::atomic<bool>* stop_ = nullptr;
  std::unique_ptr<Guide> guide_;
  std::unique_ptr<GuidingTrial> trial_;
  RenderSettings settings_;
  PixelFilter filter_;
  Film film_;
  PixelConvergence convergence_;
  std::atomic<bool> cancel_{false};
  int samples_done_ = 0;
  int tiles_x_ = 0, tiles_y_ = 0;
  // The Sobol-Burley generation of the current pass (begin_sample_generation): its scramble seed,
  // the pass its indices start at, and what sampling depended on when it began.
  uint64_t gen_seed_ = 0;
  int gen_start_ = 0, gen_count_ = 0;
  int64_t gen_key_ = 0;
};

double process_cpu_seconds();
Color superpixel_color(const Guide& g, size_t pixel);

}  // namespace vxpg
