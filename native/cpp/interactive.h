// Progressive rendering on a background thread for Blender's viewport. One job per view/scene
// state: an optional reduced-resolution preview pass (pixel size N, unguided) so the first frame
// after an edit arrives fast, then full-resolution guided passes until the sample limit. The
// latest finished image is published under a mutex; readers copy it and never wait for a pass.
#pragma once
#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>
#include "renderer.h"

namespace vxpg {

struct InteractiveFrame {
  int width = 0, height = 0;
  int samples = 0;          // samples in this image (full-resolution passes; 0 for the preview)
  bool preview = false;     // rendered at reduced resolution
  uint64_t version = 0;     // increases with every published image
  uint64_t job = 0;         // the job that produced it
  std::vector<float> rgba;  // width*height*4, rows bottom-up, averaged
  // With InteractiveJob::aux, the denoiser's guides (3 floats per pixel, averaged): albedo and
  // the camera-space normal of the Denoising Normal pass. Empty otherwise.
  std::vector<float> albedo, normal;
};

struct InteractiveJob {
  std::shared_ptr<Scene> scene;
  RenderSettings settings;
  Camera camera;
  int preview_pixel_size = 4;  // 1 = no preview pass
  int max_samples = 0;         // 0 = until stopped
  bool aux = false;            // publish albedo and normal with each full-resolution image
};

class InteractiveRenderer {
 public:
  explicit InteractiveRenderer(int threads = 0) : threads_(threads) {}
  ~InteractiveRenderer() { stop(); }
  InteractiveRenderer(const InteractiveRenderer&) = delete;
  InteractiveRenderer& operator=(const InteractiveRenderer&) = delete;

  // Stops the current job (if any) and starts this one; returns its id.
  uint64_t start(InteractiveJob job);
  // Returns once no thread touches the scene any more (edits are safe afterwards).
  void stop();
  void set_paused(bool p);
  bool paused() const { return paused_; }
  // Copies the latest image if its version is newer than `since`; false otherwise.
  bool frame(uint64_t since, InteractiveFrame* out) const;
  struct Status {
    uint64_t job = 0, version = 0;
    int samples = 0;
    bool running = false, idle = false;  // idle: sample limit reached (thread finished)
    double job_seconds = 0, first_frame_seconds = -1, samples_per_second = 0;
    std::string error;
    int guide_cache_hits = 0, guide_cache_builds = 0;
  };
  Status status() const;

 private:
  void run(uint64_t id);
  void publish(const Film& f, int samples, bool preview, bool aux, uint64_t id);
  int threads_;
  std::thread thread_;
  std::atomic<bool> stop_{false}, paused_{false};
  mutable std::mutex m_;
  InteractiveFrame latest_;
  Status status_;
  InteractiveJob job_;  // the running job: set and released only while no thread runs
  GuideCache cache_;    // touched only by the render thread (and while it is stopped)
  uint64_t next_job_ = 0;
};

}  // namespace vxpg
