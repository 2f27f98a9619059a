// Procedural textures matching Cycles (see procedural.h). Written against the behaviour of
// Cycles' SVM kernels: every rounding-relevant step (coordinate wrapping, interpolation order,
// the hash of float bit patterns, seeds) follows it so results agree to float precision.
#include "procedural.h"

#include <cfloat>
#include <cstring>

namespace vxpg {
namespace proc {
namespace {

// ---- small fixed-size float vectors --------------------------------------------------------
template <int D>
struct VecN {
  float v[D];
  float& operator[](int i) { return v[i]; }
  float operator[](int i) const { return v[i]; }
};

template <int D>
VecN<D> filled(float f) {
  VecN<D> r;
  for (int d = 0; d < D; ++d) r[d] = f;
  return r;
}
template <int D>
VecN<D> add(const VecN<D>& a, const VecN<D>& b) {
  VecN<D> r;
  for (int d = 0; d < D; ++d) r[d] = a[d] + b[d];
  return r;
}
template <int D>
VecN<D> sub(const VecN<D>& a, const VecN<D>& b) {
  VecN<D> r;
  for (int d = 0; d < D; ++d) r[d] = a[d] - b[d];
  return r;
}
template <int D>
VecN<D> scaled(const VecN<D>& a, float s) {
  VecN<D> r;
  for (int d = 0; d < D; ++d) r[d] = a[d] * s;
  return r;
}
template <int D>
VecN<D> lerpv(const VecN<D>& a, const VecN<D>& b, float t) {
  VecN<D> r;
  for (int d = 0; d < D; ++d) r[d] = a[d] + t * (b[d] - a[d]);
  return r;
}
template <int D>
float dotn(const VecN<D>& a, const VecN<D>& b) {
  float s = a[0] * b[0];
  for (int d = 1; d < D; ++d) s += a[d] * b[d];
  return s;
}

inline float lerp(float a, float b, float t) { return a + t * (b - a); }
inline float saturate(float x) { return std::min(std::max(x, 0.0f), 1.0f); }
inline uint32_t bits(float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  return u;
}

// ---- lookup3 (Bob Jenkins) final mix over 1-4 words ----------------------------------------
inline uint32_t rotl(uint32_t x, int k) { return (x << k) | (x >> (32 - k)); }

inline void lookup3_final(uint32_t& a, uint32_t& b, uint32_t& c) {
  c ^= b;
  c -= rotl(b, 14);
  a ^= c;
  a -= rotl(c, 11);
  b ^= a;
  b -= rotl(a, 25);
  c ^= b;
  c -= rotl(b, 16);
  a ^= c;
  a -= rotl(c, 4);
  b ^= a;
  b -= rotl(a, 14);
  c ^= b;
  c -= rotl(b, 24);
}

inline void lookup3_mix(uint32_t& a, uint32_t& b, uint32_t& c) {
  a -= c;
  a ^= rotl(c, 4);
  c += b;
  b -= a;
  b ^= rotl(a, 6);
  a += c;
  c -= b;
  c ^= rotl(b, 8);
  b += a;
  a -= c;
  a ^= rotl(c, 16);
  c += b;
  b -= a;
  b ^= rotl(a, 19);
  a += c;
  c -= b;
  c ^= rotl(b, 4);
  b += a;
}

// Hash of n 32-bit words (n = 1..4), initial state 0xdeadbeef + 4n + 13 as in lookup3's hashword.
inline uint32_t hash_words(const uint32_t* k, int n) {
  uint32_t a, b, c;
  a = b = c = 0xdeadbeefu + (uint32_t(n) << 2) + 13u;
  if (n == 4) {
    a += k[0];
    b += k[1];
    c += k[2];
    lookup3_mix(a, b, c);
    a += k[3];
  } else {
    if (n >= 3) c += k[2];
    if (n >= 2) b += k[1];
    a += k[0];
  }
  lookup3_final(a, b, c);
  return c;
}

// [0, 2^32) -> [0, 1]: the uint rounds to float, then scales by 2^-32 (1 / float(0xFFFFFFFF)).
inline float unit_float(uint32_t h) { return float(h) * (1.0f / 4294967296.0f); }

inline float hashf(float a) {
  uint32_t k[1] = {bits(a)};
  return unit_float(hash_words(k, 1));
}
inline float hashf(float a, float b) {
  uint32_t k[2] = {bits(a), bits(b)};
  return unit_float(hash_words(k, 2));
}
inline float hashf(float a, float b, float c) {
  uint32_t k[3] = {bits(a), bits(b), bits(c)};
  return unit_float(hash_words(k, 3));
}
inline float hashf(float a, float b, float c, float d) {
  uint32_t k[4] = {bits(a), bits(b), bits(c), bits(d)};
  return unit_float(hash_words(k, 4));
}

template <int D>
uint32_t hash_cell(const int* c) {
  uint32_t k[4];
  for (int d = 0; d < D; ++d) k[d] = uint32_t(c[d]);
  return hash_words(k, D);
}

// Scalar hash of a float vector (White Noise Value).
template <int D>
float hash_vec(const VecN<D>& p) {
  if constexpr (D == 1) return hashf(p[0]);
  else if constexpr (D == 2) return hashf(p[0], p[1]);
  else if constexpr (D == 3) return hashf(p[0], p[1], p[2]);
  else return hashf(p[0], p[1], p[2], p[3]);
}

// Colour hash of a float vector (White Noise / Voronoi Color): three decorrelated hashes.
template <int D>
Vec3 hash_vec_to_color(const VecN<D>& p) {
  if constexpr (D == 1) return {hashf(p[0]), hashf(p[0], 1.0f), hashf(p[0], 2.0f)};
  else if constexpr (D == 2) return {hashf(p[0], p[1]), hashf(p[0], p[1], 1.0f), hashf(p[0], p[1], 2.0f)};
  else if constexpr (D == 3)
    return {hashf(p[0], p[1], p[2]), hashf(p[0], p[1], p[2], 1.0f), hashf(p[0], p[1], p[2], 2.0f)};
  else return {hashf(p[0], p[1], p[2], p[3]), hashf(p[2], p[0], p[3], p[1]), hashf(p[3], p[2], p[1], p[0])};
}

// PCG 2D/3D/4D integer hashes (Jarzynski & Olano 2020) in Cycles' signed-integer form (arithmetic
// shift, 31-bit result), used for Voronoi cells; [0, 2^31) -> [0, 1].
inline uint32_t xorshift16s(uint32_t v) { return v ^ uint32_t(int32_t(v) >> 16); }

template <int D>
void pcg_hash(uint32_t* v) {
  const uint32_t m = 1664525u;
  for (int d = 0; d < D; ++d) v[d] = v[d] * m + 1013904223u;
  for (int round = 0; round < 2; ++round) {
    if constexpr (D == 2) {
      v[0] += v[1] * m;
      v[1] += v[0] * m;
    } else if constexpr (D == 3) {
      v[0] += v[1] * v[2];
      v[1] += v[2] * v[0];
      v[2] += v[0] * v[1];
    } else {
      v[0] += v[1] * v[3];
      v[1] += v[2] * v[0];
      v[2] += v[0] * v[1];
      v[3] += v[1] * v[2];
    }
    if (round == 0)
      for (int d = 0; d < D; ++d) v[d] = xorshift16s(v[d]);
  }
  for (int d = 0; d < D; ++d) v[d] &= 0x7FFFFFFFu;
}

inline float unit_float31(uint32_t h) { return float(int32_t(h)) * (1.0f / 2147483648.0f); }

// Voronoi cell feature point in [0, 1]^D. Blender 5 hashes the integer cell with PCG (1D keeps
// the float hash); Blender 4 hashed the float cell corner with lookup3.
template <int D>
VecN<D> cell_point(const int* c, const VecN<D>& cf, bool int_hash) {
  VecN<D> r;
  if constexpr (D == 1) {
    r[0] = hashf(cf[0]);
  } else if (int_hash) {
    uint32_t v[D];
    for (int d = 0; d < D; ++d) v[d] = uint32_t(c[d]);
    pcg_hash<D>(v);
    for (int d = 0; d < D; ++d) r[d] = unit_float31(v[d]);
  } else if constexpr (D == 2) {
    r[0] = hashf(cf[0], cf[1]);
    r[1] = hashf(cf[0], cf[1], 1.0f);
  } else if constexpr (D == 3) {
    r[0] = hashf(cf[0], cf[1], cf[2]);
    r[1] = hashf(cf[0], cf[1], cf[2], 1.0f);
    r[2] = hashf(cf[0], cf[1], cf[2], 2.0f);
  } else {
    r[0] = hashf(cf[0], cf[1], cf[2], cf[3]);
    r[1] = hashf(cf[3], cf[0], cf[1], cf[2]);
    r[2] = hashf(cf[2], cf[3], cf[0], cf[1]);
    r[3] = hashf(cf[1], cf[2], cf[3], cf[0]);
  }
  return r;
}

// Voronoi cell colour. PCG: 2D hashes (x, y, 0) in 3D, 4D keeps xyz of its 4D hash.
template <int D>
Vec3 cell_color(const int* c, const VecN<D>& cf, bool int_hash) {
  if (D == 1 || !int_hash) return hash_vec_to_color<D>(cf);
  uint32_t v[4] = {0, 0, 0, 0};
  for (int d = 0; d < D; ++d) v[d] = uint32_t(c[d]);
  if constexpr (D == 4) pcg_hash<4>(v);
  else pcg_hash<3>(v);
  return {unit_float31(v[0]), unit_float31(v[1]), unit_float31(v[2])};
}

// ---- Perlin gradient noise ------------------------------------------------------------------
inline float fade(float t) { return (t * t) * (t * (t * (t * 6.0f - 15.0f) + 10.0f)); }
inline float fade1(float t) { return t * t * t * (t * (t * 6.0f - 15.0f) + 10.0f); }

// Dot of the lattice gradient chosen by h with the offset f (Perlin's improved-noise sets).
template <int D>
float gradient(uint32_t h, const float* f) {
  if constexpr (D == 1) {
    uint32_t k = h & 15u;
    float g = float(1 + (k & 7u));
    return ((k & 8u) ? -g : g) * f[0];
  } else if constexpr (D == 2) {
    uint32_t k = h & 7u;
    float u = k < 4 ? f[0] : f[1];
    float v = 2.0f * (k < 4 ? f[1] : f[0]);
    return ((k & 1u) ? -u : u) + ((k & 2u) ? -v : v);
  } else if constexpr (D == 3) {
    uint32_t k = h & 15u;
    float u = k < 8 ? f[0] : f[1];
    float v = k < 4 ? f[1] : ((k == 12 || k == 14) ? f[0] : f[2]);
    return ((k & 1u) ? -u : u) + ((k & 2u) ? -v : v);
  } else {
    uint32_t k = h & 31u;
    float u = k < 24 ? f[0] : f[1];
    float v = k < 16 ? f[1] : f[2];
    float s = k < 8 ? f[2] : f[3];
    return ((k & 1u) ? -u : u) + ((k & 2u) ? -v : v) + ((k & 4u) ? -s : s);
  }
}

template <int D>
float perlin(const VecN<D>& p) {
  int cell[D];
  float fr[D], u[D];
  for (int d = 0; d < D; ++d) {
    float fl = std::floor(p[d]);
    cell[d] = floor_int(p[d]);  // NaN and huge inputs clamp (an int() of them is undefined)
    fr[d] = p[d] - fl;
    u[d] = D == 1 ? fade1(fr[d]) : fade(fr[d]);
  }
  constexpr int N = 1 << D;
  float val[N];
  for (int corner = 0; corner < N; ++corner) {  // bit d of corner: +1 along axis d
    int c[D];
    float off[D];
    for (int d = 0; d < D; ++d) {
      int b = (corner >> d) & 1;
      c[d] = cell[d] + b;
      off[d] = b ? fr[d] - 1.0f : fr[d];
    }
    val[corner] = gradient<D>(hash_cell<D>(c), off);
  }
  // Interpolate along x first, then y, z, w.
  for (int d = 0, n = N; d < D; ++d, n >>= 1)
    for (int j = 0; j < n / 2; ++j) val[j] = lerp(val[2 * j], val[2 * j + 1], u[d]);
  return val[0];
}

// Signed noise in about [-1, 1]; coordinates wrap every 1e5 to keep float precision.
template <int D>
float snoise(VecN<D> p) {
  static constexpr float kScale[5] = {0, 0.2500f, 0.6616f, 0.9820f, 0.8344f};
  for (int d = 0; d < D; ++d) p[d] = std::fmod(p[d], 100000.0f);
  return kScale[D] * perlin<D>(p);
}

// ---- fractal sums ---------------------------------------------------------------------------
template <int D>
float fbm(const VecN<D>& p, float detail, float roughness, float lacunarity, bool normalize) {
  float fscale = 1, amp = 1, maxamp = 0, sum = 0;
  int octaves = int(detail);
  for (int i = 0; i <= octaves; ++i) {
    sum += snoise<D>(scaled(p, fscale)) * amp;
    maxamp += amp;
    amp *= roughness;
    fscale *= lacunarity;
  }
  float rmd = detail - std::floor(detail);
  if (rmd != 0.0f) {
    float sum2 = sum + snoise<D>(scaled(p, fscale)) * amp;
    if (normalize) return lerp(0.5f * sum / maxamp + 0.5f, 0.5f * sum2 / (maxamp + amp) + 0.5f, rmd);
    return lerp(sum, sum2, rmd);
  }
  return normalize ? 0.5f * sum / maxamp + 0.5f : sum;
}

template <int D>
float multifractal(VecN<D> p, float detail, float roughness, float lacunarity) {
  float value = 1, pwr = 1;
  int octaves = int(detail);
  for (int i = 0; i <= octaves; ++i) {
    value *= pwr * snoise<D>(p) + 1.0f;
    pwr *= roughness;
    p = scaled(p, lacunarity);
  }
  float rmd = detail - std::floor(detail);
  if (rmd != 0.0f) value *= rmd * pwr * snoise<D>(p) + 1.0f;
  return value;
}

template <int D>
float hetero_terrain(VecN<D> p, float detail, float roughness, float lacunarity, float offset) {
  float pwr = roughness;
  float value = offset + snoise<D>(p);
  p = scaled(p, lacunarity);
  int octaves = int(detail);
  for (int i = 1; i <= octaves; ++i) {
    value += (snoise<D>(p) + offset) * pwr * value;
    pwr *= roughness;
    p = scaled(p, lacunarity);
  }
  float rmd = detail - std::floor(detail);
  if (rmd != 0.0f) value += rmd * ((snoise<D>(p) + offset) * pwr * value);
  return value;
}

template <int D>
float hybrid_multifractal(VecN<D> p, float detail, float roughness, float lacunarity, float offset, float gain) {
  float pwr = 1, value = 0, weight = 1;
  int octaves = int(detail);
  for (int i = 0; weight > 0.001f && i <= octaves; ++i) {
    weight = std::min(weight, 1.0f);
    float signal = (snoise<D>(p) + offset) * pwr;
    pwr *= roughness;
    value += weight * signal;
    weight *= gain * signal;
    p = scaled(p, lacunarity);
  }
  float rmd = detail - std::floor(detail);
  if (rmd != 0.0f && weight > 0.001f) {
    weight = std::min(weight, 1.0f);
    value += rmd * weight * ((snoise<D>(p) + offset) * pwr);
  }
  return value;
}

template <int D>
float ridged_multifractal(VecN<D> p, float detail, float roughness, float lacunarity, float offset, float gain) {
  float pwr = roughness;
  float signal = offset - std::fabs(snoise<D>(p));
  signal *= signal;
  float value = signal;
  int octaves = int(detail);
  for (int i = 1; i <= octaves; ++i) {
    p = scaled(p, lacunarity);
    float weight = saturate(signal * gain);
    signal = offset - std::fabs(snoise<D>(p));
    signal *= signal;
    signal *= weight;
    value += signal * pwr;
    pwr *= roughness;
  }
  return value;
}

template <int D>
float fractal(const NoiseParams& np, const VecN<D>& p, float detail, float roughness) {
  switch (np.type) {
    case NT_MULTIFRACTAL: return multifractal<D>(p, detail, roughness, np.lacunarity);
    case NT_HYBRID_MULTIFRACTAL: return hybrid_multifractal<D>(p, detail, roughness, np.lacunarity, np.offset, np.gain);
    case NT_RIDGED_MULTIFRACTAL: return ridged_multifractal<D>(p, detail, roughness, np.lacunarity, np.offset, np.gain);
    case NT_HETERO_TERRAIN: return hetero_terrain<D>(p, detail, roughness, np.lacunarity, np.offset);
    default: return fbm<D>(p, detail, roughness, np.lacunarity, np.normalize);
  }
}

// Seed offsets in [100, 200]^D: hashes of (seed, axis), or of seed alone in 1D.
template <int D>
VecN<D> seed_offset(float seed) {
  VecN<D> r;
  if constexpr (D == 1) {
    r[0] = 100.0f + hashf(seed) * 100.0f;
  } else {
    for (int d = 0; d < D; ++d) r[d] = 100.0f + hashf(seed, float(d)) * 100.0f;
  }
  return r;
}

template <int D>
float noise_nd(const NoiseParams& np, VecN<D> p, Vec3* color) {
  float detail = clampf(np.detail, 0.0f, 15.0f), roughness = std::max(np.roughness, 0.0f);
  if (np.distortion != 0.0f) {
    VecN<D> disp;
    for (int d = 0; d < D; ++d) disp[d] = snoise<D>(add(p, seed_offset<D>(float(d)))) * np.distortion;
    p = add(p, disp);
  }
  float value = fractal<D>(np, p, detail, roughness);
  if (color) {
    // Colour seeds follow the distortion seeds (D of them).
    *color = Vec3(value, fractal<D>(np, add(p, seed_offset<D>(float(D))), detail, roughness),
                  fractal<D>(np, add(p, seed_offset<D>(float(D + 1))), detail, roughness));
  }
  return value;
}

// ---- Voronoi --------------------------------------------------------------------------------
struct VParams {
  int feature, metric;
  bool normalize, int_hash;
  float scale, detail, roughness, lacunarity, smoothness, exponent, randomness, max_distance;
};

template <int D>
float vdistance(const VecN<D>& a, const VecN<D>& b, const VParams& vp) {
  if constexpr (D == 1) {
    return std::fabs(b[0] - a[0]);
  } else {
    VecN<D> d = sub(a, b);
    switch (vp.metric) {
      case VM_EUCLIDEAN: return std::sqrt(dotn(d, d));
      case VM_MANHATTAN: {
        float s = std::fabs(d[0]);
        for (int k = 1; k < D; ++k) s += std::fabs(d[k]);
        return s;
      }
      case VM_CHEBYCHEV: {
        float s = std::fabs(d[0]);
        for (int k = 1; k < D; ++k) s = std::max(s, std::fabs(d[k]));
        return s;
      }
      case VM_MINKOWSKI: {
        float s = std::pow(std::fabs(d[0]), vp.exponent);
        for (int k = 1; k < D; ++k) s += std::pow(std::fabs(d[k]), vp.exponent);
        return std::pow(s, 1.0f / vp.exponent);
      }
    }
    return 0.0f;
  }
}

template <int D>
float euclid(const VecN<D>& a, const VecN<D>& b) {
  if constexpr (D == 1) return std::fabs(a[0] - b[0]);
  VecN<D> d = sub(a, b);
  return std::sqrt(dotn(d, d));
}

// Offsets of the 3^D (R = 1) or 5^D (R = 2) neighbour cells, x varying fastest.
template <int D, int R>
VecN<D> neighbour(int idx) {
  VecN<D> o;
  for (int d = 0; d < D; ++d) {
    o[d] = float(idx % (2 * R + 1) - R);
    idx /= 2 * R + 1;
  }
  return o;
}
constexpr int ipow(int b, int e) { return e == 0 ? 1 : b * ipow(b, e - 1); }

template <int D>
struct VOctave {
  float distance = 0;
  Vec3 color;
  float pos[4] = {0, 0, 0, 0};  // (x, y, z, w) as Cycles' float4 position
};

template <int D>
void set_pos(VOctave<D>& o, const VecN<D>& p) {
  if constexpr (D == 1) o.pos[3] = p[0];
  else
    for (int d = 0; d < D; ++d) o.pos[d] = p[d];
}

// The cell containing a coordinate: float corner, integer index and the local position.
template <int D>
struct VCell {
  VecN<D> f, local;
  int i[D];
  bool int_hash;
  VCell(const VecN<D>& co, bool pcg) : int_hash(pcg) {
    for (int d = 0; d < D; ++d) {
      f[d] = std::floor(co[d]);
      local[d] = co[d] - f[d];
      i[d] = floor_int(co[d]);
    }
  }
  void neighbour_index(const VecN<D>& off, int* out) const {
    for (int d = 0; d < D; ++d) out[d] = i[d] + int(off[d]);
  }
  VecN<D> point(const VecN<D>& off, float randomness) const {
    int n[D];
    neighbour_index(off, n);
    return add(off, scaled(cell_point<D>(n, add(f, off), int_hash), randomness));
  }
  Vec3 color(const VecN<D>& off) const {
    int n[D];
    neighbour_index(off, n);
    return cell_color<D>(n, add(f, off), int_hash);
  }
};

template <int D>
VOctave<D> voronoi_f1(const VParams& vp, const VecN<D>& co) {
  VCell<D> cell(co, vp.int_hash);
  const VecN<D>& local = cell.local;
  float best = FLT_MAX;
  VecN<D> best_off = filled<D>(0), best_pos = filled<D>(0);
  for (int i = 0; i < ipow(3, D); ++i) {
    VecN<D> off = neighbour<D, 1>(i);
    VecN<D> pt = cell.point(off, vp.randomness);
    float dist = vdistance<D>(pt, local, vp);
    if (dist < best) {
      best = dist;
      best_off = off;
      best_pos = pt;
    }
  }
  VOctave<D> o;
  o.distance = best;
  o.color = cell.color(best_off);
  set_pos<D>(o, add(best_pos, cell.f));
  return o;
}

template <int D>
VOctave<D> voronoi_f2(const VParams& vp, const VecN<D>& co) {
  VCell<D> cell(co, vp.int_hash);
  const VecN<D>& local = cell.local;
  float d1 = FLT_MAX, d2 = FLT_MAX;
  VecN<D> off1 = filled<D>(0), pos1 = filled<D>(0), off2 = filled<D>(0), pos2 = filled<D>(0);
  for (int i = 0; i < ipow(3, D); ++i) {
    VecN<D> off = neighbour<D, 1>(i);
    VecN<D> pt = cell.point(off, vp.randomness);
    float dist = vdistance<D>(pt, local, vp);
    if (dist < d1) {
      d2 = d1;
      off2 = off1;
      pos2 = pos1;
      d1 = dist;
      off1 = off;
      pos1 = pt;
    } else if (dist < d2) {
      d2 = dist;
      off2 = off;
      pos2 = pt;
    }
  }
  VOctave<D> o;
  o.distance = d2;
  o.color = cell.color(off2);
  set_pos<D>(o, add(pos2, cell.f));
  return o;
}

inline float smoothstep01(float x) {
  if (x < 0.0f) return 0.0f;
  if (x >= 1.0f) return 1.0f;
  return (3.0f - 2.0f * x) * (x * x);
}

template <int D>
VOctave<D> voronoi_smooth_f1(const VParams& vp, const VecN<D>& co) {
  VCell<D> cell(co, vp.int_hash);
  const VecN<D>& local = cell.local;
  float sd = 0, h = -1;
  Vec3 sc(0);
  VecN<D> sp = filled<D>(0);
  for (int i = 0; i < ipow(5, D); ++i) {
    VecN<D> off = neighbour<D, 2>(i);
    VecN<D> pt = cell.point(off, vp.randomness);
    float dist = vdistance<D>(pt, local, vp);
    h = h == -1.0f ? 1.0f : smoothstep01(0.5f + 0.5f * (sd - dist) / vp.smoothness);
    float corr = vp.smoothness * h * (1.0f - h);
    sd = lerp(sd, dist, h) - corr;
    corr /= 1.0f + 3.0f * vp.smoothness;
    Vec3 cc = cell.color(off);
    sc = Vec3(lerp(sc.x, cc.x, h), lerp(sc.y, cc.y, h), lerp(sc.z, cc.z, h)) - Vec3(corr);
    sp = sub(lerpv(sp, pt, h), filled<D>(corr));
  }
  VOctave<D> o;
  o.distance = sd;
  o.color = sc;
  set_pos<D>(o, add(cell.f, sp));
  return o;
}

template <int D>
float voronoi_edge(const VParams& vp, const VecN<D>& co) {
  VCell<D> cell(co, vp.int_hash);
  const VecN<D>& local = cell.local;
  if constexpr (D == 1) {
    float c = cell.f[0];
    float mid = hashf(c) * vp.randomness;
    float left = -1.0f + hashf(c - 1.0f) * vp.randomness;
    float right = 1.0f + hashf(c + 1.0f) * vp.randomness;
    return std::min(std::fabs((mid + left) / 2.0f - local[0]), std::fabs((mid + right) / 2.0f - local[0]));
  } else {
    VecN<D> to_closest = filled<D>(0);
    float best = FLT_MAX;
    for (int i = 0; i < ipow(3, D); ++i) {
      VecN<D> v = sub(cell.point(neighbour<D, 1>(i), vp.randomness), local);
      float dd = dotn(v, v);
      if (dd < best) {
        best = dd;
        to_closest = v;
      }
    }
    best = FLT_MAX;
    for (int i = 0; i < ipow(3, D); ++i) {
      VecN<D> v = sub(cell.point(neighbour<D, 1>(i), vp.randomness), local);
      VecN<D> perp = sub(v, to_closest);
      float pp = dotn(perp, perp);
      if (pp > 0.0001f) {
        float len = std::sqrt(pp);
        VecN<D> n = scaled(perp, 1.0f / len);
        VecN<D> mid = scaled(add(to_closest, v), 0.5f);
        best = std::min(best, dotn(mid, n));
      }
    }
    return best;
  }
}

template <int D>
float voronoi_radius(const VParams& vp, const VecN<D>& co) {
  VCell<D> cell(co, vp.int_hash);
  const VecN<D>& local = cell.local;
  VecN<D> closest = filled<D>(0), closest_off = filled<D>(0);
  float best = FLT_MAX;
  for (int i = 0; i < ipow(3, D); ++i) {
    VecN<D> off = neighbour<D, 1>(i);
    VecN<D> pt = cell.point(off, vp.randomness);
    float dist = euclid<D>(pt, local);
    if (dist < best) {
      best = dist;
      closest = pt;
      closest_off = off;
    }
  }
  best = FLT_MAX;
  VecN<D> second = filled<D>(0);
  for (int i = 0; i < ipow(3, D); ++i) {
    if (i == (ipow(3, D) - 1) / 2) continue;  // the centre cell
    VecN<D> off = add(neighbour<D, 1>(i), closest_off);
    VecN<D> pt = cell.point(off, vp.randomness);
    float dist = euclid<D>(closest, pt);
    if (dist < best) {
      best = dist;
      second = pt;
    }
  }
  return euclid<D>(second, closest) / 2.0f;
}

template <int D>
VOctave<D> voronoi_octave(const VParams& vp, const VecN<D>& co) {
  if (vp.feature == VF_F2) return voronoi_f2<D>(vp, co);
  if (vp.feature == VF_SMOOTH_F1 && vp.smoothness != 0.0f) return voronoi_smooth_f1<D>(vp, co);
  return voronoi_f1<D>(vp, co);
}

// Fractal Voronoi: octaves summed like fBM (positions blended by lerps).
template <int D>
VoronoiResult voronoi_fractal(const VParams& vp, const VecN<D>& co) {
  float amp = 1, max_amp = 0, scale = 1;
  float dist = 0;
  Vec3 col(0);
  float pos[4] = {0, 0, 0, 0};
  bool single = vp.detail == 0.0f || vp.roughness == 0.0f;
  for (int i = 0; i <= std::ceil(vp.detail); ++i) {
    VOctave<D> o = voronoi_octave<D>(vp, scaled(co, scale));
    if (single) {
      max_amp = 1;
      dist = o.distance;
      col = o.color;
      for (int k = 0; k < 4; ++k) pos[k] = o.pos[k];
      break;
    }
    if (i <= vp.detail) {
      max_amp += amp;
      dist += o.distance * amp;
      col += o.color * amp;
      for (int k = 0; k < 4; ++k) pos[k] = lerp(pos[k], o.pos[k] / scale, amp);
      scale *= vp.lacunarity;
      amp *= vp.roughness;
    } else {
      float rmd = vp.detail - std::floor(vp.detail);
      if (rmd != 0.0f) {
        max_amp = lerp(max_amp, max_amp + amp, rmd);
        dist = lerp(dist, dist + o.distance * amp, rmd);
        Vec3 c2 = col + o.color * amp;
        col = Vec3(lerp(col.x, c2.x, rmd), lerp(col.y, c2.y, rmd), lerp(col.z, c2.z, rmd));
        for (int k = 0; k < 4; ++k) pos[k] = lerp(pos[k], lerp(pos[k], o.pos[k] / scale, amp), rmd);
      }
    }
  }
  if (vp.normalize) {
    dist /= max_amp * vp.max_distance;
    col = Vec3(col.x / max_amp, col.y / max_amp, col.z / max_amp);
  }
  VoronoiResult r;
  r.distance = dist;
  r.color = col;
  auto sdiv = [&](float a) { return vp.scale != 0.0f ? a / vp.scale : 0.0f; };
  r.position = Vec3(sdiv(pos[0]), sdiv(pos[1]), sdiv(pos[2]));
  r.w = sdiv(pos[3]);
  return r;
}

template <int D>
float voronoi_fractal_edge(const VParams& vp, const VecN<D>& co) {
  float amp = 1, max_amp = vp.max_distance, scale = 1, dist = 8.0f;
  bool single = vp.detail == 0.0f || vp.roughness == 0.0f;
  for (int i = 0; i <= std::ceil(vp.detail); ++i) {
    float od = voronoi_edge<D>(vp, scaled(co, scale));
    if (single) {
      dist = od;
      break;
    }
    if (i <= vp.detail) {
      max_amp = lerp(max_amp, vp.max_distance / scale, amp);
      dist = lerp(dist, std::min(dist, od / scale), amp);
      scale *= vp.lacunarity;
      amp *= vp.roughness;
    } else {
      float rmd = vp.detail - std::floor(vp.detail);
      if (rmd != 0.0f) {
        float la = lerp(max_amp, vp.max_distance / scale, amp);
        max_amp = lerp(max_amp, la, rmd);
        float ld = lerp(dist, std::min(dist, od / scale), amp);
        dist = lerp(dist, std::min(dist, ld), rmd);
      }
    }
  }
  if (vp.normalize) dist /= max_amp;
  return dist;
}

template <int D>
VoronoiResult voronoi_nd(VParams vp, const VecN<D>& co) {
  VoronoiResult r;
  float edge = 0.5f + 0.5f * vp.randomness;
  if (vp.feature == VF_DISTANCE_TO_EDGE) {
    vp.max_distance = edge;
    r.distance = voronoi_fractal_edge<D>(vp, co);
    return r;
  }
  if (vp.feature == VF_N_SPHERE_RADIUS) {
    r.radius = voronoi_radius<D>(vp, co);
    return r;
  }
  float mult = vp.feature == VF_F2 ? 2.0f : 1.0f;
  if constexpr (D == 1) vp.max_distance = edge * mult;
  else vp.max_distance = vdistance<D>(filled<D>(0), filled<D>(edge), vp) * mult;
  return voronoi_fractal<D>(vp, co);
}

}  // namespace

uint32_t hash_u32(uint32_t kx) { return hash_words(&kx, 1); }
uint32_t hash_u32x4(uint32_t kx, uint32_t ky, uint32_t kz, uint32_t kw) {
  uint32_t k[4] = {kx, ky, kz, kw};
  return hash_words(k, 4);
}

float noise_texture(const NoiseParams& np, const Vec3& co, float w, Vec3* color) {
  Vec3 v = co * np.scale;
  float ws = w * np.scale;
  switch (np.dims) {
    case 1: return noise_nd<1>(np, VecN<1>{{ws}}, color);
    case 2: return noise_nd<2>(np, VecN<2>{{v.x, v.y}}, color);
    case 4: return noise_nd<4>(np, VecN<4>{{v.x, v.y, v.z, ws}}, color);
    default: return noise_nd<3>(np, VecN<3>{{v.x, v.y, v.z}}, color);
  }
}

float white_noise(int dims, const Vec3& co, float w, Vec3* color) {
  switch (dims) {
    case 1: {
      VecN<1> p{{w}};
      if (color) *color = hash_vec_to_color<1>(p);
      return hash_vec<1>(p);
    }
    case 2: {
      VecN<2> p{{co.x, co.y}};
      if (color) *color = hash_vec_to_color<2>(p);
      return hash_vec<2>(p);
    }
    case 4: {
      VecN<4> p{{co.x, co.y, co.z, w}};
      if (color) *color = hash_vec_to_color<4>(p);
      return hash_vec<4>(p);
    }
    default: {
      VecN<3> p{{co.x, co.y, co.z}};
      if (color) *color = hash_vec_to_color<3>(p);
      return hash_vec<3>(p);
    }
  }
}

VoronoiResult voronoi_texture(const VoronoiParams& p, const Vec3& co, float w) {
  VParams vp;
  vp.feature = p.feature;
  vp.metric = p.metric;
  vp.normalize = p.normalize;
  vp.int_hash = p.int_hash;
  vp.scale = p.scale;
  vp.detail = clampf(p.detail, 0.0f, 15.0f);
  vp.roughness = clampf(p.roughness, 0.0f, 1.0f);
  vp.lacunarity = p.lacunarity;
  vp.smoothness = clampf(p.smoothness / 2.0f, 0.0f, 0.5f);
  vp.exponent = p.exponent;
  vp.randomness = clampf(p.randomness, 0.0f, 1.0f);
  vp.max_distance = 0;
  Vec3 c = co * p.scale;
  float ws = w * p.scale;
  switch (p.dims) {
    case 1: return voronoi_nd<1>(vp, VecN<1>{{ws}});
    case 2: return voronoi_nd<2>(vp, VecN<2>{{c.x, c.y}});
    case 4: return voronoi_nd<4>(vp, VecN<4>{{c.x, c.y, c.z, ws}});
    default: return voronoi_nd<3>(vp, VecN<3>{{c.x, c.y, c.z}});
  }
}

float wave_texture(const WaveParams& wp, const Vec3& co) {
  Vec3 p = co * wp.scale;
  p = (p + Vec3(0.000001f)) * 0.999999f;  // precision guard on unit coordinates, as Cycles
  float n;
  if (wp.type == 0) {
    switch (wp.bands_dir) {
      case 0: n = p.x * 20.0f; break;
      case 1: n = p.y * 20.0f; break;
      case 2: n = p.z * 20.0f; break;
      default: n = (p.x + p.y + p.z) * 10.0f; break;
    }
  } else {
    Vec3 rp = p;
    if (wp.rings_dir == 0) rp.x = 0;
    else if (wp.rings_dir == 1) rp.y = 0;
    else if (wp.rings_dir == 2) rp.z = 0;
    n = length(rp) * 20.0f;
  }
  n += wp.phase;
  if (wp.distortion != 0.0f) {
    Vec3 q = p * wp.detail_scale;
    n += wp.distortion * (fbm<3>(VecN<3>{{q.x, q.y, q.z}}, wp.detail, wp.detail_roughness, 2.0f, true) * 2.0f - 1.0f);
  }
  const float two_pi = 6.2831853071795864f;
  if (wp.profile == 0) return 0.5f + 0.5f * std::sin(n - 1.5707963267948966f);
  n /= two_pi;
  if (wp.profile == 1) return n - std::floor(n);
  return std::fabs(n - std::floor(n + 0.5f)) * 2.0f;
}

}  // namespace proc
}  // namespace vxpg
