// Equirectangular environment map (Blender's Environment Texture, Equirectangular projection)
// with importance sampling for the world light.
//
// Convention (Cycles' direction_to_equirectangular, range (-2pi, pi, -pi, pi)):
//   u = (atan2(d.y, d.x) - pi) / (-2 pi),   v = (acos(d.z / |d|) - pi) / (-pi)
// so v = 1 at +Z (the top row of the image), u = 0.5 looks along +X, u = 0.25 along +Y.
// Texels are linear float RGB, or sRGB codes (srgb_encoded: sRGB images, which Cycles
// interpolates in their stored codes and decodes after the lookup), rows bottom-up like
// Blender's Image.pixels (row 0 is v in [0, 1/h), around -Z). Lookups wrap in u (the map is periodic in longitude) and
// clamp in v. A world->map rotation (Blender's Mapping node) is applied to the direction before lookup.
//
// Sampling: a piecewise-constant 2D distribution over texels (marginal over rows, conditional
// over columns) with weights luminance * sin(theta at the row centre). For Linear interpolation
// the luminance is that of the bilinear reconstruction averaged over the texel's cell (a
// [1/8, 3/4, 1/8] tensor filter), so every direction the lookup makes non-zero has a non-zero
// pdf. pdf in solid angle = pdf_uv / (2 pi^2 sin theta).
#pragma once
#include <vector>
#include "math.h"
#include "sampling.h"

namespace vxpg {

class EnvMap {
 public:
  enum class Interp { Linear, Closest };

  // pixels: height rows of width texels with `channels` floats each (3 or 4; alpha ignored),
  // rows bottom-up. Non-finite and negative values are clamped to 0. world_to_map: row-major
  // 3x3 orthogonal matrix. srgb_encoded: the texels are sRGB codes, decoded after interpolating.
  EnvMap(const float* pixels, int width, int height, int channels, const float world_to_map[9], Interp interp,
         bool srgb_encoded = false);

  // Texture lookup in world direction d (any length > 0).
  Color eval(const Vec3& d) const;
  // Direction (world space, unit) by importance, with its solid-angle pdf (the value pdf()
  // returns for it). False if the map is black or the sample lands where the pdf is 0.
  bool sample(Vec2 u, Vec3* wi, float* pdf) const;
  float pdf(const Vec3& d) const;

  // Average radiance of the map over the sphere: texels weighted by sin(theta) at their row
  // centre (their solid angle, up to the discretisation). Used for light selection.
  Color average() const { return average_; }
  bool black() const { return !(total_ > 0); }
  int width() const { return w_; }
  int height() const { return h_; }
  Interp interpolation() const { return interp_; }

  // Map-space unit direction <-> (u, v) in [0, 1]^2.
  static Vec2 direction_to_uv(const Vec3& m);
  static Vec3 uv_to_direction(float u, float v);

 private:
  Vec3 to_map(const Vec3& d) const;
  Vec3 to_world(const Vec3& m) const;
  Color texel(int x, int y) const;     // x wrapped, y clamped; stored values
  Color decode(const Color& c) const;  // stored (interpolated) value -> linear
  // Index of the piecewise-constant bin that contains u of a cdf with n bins (cdf has n + 1
  // entries, cdf[0] = 0, cdf[n] = 1); never a zero-width bin.
  static int find_bin(const float* cdf, int n, float u);

  int w_ = 0, h_ = 0;
  Interp interp_ = Interp::Linear;
  bool srgb_encoded_ = false;
  float R_[9];                             // world -> map, row-major
  std::vector<float> rgb_;                 // 3 floats per texel
  std::vector<float> func_;                // sampling weight per texel (luminance * sin theta)
  std::vector<float> col_cdf_;             // per row: w + 1 entries, the conditional cdf over columns
  std::vector<float> row_func_, row_cdf_;  // per row: sum of its weights; marginal cdf (h + 1)
  double total_ = 0;                       // sum of all weights
  Color average_{0};
};

}  // namespace vxpg
