#include "adaptive_sampling.h"

#include <algorithm>
#include <cmath>

namespace vxpg {

// Cycles' constants (integrator.cpp): the automatic minimum (threshold 0.1 -> 32, 0.01 -> 64,
// 0.001 -> 128 samples), a check every 16 samples, and the error scale that makes the Noise
// Threshold read the same as in Cycles. Matching them lets an artist carry settings over.
constexpr int kStep = 16;
constexpr float kErrorScale = 5.0f;

PixelConvergence::PixelConvergence(const AdaptiveSamplingSettings& s, int width, int height, int tile)
    : enabled_(s.enabled && s.threshold > 0), width_(width), height_(height), tile_(tile) {
  if (!enabled_) return;
  threshold_ = kErrorScale * s.threshold;
  int m = s.min_samples > 0 ? s.min_samples : int(std::ceil(16.0f / std::pow(s.threshold, 0.3f)));
  min_samples_ = std::max(4, m + (m & 1));  // even: both halves hold the same number of samples
  step_ = kStep;
  tiles_x_ = (width + tile - 1) / tile;
  const size_t n = size_t(width) * size_t(height);
  odd_.assign(3 * n, 0.0f);
  active_.assign(n, 1);
  converged_.assign(n, 0);
  tile_active_.assign(size_t(tiles_x_) * ((height + tile - 1) / tile), 1);
  active_pixels_ = n;
}

bool PixelConvergence::update(int samples, const std::vector<float>& sums, const std::vector<float>& count) {
  if (!enabled_ || samples < min_samples_ || (samples - min_samples_) % step_ != 0) return all_converged();
  const size_t n = size_t(width_) * height_;
  // The per-pixel error of Cycles' check ("A hierarchical automatic stopping condition for Monte
  // Carlo global illumination", sec. 2.1): the full mean against the mean of the odd half,
  // relative to the square root of the intensity (the perceived noise of an HDR value).
  for (size_t i = 0; i < n; ++i) {
    const float c = count[i];
    if (c < 2) {
      converged_[i] = 0;
      continue;
    }
    const float inv = 1.0f / c;
    float diff = 0, intensity = 0;
    for (int k = 0; k < 3; ++k) {
      const float full = sums[4 * i + k] * inv, half = 2.0f * odd_[3 * i + k] * inv;
      diff += std::fabs(full - half);
      intensity += full;
    }
    const float err = diff / (1e-4f + std::sqrt(std::max(intensity, 0.0f)));
    converged_[i] = err < threshold_;
  }
  // A pixel keeps sampling while any neighbour in its 3x3 block does (Cycles filters the same
  // way along x and y): noise estimates of single pixels are themselves noisy, and this keeps
  // converged islands from forming inside a noisy region.
  std::fill(tile_active_.begin(), tile_active_.end(), 0);
  active_pixels_ = 0;
  for (int y = 0; y < height_; ++y) {
    for (int x = 0; x < width_; ++x) {
      bool act = false;
      for (int dy = -1; dy <= 1 && !act; ++dy) {
        const int yy = y + dy;
        if (yy < 0 || yy >= height_) continue;
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx;
          if (xx >= 0 && xx < width_ && !converged_[size_t(yy) * width_ + xx]) {
            act = true;
            break;
          }
        }
      }
      active_[size_t(y) * width_ + x] = act;
      if (act) {
        ++active_pixels_;
        tile_active_[size_t(y / tile_) * tiles_x_ + x / tile_] = 1;
      }
    }
  }
  return all_converged();
}

}  // namespace vxpg
