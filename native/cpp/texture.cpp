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

}  // namespace

Rgba ImageTexture::lookup(float u, float v, TexInterp interp, TexExtend ext) const {
  if (width <= 0 || height <= 0 || !std::isfinite(u) || !std::isfinite(v)) return {Vec3(0), 0};
  if (ext == TexExtend::Clip && (u < 0 || u > 1 || v < 0 || v > 1)) return {Vec3(0), 0};
  float fx = u * width, fy = v * height;
  // Keep the integer conversion in range for huge coordinates (repeat is periodic anyway).
  const float lim = 1 << 24;
  fx = clampf(fx, -lim, lim);
  fy = clampf(fy, -lim, lim);
  if (interp == TexInterp::Closest) {
    int x = wrap(int(std::floor(fx)), width, ext), y = wrap(int(std::floor(fy)), height, ext);
    if (x < 0 || y < 0) return {Vec3(0), 0};
    return texel(x, y);
  }
  fx -= 0.5f;
  fy -= 0.5f;
  int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
  float tx = fx - x0, ty = fy - y0;
  int xs[2] = {wrap(x0, width, ext), wrap(x0 + 1, width, ext)};
  int ys[2] = {wrap(y0, height, ext), wrap(y0 + 1, height, ext)};
  Rgba out{Vec3(0), 0};
  for (int j = 0; j < 2; ++j)
    for (int i = 0; i < 2; ++i) {
      if (xs[i] < 0 || ys[j] < 0) continue;  // clipped texels are transparent black
      float w = (i ? tx : 1 - tx) * (j ? ty : 1 - ty);
      Rgba t = texel(xs[i], ys[j]);
      out.rgb += t.rgb * w;
      out.a += t.a * w;
    }
  return out;
}

}  // namespace vxpg
