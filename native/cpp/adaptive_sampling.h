// Adaptive sampling as Cycles does it: every `step` passes from `min_samples` on, each pixel's
// error is estimated from two half-buffers (all samples vs the odd-indexed samples alone) and
// pixels below the threshold stop receiving samples; a tile whose pixels have all stopped is
// skipped. The stopping rule reads the pixel's own samples, so, as in Cycles, it is consistent
// rather than strictly unbiased; the minimum sample count keeps the effect below what the
// tests can detect (tests/test_adaptive_sampling.py).
#pragma once
#include <cstdint>
#include <vector>
#include "math.h"

namespace vxpg {

struct AdaptiveSamplingSettings {
  bool enabled = false;
  float threshold = 0.01f;  // Cycles' Noise Threshold; 0 = adaptive sampling off
  int min_samples = 0;      // 0 = automatic from the threshold (as Cycles)
};

class PixelConvergence {
 public:
  PixelConvergence() = default;
  PixelConvergence(const AdaptiveSamplingSettings& s, int width, int height, int tile);
  bool enabled() const { return enabled_; }
  // Pixel `pix` received sample number `sample` (its index among this pixel's samples) of value L.
  void add(size_t pix, int sample, const Color& L) {
    if (!enabled_ || !(sample & 1)) return;
    float* h = &odd_[3 * pix];
    h[0] += L.x;
    h[1] += L.y;
    h[2] += L.z;
  }
  bool pixel_active(size_t pix) const { return !enabled_ || active_[pix]; }
  bool tile_active(int tile) const { return !enabled_ || tile_active_[tile]; }
  // After `samples` passes: re-estimate convergence when a check is due. `sums`: RGBA sums,
  // `count`: samples per pixel (the film's). Returns true when every pixel has converged.
  bool update(int samples, const std::vector<float>& sums, const std::vector<float>& count);
  bool all_converged() const { return enabled_ && active_pixels_ == 0; }
  int min_samples() const { return min_samples_; }
  size_t active_pixels() const { return active_pixels_; }

  // Odd-sample RGB sums and the active/converged flags: what enabled adaptive sampling costs.
  static constexpr size_t kBytesPerPixel = 3 * sizeof(float) + 2;
  size_t memory_bytes() const {
    return odd_.capacity() * sizeof(float) + active_.capacity() + converged_.capacity() + tile_active_.capacity();
  }

 private:
  bool enabled_ = false;
  float threshold_ = 0;
  int min_samples_ = 0, step_ = 16;
  int width_ = 0, height_ = 0, tile_ = 16, tiles_x_ = 0;
  std::vector<float> odd_;  // RGB sums of each pixel's odd-indexed samples
  std::vector<uint8_t> active_, converged_, tile_active_;
  size_t active_pixels_ = 0;
};

}  // namespace vxpg
