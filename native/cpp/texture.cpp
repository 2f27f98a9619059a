#include "texture.h"

namespace vxpg {
namespace {

// Texel index along one axis for the extension mode; -1 = outside (Clip).
inline int wrap(int i, int n, TexExtend ext) {
  switch (ext) {
    case TexExtend::Repeat: {
      int r = i % n;
      return r < 0 ? r + n : r;
    }
    case TexExtend::Extend: return i < 0 ? 0 : (i >= n ? n - 1 : i);
    case TexExtend::Clip: return (i < 0 || i >= n) ? -1 : i;
    case TexExtend::Mirror: {
      int p = 2 * n, r = i % p;
      if (r < 0) r += p;
      return r < n ? r : p - 1 - r;
    }
  }
  return 0;
}

// sRGB -> linear for interpolated codes in [0, 1] (Cycles' color_srgb_to_linear, negative -> 0):
// a 4096-interval table with linear interpolation (error < 1e-7) instead of three powf per lookup.
struct SrgbDecode {
  static constexpr int N = 4096;
  float t[N + 2];
  SrgbDecode() {
    for (int i = 0; i <= N + 1; ++i) {
      double c = std::min(1.0, double(i) / N);
      t[i] = float(c < 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4));
    }
  }
  float operator()(float c) const {
    if (!(c > 0)) return 0;
    if (c >= 1) return c == 1 ? 1.0f : float(std::pow((double(c) + 0.055) / 1.055, 2.4));
    float x = c * N;
    int i = int(x);
    float f = x - i;
    return t[i] + (t[i + 1] - t[i]) * f;
  }
};
const SrgbDecode srgb_decode;

// Uniform cubic B-spline weights for the taps at -1, 0, +1, +2 (Cycles' cubic: smooths, never
// overshoots: the weights are non-negative and sum to 1).
inline void bspline_weights(float t, float w[4]) {
  float t2 = t * t, t3 = t2 * t, s = 1 - t;
  w[0] = s * s * s * (1.0f / 6);
  w[1] = (3 * t3 - 6 * t2 + 4) * (1.0f / 6);
  w[2] = (-3 * t3 + 3 * t2 + 3 * t + 1) * (1.0f / 6);
  w[3] = t3 * (1.0f / 6);
}

}  // namespace

float srgb_code_to_linear(float c) { return srgb_decode(c); }

Rgba ImageTexture::lookup_raw(float u, float v, TexInterp interp, TexExtend ext, bool associate) const {
  if (width <= 0 || height <= 0 || !std::isfinite(u) || !std::isfinite(v)) return {Vec3(0), 0};
  float fx = u * width, fy = v * height;
  // Keep the integer conversion in range for huge coordinates (repeat is periodic anyway).
  const float lim = 1 << 24;
  fx = clampf(fx, -lim, lim);
  fy = clampf(fy, -lim, lim);
  Rgba out{Vec3(0), 0};
  if (interp == TexInterp::Closest) {
    int x = wrap(floor_int(fx), width, ext), y = wrap(floor_int(fy), height, ext);
    if (x < 0 || y < 0) return out;
    out = texel(x, y);
    if (associate) out.rgb *= out.a;
  } else {
    // Texel centres at integer + 0.5; Linear takes the 2x2 texels around, Cubic 4x4 (-1..+2).
    fx -= 0.5f;
    fy -= 0.5f;
    int x0 = floor_int(fx), y0 = floor_int(fy);
    float tx = fx - x0, ty = fy - y0;
    float wx[4], wy[4];
    int n = 2, first = 0;
    if (interp == TexInterp::Cubic) {
      bspline_weights(tx, wx);
      bspline_weights(ty, wy);
      n = 4;
      first = -1;
    } else {
      wx[0] = 1 - tx, wx[1] = tx, wy[0] = 1 - ty, wy[1] = ty;
    }
    int xs[4], ys[4];
    for (int i = 0; i < n; ++i) {
      xs[i] = wrap(x0 + first + i, width, ext);
      ys[i] = wrap(y0 + first + i, height, ext);
    }
    for (int j = 0; j < n; ++j) {
      if (ys[j] < 0) continue;  // clipped texels are transparent black
      for (int i = 0; i < n; ++i) {
        if (xs[i] < 0) continue;
        float w = wx[i] * wy[j];
        Rgba t = texel(xs[i], ys[j]);
        out.rgb += t.rgb * (associate ? w * t.a : w);
        out.a += t.a * w;
      }
    }
  }
  return out;
}

}  // namespace vxpg
