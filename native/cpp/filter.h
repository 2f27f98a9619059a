// Pixel reconstruction filters sampled by importance (Cycles' approach): each camera sample
// is jittered by an offset drawn from the filter, so every sample has weight one.
#pragma once
#include <vector>
#include "math.h"

namespace vxpg {

enum class FilterType { Box, BlackmanHarris };

class PixelFilter {
 public:
  void build(FilterType type, float width) {
    type_ = type;
    // Cycles' convention: Blackman-Harris support is +-width (table built for 2*width).
    width_ = std::max(width, 1e-3f) * (type == FilterType::BlackmanHarris ? 2.0f : 1.0f);
    if (type_ == FilterType::Box) return;
    // Tabulated inverse CDF of the 1-D filter over [-width/2, width/2] (separable in x and y).
    const int n = 1024;
    std::vector<double> cdf(n + 1, 0.0);
    for (int i = 0; i < n; ++i) {
      double x = (i + 0.5) / n;  // in [0,1] across the support
      double v = 2 * M_PI * x;
      double f = 0.35875 - 0.48829 * std::cos(v) + 0.14128 * std::cos(2 * v) - 0.01168 * std::cos(3 * v);
      cdf[i + 1] = cdf[i] + std::max(0.0, f);
    }
    inv_.assign(kTable, 0.0f);
    int j = 0;
    for (int k = 0; k < kTable; ++k) {
      double target = cdf[n] * k / (kTable - 1);
      while (j < n && cdf[j + 1] < target) ++j;
      double seg = cdf[j + 1] - cdf[j];
      double t = seg > 0 ? (target - cdf[j]) / seg : 0;
      inv_[k] = float((j + t) / n - 0.5);
    }
  }
  // u in [0,1) -> offset in pixels relative to the pixel centre.
  float sample(float u) const {
    if (type_ == FilterType::Box) return (u - 0.5f) * width_;
    float x = u * (kTable - 1);
    int i = std::min(int(x), kTable - 2);
    float t = x - i;
    return ((1 - t) * inv_[i] + t * inv_[i + 1]) * width_;
  }

 private:
  static constexpr int kTable = 512;
  FilterType type_ = FilterType::Box;
  float width_ = 1;
  std::vector<float> inv_;
};

}  // namespace vxpg
