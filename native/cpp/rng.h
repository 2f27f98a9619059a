// Deterministic per-pixel-sample random streams: the stream of sample s of pixel p is a pure
// function of (seed, p, s), so images do not depend on thread count or tile order.
#pragma once
#include <cstdint>

namespace vxpg {

inline uint64_t mix64(uint64_t z) {  // splitmix64 finaliser
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// PCG32 (O'Neill), one stream per pixel sample.
class Rng {
 public:
  Rng() = default;
  Rng(uint64_t seed, uint64_t pixel, uint64_t sample) {
    uint64_t h = mix64(seed * 0x9e3779b97f4a7c15ULL + mix64(pixel + 0x632be59bd9b4e019ULL) + mix64(sample * 0xd6e8feb86659fd93ULL + 1));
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
  float uniform() { return float(next() >> 8) * 0x1p-24f; }

 private:
  uint64_t state_ = 0x853c49e6748fea9bULL, inc_ = 0xda3e39cb94b95bdbULL;
};

}  // namespace vxpg
