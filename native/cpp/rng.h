// Deterministic per-pixel-sample random streams: the stream of sample s of pixel p is a pure
// function of (seed, p, s), so images do not depend on thread count or tile order. Path samples
// use the Sobol-Burley pattern (sobol.h, stratified over a pixel's samples); Rng(seed, p, s) is
// independent PCG32 numbers (sampling_pattern = RANDOM, and everything that is not a path).
#pragma once
#include <cstdint>
#include "sampling.h"
#include "sobol.h"

namespace vxpg {

inline uint64_t mix64(uint64_t z) {  // splitmix64 finaliser
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// PCG32 (O'Neill), one stream per pixel sample; or, made by Rng::sobol, the pixel sample's
// low-discrepancy dimensions.
class Rng {
 public:
  Rng() = default;
  // Sample `sample` of `pixel` in the Sobol-Burley pattern: number d it returns is dimension d.
  static Rng sobol(uint64_t seed, uint64_t pixel, uint32_t sample) {
    Rng r(seed ^ 0x51ed2701u, pixel, sample);  // the PCG stream beyond kSobolDims
    r.qmc_ = true;
    r.index_reversed_ = sobol::reverse_bits(sample);
    r.pixel_seed_ = uint32_t(mix64(seed * 0x9e3779b97f4a7c15ULL + mix64(pixel + 0x632be59bd9b4e019ULL)));
    return r;
  }
  Rng(uint64_t seed, uint64_t pixel, uint64_t sample) {
    uint64_t h = mix64(seed * 0x9e3779b97f4a7c15ULL + mix64(pixel + 0x632be59bd9b4e019ULL) +
                       mix64(sample * 0xd6e8feb86659fd93ULL + 1));
    inc_ = (mix64(h ^ 0xda942042e4dd58b5ULL) << 1u) | 1u;
    state_ = 0;
    next();
    state_ += h;
    next();
  }
  uint32_t next() {
    uint64_t old = state_;
    state_ = old * 6364136223846793005ULL + inc_;
    uint32_t xorshifted = uint32_t(((old >> 18u) ^ old) >> 27u);
    uint32_t rot = uint32_t(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((-rot) & 31));
  }
  // Uniform in [0, 1): 24 random mantissa bits.
  float uniform() { return float((qmc_ && dim_ < kSobolDims ? qmc_next() : next()) >> 8) * 0x1p-24f; }
  // Two numbers drawn together (a 2D sample): in the Sobol pattern, the two coordinates of one
  // group, so that they are jointly stratified.
  Vec2 uniform2() {
    if (qmc_ && (dim_ & 1) && dim_ < kSobolDims) ++dim_;  // start a fresh group
    float a = uniform();
    return Vec2{a, uniform()};
  }

 private:
  // Dimensions past the first vertices gain little from stratification (the paths have
  // diverged) and its hashing costs ~10 % of a path: PCG numbers from there on.
  static constexpr uint32_t kSobolDims = 24;

  uint32_t qmc_next() {
    const uint32_t group = dim_ >> 1;
    if (group != group_ || !group_valid_) {  // the group's shuffled index i' and scramble seeds
      group_ = group;
      group_valid_ = true;
      const uint32_t gs = sobol::hash32(pixel_seed_, group);
      shuffled_ = sobol::scrambled(index_reversed_, gs);  // nested scramble of the index
      seed0_ = gs * 0x9e3779b9u + 0x7f4a7c15u;            // LK adds the seed first: distinct seeds suffice
      seed1_ = gs * 0x85ebca6bu + 0xc2b2ae35u;
    }
    const uint32_t coord = dim_ & 1;
    ++dim_;
    return coord == 0 ? sobol::scrambled(sobol::dim0_reversed(shuffled_), seed0_)
                      : sobol::scrambled(sobol::dim1_reversed(shuffled_), seed1_);
  }

  uint64_t state_ = 0x853c49e6748fea9bULL, inc_ = 0xda3e39cb94b95bdbULL;
  bool qmc_ = false, group_valid_ = false;
  uint32_t index_reversed_ = 0, dim_ = 0, pixel_seed_ = 0, group_ = 0, shuffled_ = 0, seed0_ = 0, seed1_ = 0;
};

}  // namespace vxpg
