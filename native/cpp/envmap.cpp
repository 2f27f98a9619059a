#include "envmap.h"
#include "texture.h"

#include <stdexcept>

namespace vxpg {

namespace {

inline int wrap(int x, int n) {
  x %= n;
  return x < 0 ? x + n : x;
}
inline int clampi(int x, int lo, int hi) { return x < lo ? lo : (x > hi ? hi : x); }

// Normalised prefix sums of f[0..n) into cdf[0..n] (double accumulation; cdf[n] = 1 exactly).
// A zero row gets a uniform cdf (it is never selected, but stays well defined).
void build_cdf(const float* f, int n, float* cdf) {
  double total = 0;
  for (int i = 0; i < n; ++i) total += f[i];
  cdf[0] = 0;
  if (!(total > 0)) {
    for (int i = 1; i <= n; ++i) cdf[i] = float(double(i) / n);
  } else {
    double acc = 0;
    for (int i = 0; i < n; ++i) {
      acc += f[i];
      cdf[i + 1] = float(acc / total);
    }
  }
  cdf[n] = 1.0f;
}

}  // namespace

EnvMap::EnvMap(const float* pixels, int width, int height, int channels, const float world_to_map[9], Interp interp,
               bool srgb_encoded)
    : w_(width), h_(height), interp_(interp), srgb_encoded_(srgb_encoded) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("environment map: empty image");
  if (channels != 3 && channels != 4) throw std::invalid_argument("environment map: expected 3 or 4 channels");
  for (int i = 0; i < 9; ++i) R_[i] = world_to_map[i];
  const size_t n = size_t(w_) * h_;
  rgb_.resize(3 * n);
  for (size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      float v = pixels[channels * i + k];
      rgb_[3 * i + k] = std::isfinite(v) && v > 0 ? v : 0.0f;
    }

  // Luminance per texel; for Linear, averaged over the texel's cell as the bilinear lookup
  // reconstructs it: the separable [1/8, 3/4, 1/8] filter (wrapping in u, clamped in v).
  func_.resize(n);
  // (Decoded texels: decoding after interpolation keeps the bilinear support, so the same
  // filter bounds where eval() is non-zero.)
  std::vector<float> lin(srgb_encoded_ ? 3 * n : 0);
  for (size_t i = 0; i < lin.size(); ++i) lin[i] = srgb_code_to_linear(rgb_[i]);
  const std::vector<float>& linear = srgb_encoded_ ? lin : rgb_;
  for (size_t i = 0; i < n; ++i)
    func_[i] = std::max(0.0f, luminance(Color(linear[3 * i], linear[3 * i + 1], linear[3 * i + 2])));
  if (interp_ == Interp::Linear) {
    std::vector<float> tmp(n);
    for (int y = 0; y < h_; ++y)
      for (int x = 0; x < w_; ++x) {
        const float* row = &func_[size_t(y) * w_];
        tmp[size_t(y) * w_ + x] = 0.75f * row[x] + 0.125f * (row[wrap(x - 1, w_)] + row[wrap(x + 1, w_)]);
      }
    for (int y = 0; y < h_; ++y)
      for (int x = 0; x < w_; ++x)
        func_[size_t(y) * w_ + x] =
            0.75f * tmp[size_t(y) * w_ + x] +
            0.125f * (tmp[size_t(clampi(y - 1, 0, h_ - 1)) * w_ + x] + tmp[size_t(clampi(y + 1, 0, h_ - 1)) * w_ + x]);
  }

  // Weights lum * sin(theta) (the Jacobian of the (u, v) -> sphere map), the marginal over rows
  // and the conditional cdfs over columns.
  row_func_.assign(h_, 0.0f);
  row_cdf_.resize(h_ + 1);
  col_cdf_.resize(size_t(h_) * (w_ + 1));
  double total = 0, sin_sum = 0;
  double avg[3] = {0, 0, 0};
  for (int y = 0; y < h_; ++y) {
    const float sin_t = std::sin(kPi * (y + 0.5f) / h_);  // theta = pi (1 - v); sin is symmetric
    double row = 0;
    for (int x = 0; x < w_; ++x) {
      size_t i = size_t(y) * w_ + x;
      func_[i] *= sin_t;
      row += func_[i];
      for (int k = 0; k < 3; ++k) avg[k] += double(linear[3 * i + k]) * sin_t;
    }
    sin_sum += double(sin_t) * w_;
    row_func_[y] = float(row);
    total += row;
    build_cdf(&func_[size_t(y) * w_], w_, &col_cdf_[size_t(y) * (w_ + 1)]);
  }
  build_cdf(row_func_.data(), h_, row_cdf_.data());
  total_ = total;
  average_ = Color(float(avg[0] / sin_sum), float(avg[1] / sin_sum), float(avg[2] / sin_sum));
}

