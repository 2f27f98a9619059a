// The adaptive default of path guiding: a frame-level trial between guided and unguided passes.
// Guiding pays only where its lower variance per sample outweighs its extra work per sample, and
// which way that goes depends on the scene (docs/path-guiding.md, "Adaptive default"). After a few
// guided warm-up passes (the guide's first tables), the trial renders alternate unguided and guided
// passes, estimates each strategy's relative variance per sample from its own samples, weighs it
// by its work per pass and keeps the better one for the rest of the frame.
//
// Every pass of either strategy is an unbiased estimate of the same image, and which strategy a
// pass uses depends only on earlier passes, so the film average stays unbiased.
//
// The trial is short on purpose (2 warm-up passes, then guided / unguided pairs: at least 2, at
// most 4; it stops after two pairs when the efficiency ratio is beyond 1.25 either way): where
// guiding loses clearly, 4 of a 64-sample render's passes are guided, which at PATH's measured
// 1.5x work per sample costs ~3 % against unguided. It judges the guide's early tables, so it
// leans to unguided where the tables need many passes to pay (docs/path-guiding.md).
// Relative variance uses the pixel's 16x16 block mean in the denominator (see finish()).
//
// Work is counted, not timed (rays plus weighted guide queries, see PassWork), so the decision,
// like the image, does not depend on the machine's load or thread count.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>
#include "../math.h"

namespace vxpg {

// Work of one pass, summed over its paths (deterministic: integer counts).
struct PassWork {
  uint64_t rays = 0;         // scene intersections (each carries a shading point and a shadow ray)
  uint64_t guide_evals = 0;  // guide pdf / sample queries
  uint64_t records = 0;      // learning records made
  void add(const PassWork& o) {
    rays += o.rays;
    guide_evals += o.guide_evals;
    records += o.records;
  }
  // In units of one ray with its shading; weights measured by bench/bench_guiding_cost.py.
  double cost(double eval_weight, double record_weight) const {
    return double(rays) + eval_weight * double(guide_evals) + record_weight * double(records);
  }
};

enum class TrialDecision : uint8_t { Trial, Guided, Unguided };
const char* to_string(TrialDecision d);

class GuidingTrial {
 public:
  // warmup: guided passes before measuring; per_strategy: the most measured passes of each
  // strategy (the trial stops after two pairs when one strategy is clearly ahead).
  GuidingTrial(int width, int height, int warmup, int per_strategy, double eval_weight, double record_weight);
  static constexpr size_t kBytesPerPixel = 4 * sizeof(float);  // two strategies' sums and squares
  size_t memory_bytes() const {
    size_t b = 0;
    for (int k = 0; k < 2; ++k) b += (sum_[k].capacity() + sum2_[k].capacity()) * sizeof(float);
    return b;
  }

  // Whether sample pass `pass` uses the guide.
  bool guided_pass(int pass) const;
  // Whether pass `pass` is measured (call add_sample for each of its pixel samples).
  bool measuring(int pass) const { return decision_ == TrialDecision::Trial && pass >= warmup_; }
  // One pixel sample of a measured pass. Each pixel is written by one thread per pass.
  void add_sample(size_t pixel, bool guided, const Color& L);
  // After every finished pass, with its summed work; decides at the end of the trial.
  void end_pass(int pass, bool guided, const PassWork& work);

  TrialDecision decision() const { return decision_; }
  int decided_at_pass() const { return decided_at_; }
  // Relative variance per sample (mean over pixels), work per pass, and their product.
  struct Strategy {
    int passes = 0;
    double work = 0;        // summed cost units of its measured passes
    double rel_var = 0;     // updated after every measured pair
    double efficiency = 0;  // rel_var × work per pass (lower is better)
  };
  const Strategy& guided() const { return st_[1]; }
  const Strategy& unguided() const { return st_[0]; }

 private:
  void estimate();        // rel_var and efficiency of both strategies from the sums so far
  void finish(int pass);  // decide and free the sums
  // An efficiency ratio beyond this (either way) after two or more pairs decides at once.
  static constexpr double kClearRatio = 1.25;
  int width_, height_;
  size_t npix_;
  int warmup_, per_strategy_;
  double eval_weight_, record_weight_;
  std::vector<float> sum_[2], sum2_[2];  // per pixel luminance sums of each strategy's samples
  Strategy st_[2];
  TrialDecision decision_ = TrialDecision::Trial;
  int decided_at_ = -1;
};

}  // namespace vxpg
