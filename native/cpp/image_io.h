// Parallel decoding of 8-bit lossless image files (PNG, BMP, TGA) straight into native textures,
// so that a scene's textures load on all cores instead of one by one through Image.pixels.
// Anything else (16-bit PNGs, JPEG, EXR, ...) is refused and goes through Blender.
//
// Files come from .blend files of unknown origin, so decoding is bounded: every file's header is
// read first (stbi_info) and its texels counted against the scene's texture memory limit, in
// source order (which images are refused does not depend on thread timing); stb_image's own
// allocations during one decode are capped at what that header implies (a PNG that declares 1x1
// but inflates to gigabytes fails), zero-filled (truncated files give the same texels every time),
// and the decodes in flight together stay under a budget.
#pragma once
#include <cstddef>
#include <memory>
#include <string>
#include <vector>
#include "texture.h"

namespace vxpg {

struct ImageSource {
  std::string path;           // a file, or
  std::vector<uint8_t> data;  // the file's bytes (packed images)
  float lut[256];             // byte -> value interpolated for the colour channels
  bool srgb_encoded = false;  // lut = k/255 sRGB codes, decoded after interpolation (texture.h)
  bool opaque = false;        // Blender alpha mode None: alpha = 1
};

struct DecodeLimits {
  size_t texel_bytes = SIZE_MAX;      // all images accepted by one call together (8-bit RGBA texels)
  size_t in_flight_bytes = SIZE_MAX;  // memory of the decodes running at the same time
  int max_side = 1 << 16;             // width or height
};

struct DecodedImage {
  std::unique_ptr<ImageTexture> image;  // null on failure
  std::string error;
  bool refused = false;  // over a limit: do not retry through Blender's loader (it would allocate it)
};

std::vector<DecodedImage> decode_images(const std::vector<ImageSource>& sources, int threads,
                                        const DecodeLimits& limits = {});

// Test hook and statistics: the most bytes stb_image held at once in the last decode_images call
// (summed over threads).
size_t last_decode_peak_bytes();

}  // namespace vxpg
