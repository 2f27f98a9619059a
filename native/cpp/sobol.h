// Owen-scrambled, shuffled Sobol' points in 2D groups (Burley, "Practical Hash-based Owen
// Scrambling", JCGT 2020), the low-discrepancy pattern Cycles calls Sobol-Burley.
//
// Dimension d of sample i of a pixel is coordinate d % 2 of point i' of a 2D Sobol' sequence
// (its first two dimensions: a (0,2)-sequence, every power-of-two prefix stratified in every
// elementary interval), where the group g = d / 2 has its own index shuffle i' = nested
// scramble(i) and its own Owen scramble per coordinate. Groups are independent ("padding"), so
// a path that draws a different number of numbers per vertex stays an exact Monte Carlo sample;
// the 2D pairs a path draws together (pixel position, light and BSDF samples) are kept in one
// group (Rng::uniform2) so that they are jointly stratified over a pixel's samples.
#pragma once
#include <cstdint>

namespace vxpg {
namespace sobol {

inline uint32_t reverse_bits(uint32_t x) {
  x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
  x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
  x = ((x >> 4) & 0x0F0F0F0Fu) | ((x & 0x0F0F0F0Fu) << 4);
  return __builtin_bswap32(x);
}

// Laine and Karras' hash: bit k of the result depends only on bits <= k of x (and on the seed),
// which, applied to bit-reversed values, is a nested uniform (Owen) scramble.
inline uint32_t lk_permutation(uint32_t x, uint32_t seed) {
  x += seed;
  x ^= x * 0x6c50b47cu;
  x ^= x * 0xb82f1e52u;
  x ^= x * 0xc7afe638u;
  x ^= x * 0x8d22f6e6u;
  return x;
}

// The second Sobol' dimension (generator: Pascal's triangle mod 2), by byte tables, stored bit-
// reversed (reversal is linear over XOR), which is the form the Owen scramble needs.
struct Dim1Tables {
  uint32_t t[4][256];
  Dim1Tables() {
    uint32_t v[32];
    v[0] = 1u << 31;
    for (int k = 1; k < 32; ++k) v[k] = v[k - 1] ^ (v[k - 1] >> 1);
    for (int b = 0; b < 4; ++b)
      for (int x = 0; x < 256; ++x) {
        uint32_t r = 0;
        for (int j = 0; j < 8; ++j)
          if (x & (1 << j)) r ^= v[8 * b + j];
        t[b][x] = reverse_bits(r);
      }
  }
};
inline const Dim1Tables kDim1Tables;  // 4 KB, built at load time (no guard on the hot path)

// Bit-reversed coordinates of Sobol' point i (the first dimension is the van der Corput
// sequence, reverse_bits(i); reversed, i itself).
inline uint32_t dim0_reversed(uint32_t i) { return i; }
inline uint32_t dim1_reversed(uint32_t i) {
  const Dim1Tables& T = kDim1Tables;
  return T.t[0][i & 0xFF] ^ T.t[1][(i >> 8) & 0xFF] ^ T.t[2][(i >> 16) & 0xFF] ^ T.t[3][i >> 24];
}

// Owen-scrambled coordinate from its bit-reversed form.
inline uint32_t scrambled(uint32_t reversed, uint32_t seed) { return reverse_bits(lk_permutation(reversed, seed)); }

inline uint32_t hash32(uint32_t a, uint32_t b) {  // a small integer hash for the per-group seeds
  uint32_t h = a * 0x9e3779b9u ^ (b + 0x7f4a7c15u) * 0x85ebca6bu;
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return h;
}

}  // namespace sobol
}  // namespace vxpg
