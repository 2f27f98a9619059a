#include "interactive.h"

#include "cancel.h"

#include <chrono>

namespace vxpg {

using Clock = std::chrono::steady_clock;

uint64_t InteractiveRenderer::start(InteractiveJob job) {
  stop();
  std::lock_guard<std::mutex> lk(m_);
  uint64_t id = ++next_job_;
  status_ = Status();
  status_.job = id;
  status_.version = latest_.version;
  status_.running = true;
  stop_ = false;
  job_ = std::move(job);
  thread_ = std::thread(&InteractiveRenderer::run, this, id);
  return id;
}

void InteractiveRenderer::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  InteractiveJob done;
  {
    std::lock_guard<std::mutex> lk(m_);
    status_.running = false;
    done = std::move(job_);
  }
  // `done` is released here, on the stopping thread and outside m_: the last reference to a scene
  // made in Python needs the GIL, which a caller joining the worker (a destructor) may hold.
}

void InteractiveRenderer::set_paused(bool p) { paused_ = p; }

bool InteractiveRenderer::frame(uint64_t since, InteractiveFrame* out) const {
  std::lock_guard<std::mutex> lk(m_);
  if (latest_.version <= since || latest_.rgba.empty()) return false;
  *out = latest_;
  return true;
}

InteractiveRenderer::Status InteractiveRenderer::status() const {
  std::lock_guard<std::mutex> lk(m_);
  return status_;
}

void InteractiveRenderer::publish(const Film& f, int samples, bool preview, bool aux, uint64_t id) {
  const size_t n = size_t(f.width) * f.height;
  std::lock_guard<std::mutex> lk(m_);
  latest_.rgba.resize(4 * n);  // reuses the buffer when the size is unchanged
  latest_.albedo.resize(aux ? 3 * n : 0);
  latest_.normal.resize(aux ? 3 * n : 0);
  for (size_t i = 0; i < n; ++i) {
    float c = f.count[i], inv = c > 0 ? 1 / c : 0;
    for (int k = 0; k < 4; ++k) latest_.rgba[4 * i + k] = f.combined[4 * i + k] * inv;
    if (!aux) continue;
    for (int k = 0; k < 3; ++k) {
      latest_.albedo[3 * i + k] = f.albedo[3 * i + k] * inv;
      latest_.normal[3 * i + k] = f.dnormal[3 * i + k] * inv;
    }
  }
  latest_.width = f.width;
  latest_.height = f.height;
  latest_.samples = samples;
  latest_.preview = preview;
  latest_.job = id;
  ++latest_.version;
  status_.version = latest_.version;
}

void InteractiveRenderer::run(uint64_t id) {
  const InteractiveJob& job = job_;  // not changed while this thread runs (start and stop join it first)
  auto t0 = Clock::now();
  auto seconds = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  try {
    if (job.preview_pixel_size > 1) {
      // Same view at 1/N resolution: the camera maps the whole frame to any pixel count.
      Camera pc = job.camera.downscaled(job.preview_pixel_size);
      RenderSettings ps = job.settings;
      ps.guide.enabled = false;
      Renderer preview(job.scene, ps, threads_, &pc, &stop_);
      preview.render(1, 0, threads_, nullptr);
      if (stop_) return;
      publish(preview.film(), 0, true, false, id);
      std::lock_guard<std::mutex> lk(m_);
      status_.first_frame_seconds = seconds();
    }
    Renderer r(job.scene, job.settings, threads_, &job.camera, &stop_, &cache_);
    {
      std::lock_guard<std::mutex> lk(m_);
      status_.guide_cache_hits = cache_.hits;
      status_.guide_cache_builds = cache_.builds;
    }
    double render_seconds = 0;
    while (!stop_ && !r.converged() && (job.max_samples <= 0 || r.samples_done() < job.max_samples)) {
      if (paused_) {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        continue;
      }
      auto p0 = Clock::now();
      r.render(r.samples_done() + 1, 0, threads_, nullptr);
      if (stop_) break;
      render_seconds += std::chrono::duration<double>(Clock::now() - p0).count();
      publish(r.film(), r.samples_done(), false, job.aux, id);
      std::lock_guard<std::mutex> lk(m_);
      status_.samples = r.samples_done();
      status_.job_seconds = seconds();
      status_.samples_per_second = render_seconds > 0 ? r.samples_done() / render_seconds : 0;
      if (status_.first_frame_seconds < 0) status_.first_frame_seconds = seconds();
    }
    std::lock_guard<std::mutex> lk(m_);
    if (!stop_) status_.idle = true;
  } catch (const Cancelled&) {         // stop() during the guide's set-up: nothing to report
  } catch (const std::exception& e) {  // reported through status(); the thread never throws
    std::lock_guard<std::mutex> lk(m_);
    status_.error = e.what();
  } catch (...) {
    std::lock_guard<std::mutex> lk(m_);
    status_.error = "unknown error in the viewport render thread";
  }
  std::lock_guard<std::mutex> lk(m_);
  status_.running = false;
  status_.job_seconds = seconds();
}

}  // namespace vxpg