Vec2 EnvMap::direction_to_uv(const Vec3& m) {
  float u = (std::atan2(m.y, m.x) - kPi) / (-2 * kPi);
  float v = (std::acos(clampf(m.z, -1, 1)) - kPi) / (-kPi);
  return {u, v};
}

Vec3 EnvMap::uv_to_direction(float u, float v) {
  float phi = -2 * kPi * u + kPi, theta = -kPi * v + kPi;
  float st = std::sin(theta);
  return {st * std::cos(phi), st * std::sin(phi), std::cos(theta)};
}

Vec3 EnvMap::to_map(const Vec3& d) const {
  return {R_[0] * d.x + R_[1] * d.y + R_[2] * d.z, R_[3] * d.x + R_[4] * d.y + R_[5] * d.z,
          R_[6] * d.x + R_[7] * d.y + R_[8] * d.z};
}

Vec3 EnvMap::to_world(const Vec3& m) const {  // R is orthogonal: its inverse is its transpose
  return {R_[0] * m.x + R_[3] * m.y + R_[6] * m.z, R_[1] * m.x + R_[4] * m.y + R_[7] * m.z,
          R_[2] * m.x + R_[5] * m.y + R_[8] * m.z};
}

Color EnvMap::texel(int x, int y) const {
  const float* c = &rgb_[3 * (size_t(clampi(y, 0, h_ - 1)) * w_ + wrap(x, w_))];
  return {c[0], c[1], c[2]};
}

Color EnvMap::decode(const Color& c) const { return srgb_encoded_ ? srgb_code_to_linear(c) : c; }

Color EnvMap::eval(const Vec3& d) const {
  Vec2 uv = direction_to_uv(normalize(to_map(d)));
  if (interp_ == Interp::Closest) return decode(texel(floor_int(uv.x * w_), floor_int(uv.y * h_)));
  // Bilinear between texel centres ((i + 0.5) / n), as Cycles' Linear interpolation.
  float fx = uv.x * w_ - 0.5f, fy = uv.y * h_ - 0.5f;
  float x0 = std::floor(fx), y0 = std::floor(fy);
  float tx = fx - x0, ty = fy - y0;
  int ix = int(x0), iy = int(y0);
  Color c0 = texel(ix, iy) * (1 - tx) + texel(ix + 1, iy) * tx;
  Color c1 = texel(ix, iy + 1) * (1 - tx) + texel(ix + 1, iy + 1) * tx;
  return decode(c0 * (1 - ty) + c1 * ty);
}

int EnvMap::find_bin(const float* cdf, int n, float u) {
  int i = int(std::upper_bound(cdf + 1, cdf + n + 1, u) - (cdf + 1));
  if (i > n - 1) i = n - 1;
  while (i > 0 && !(cdf[i + 1] > cdf[i])) --i;  // never a zero-probability bin
  return i;
}

bool EnvMap::sample(Vec2 u, Vec3* wi, float* pdf_out) const {
  if (black()) return false;
  int y = find_bin(row_cdf_.data(), h_, u.y);
  float r0 = row_cdf_[y], r1 = row_cdf_[y + 1];
  float dy = r1 > r0 ? clampf((u.y - r0) / (r1 - r0), 0, 1) : 0.5f;
  const float* cc = &col_cdf_[size_t(y) * (w_ + 1)];
  int x = find_bin(cc, w_, u.x);
  float c0 = cc[x], c1 = cc[x + 1];
  float dx = c1 > c0 ? clampf((u.x - c0) / (c1 - c0), 0, 1) : 0.5f;
  Vec3 m = uv_to_direction((x + dx) / w_, (y + dy) / h_);
  *wi = normalize(to_world(m));
  // The pdf of the returned direction as pdf() evaluates it, so that the sample and the MIS
  // weight of a BSDF ray in the same direction use exactly the same value.
  *pdf_out = pdf(*wi);
  return *pdf_out > 0;
}

float EnvMap::pdf(const Vec3& d) const {
  if (black()) return 0;
  Vec3 m = normalize(to_map(d));
  float sin_t = std::sqrt(m.x * m.x + m.y * m.y);
  if (!(sin_t > 0)) return 0;
  Vec2 uv = direction_to_uv(m);
  int x = wrap(floor_int(uv.x * w_), w_), y = clampi(floor_int(uv.y * h_), 0, h_ - 1);
  double pdf_uv = double(func_[size_t(y) * w_ + x]) * (double(w_) * h_) / total_;
  return float(pdf_uv / (2 * double(kPi) * kPi * sin_t));
}

}  // namespace vxpg
