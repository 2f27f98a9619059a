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
    Rng r;
    r.qmc_ = true;
    r.index_reversed_ = sobol::reverse_bits(sample);
    const uint64_t mp = pixel_hash(pixel);
    r.pixel_seed_ = uint32_t(mix64(seed * 0x9e3779b97f4a7c15ULL + mp));
    // The PCG stream beyond kSobolDims is Rng(seed ^ 0x51ed2701, pixel, sample)'s, seeded only if
    // the path gets that far (its hashing was ~1 % of a path).
    r.pcg_pending_ = true;
    r.pcg_base_ = (seed ^ 0x51ed2701u) * 0x9e3779b97f4a7c15ULL + mp;
    return r;
  }
  Rng(uint64_t seed, uint64_t pixel, uint64_t sample) {
    seed_pcg(seed * 0x9e3779b97f4a7c15ULL + pixel_hash(pixel), sample);
  }
  uint32_t next() {
    if (pcg_pending_) seed_pcg(pcg_base_, sobol::reverse_bits(index_reversed_));  // (the sample index)
    uint64_t old = state_;
    state_ = old * 6364136223846793005ULL + inc_;
    uint32_t xorshifted = uint32_t(((old >> 18u) ^ old) >> 27u);
    uint32_t rot = uint32_t(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((-rot) & 31));
  }
  // Uniform in [0, 1): 24 random mantissa bits.
  float uniform() { return to_unit(qmc_ && dim_ < kSobolDims ? qmc_next() : next()); }
  // Two numbers drawn together (a 2D sample): in the Sobol pattern, the two coordinates of one
  // group, so that they are jointly stratified.
  Vec2 uniform2() {
    if (qmc_ && dim_ < kSobolDims) {
      dim_ = (dim_ + 1) & ~1u;  // start a fresh group
      if (dim_ < kSobolDims) {  // both coordinates at once (the same numbers as two uniform())
        enter_group(dim_ >> 1);
        dim_ += 2;
        return Vec2{to_unit(coordinate(0)), to_unit(coordinate(1))};
      }
    }
    float a = uniform();
    return Vec2{a, uniform()};
  }

 private:
  // Dimensions past the first vertices gain little from stratification (the paths have
  // diverged) and its hashing costs ~10 % of a path: PCG numbers from there on.
  static constexpr uint32_t kSobolDims = 24;

  static uint64_t pixel_hash(uint64_t pixel) { return mix64(pixel + 0x632be59bd9b4e019ULL); }
  static float to_unit(uint32_t x) { return float(x >> 8) * 0x1p-24f; }

  // PCG state for key (seed and pixel hashed) and sample.
  void seed_pcg(uint64_t key, uint64_t sample) {
    uint64_t h = mix64(key + mix64(sample * 0xd6e8feb86659fd93ULL + 1));
    inc_ = (mix64(h ^ 0xda942042e4dd58b5ULL) << 1u) | 1u;
    pcg_pending_ = false;
    state_ = 0;
    next();
    state_ += h;
    next();
  }

  // Group g's shuffled index i' and scramble seeds.
  void enter_group(uint32_t g) {
    group_ = g;
    group_valid_ = true;
    const uint32_t gs = sobol::hash32(pixel_seed_, g);
    shuffled_ = sobol::scrambled(index_reversed_, gs);  // nested scramble of the index
    seed0_ = gs * 0x9e3779b9u + 0x7f4a7c15u;            // LK adds the seed first: distinct seeds suffice
    seed1_ = gs * 0x85ebca6bu + 0xc2b2ae35u;
  }
  uint32_t coordinate(uint32_t c) const {
    return c == 0 ? sobol::scrambled(sobol::dim0_reversed(shuffled_), seed0_)
                  : sobol::scrambled(sobol::dim1_reversed(shuffled_), seed1_);
  }
  uint32_t qmc_next() {
    const uint32_t group = dim_ >> 1;
    if (group != group_ || !group_valid_) enter_group(group);
    return coordinate(dim_++ & 1);
  }

  uint64_t state_ = 0x853c49e6748fea9bULL, inc_ = 0xda3e39cb94b95bdbULL;
  uint64_t pcg_base_ = 0;  // Rng::sobol: the key of its PCG stream, seeded on first use
  bool qmc_ = false, group_valid_ = false, pcg_pending_ = false;
  uint32_t index_reversed_ = 0, dim_ = 0, pixel_seed_ = 0, group_ = 0, shuffled_ = 0, seed0_ = 0, seed1_ = 0;
};

}  // namespace vxpg
