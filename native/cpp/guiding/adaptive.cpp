#include "adaptive.h"

namespace vxpg {

const char* to_string(TrialDecision d) {
  switch (d) {
    case TrialDecision::Guided: return "GUIDED";
    case TrialDecision::Unguided: return "UNGUIDED";
    default: return "TRIAL";
  }
}

GuidingTrial::GuidingTrial(int width, int height, int warmup, int per_strategy, double eval_weight,
                           double record_weight)
    : width_(width),
      height_(height),
      npix_(size_t(width) * size_t(height)),
      warmup_(warmup),
      per_strategy_(per_strategy < 2 ? 2 : per_strategy),
      eval_weight_(eval_weight),
      record_weight_(record_weight) {
  for (int s = 0; s < 2; ++s) {
    sum_[s].assign(npix_, 0.0f);
    sum2_[s].assign(npix_, 0.0f);
  }
}

bool GuidingTrial::guided_pass(int pass) const {
  switch (decision_) {
    case TrialDecision::Guided: return true;
    case TrialDecision::Unguided: return false;
    // Warm-up, then guided / unguided (guided on even offsets: the paper estimator's rebuild
    // schedule, passes 4, 8, 16, ..., stays on guided passes).
    default: return pass < warmup_ || (pass - warmup_) % 2 == 0;
  }
}

void GuidingTrial::add_sample(size_t pixel, bool guided, const Color& L) {
  float y = (L.x + L.y + L.z) * (1.0f / 3.0f);
  if (!std::isfinite(y)) return;
  sum_[guided][pixel] += y;
  sum2_[guided][pixel] += y * y;
}

void GuidingTrial::end_pass(int pass, bool guided, const PassWork& work) {
  if (!measuring(pass)) return;
  Strategy& s = st_[guided];
  s.passes += 1;
  s.work += work.cost(eval_weight_, record_weight_);
  if (guided || st_[1].passes != st_[0].passes || st_[0].passes < 2) return;  // after each full pair
  estimate();
  // Sequential: stop as soon as the evidence is clear, otherwise at per_strategy pairs.
  const double ratio = st_[1].efficiency / std::max(st_[0].efficiency, 1e-300);
  if (st_[0].passes >= per_strategy_ || ratio > kClearRatio || ratio < 1 / kClearRatio) finish(pass);
}

void GuidingTrial::estimate() {
  // Relative variance as the benchmark's relMSE weighs errors: var / (mean² + 0.01), so that the
  // trial optimises the figure of merit the defaults are judged by (bench/common.py rel_mse). The
  // mean is that of the pixel's 16x16 block, not of its own few samples: a rare bright sample
  // would otherwise inflate its own denominator and hide the heavy tail that guiding removes.
  const double n0 = st_[0].passes, n1 = st_[1].passes;
  constexpr int kBlock = 16;
  const int bx = (width_ + kBlock - 1) / kBlock, by = (height_ + kBlock - 1) / kBlock;
  std::vector<double> block_sum(size_t(bx) * by, 0.0), block_n(size_t(bx) * by, 0.0);
  for (int y = 0; y < height_; ++y)
    for (int x = 0; x < width_; ++x) {
      size_t p = size_t(y) * width_ + x, b = size_t(y / kBlock) * bx + x / kBlock;
      block_sum[b] += double(sum_[0][p]) + sum_[1][p];
      block_n[b] += n0 + n1;
    }
  double rv[2] = {0, 0};
  for (int y = 0; y < height_; ++y)
    for (int x = 0; x < width_; ++x) {
      size_t p = size_t(y) * width_ + x, b = size_t(y / kBlock) * bx + x / kBlock;
      const double m = block_sum[b] / block_n[b];
      for (int s = 0; s < 2; ++s) {
        double n = st_[s].passes, S = sum_[s][p];
        double var = std::max(0.0, (double(sum2_[s][p]) - S * S / n) / (n - 1));
        rv[s] += var / (m * m + 0.01);
      }
    }
  for (int s = 0; s < 2; ++s) {
    st_[s].rel_var = rv[s] / double(npix_ ? npix_ : 1);
    st_[s].efficiency = st_[s].rel_var * st_[s].work / st_[s].passes;
  }
}

void GuidingTrial::finish(int pass) {
  // Guided iff its efficiency (estimate() just computed both) is lower.
  decision_ = st_[1].efficiency < st_[0].efficiency ? TrialDecision::Guided : TrialDecision::Unguided;
  decided_at_ = pass;
  for (int s = 0; s < 2; ++s) {  // the per-pixel sums are not needed any more
    std::vector<float>().swap(sum_[s]);
    std::vector<float>().swap(sum2_[s]);
  }
}

}  // namespace vxpg
