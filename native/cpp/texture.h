// Image textures: 8-bit images stay 8-bit (a 256-entry table decodes them, so a 4K texture costs
// 64 MB, not 256), float images are stored as float. Lookups follow Cycles' CPU kernel: (u, v) in
// [0, 1]^2 with v = 0 at the bottom row; Closest, Linear (bilinear) or Cubic (uniform cubic
// B-spline over 4x4 texels; Blender's Smart is Cubic too); Repeat / Extend / Clip / Mirror.
// Like Cycles, sRGB images (8-bit, and float ones Blender linearised from 16-bit files, which the
// export re-encodes) are interpolated in their sRGB-encoded values and decoded to linear after
// the lookup (`srgb_encoded`); converting texels first and interpolating linear values renders
// blends between texels brighter than Cycles. Cycles' alpha order is: interpolate associated
// colour, unassociate (only if the node's Alpha output is used), then decode — so the shader
// graph calls lookup_raw(), divides, then decode().
#pragma once
#include <cstdint>
#include <vector>
#include "math.h"

namespace vxpg {

enum class TexInterp : uint8_t { Closest = 0, Linear = 1, Cubic = 2 };
enum class TexExtend : uint8_t { Repeat = 0, Extend = 1, Clip = 2, Mirror = 3 };

// sRGB code in [0, 1] (or above, interpolated) -> linear; negative -> 0 (Cycles' color_srgb_to_linear).
float srgb_code_to_linear(float c);
inline Vec3 srgb_code_to_linear(const Vec3& c) {
  return Vec3(srgb_code_to_linear(c.x), srgb_code_to_linear(c.y), srgb_code_to_linear(c.z));
}

struct Rgba {
  Vec3 rgb;
  float a = 1;
};

struct ImageTexture {
  int width = 0, height = 0;
  bool is_float = false;
  std::vector<uint8_t> u8;    // RGBA, rows bottom-up
  std::vector<float> f32;     // RGBA, rows bottom-up
  float lut[256];             // 8-bit colour channel -> value interpolated (alpha is always linear)
  bool srgb_encoded = false;  // texels hold sRGB codes (lut = k/255 for 8-bit); decode() after lookups

  Rgba texel(int x, int y) const {
    size_t i = 4 * (size_t(y) * width + x);
    if (is_float) return {Vec3(f32[i], f32[i + 1], f32[i + 2]), f32[i + 3]};
    return {Vec3(lut[u8[i]], lut[u8[i + 1]], lut[u8[i + 2]]), u8[i + 3] * (1.0f / 255)};
  }
  // Interpolated stored values; associate: weight each texel's colour by its alpha (Cycles
  // stores straight-alpha images associated).
  Rgba lookup_raw(float u, float v, TexInterp interp, TexExtend ext, bool associate = false) const;
  // Stored (interpolated) colour -> scene linear.
  Vec3 decode(const Vec3& c) const { return srgb_encoded ? srgb_code_to_linear(c) : c; }
};

}  // namespace vxpg
