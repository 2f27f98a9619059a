// Parallel decoding of 8-bit lossless image files (PNG, BMP, TGA) straight into native textures,
// so that a scene's textures load on all cores instead of one by one through Image.pixels.
// Anything else (16-bit PNGs, JPEG, EXR, ...) is refused and goes through Blender.
#pragma once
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

struct DecodedImage {
  std::unique_ptr<ImageTexture> image;  // null on failure
  std::string error;
};

std::vector<DecodedImage> decode_images(const std::vector<ImageSource>& sources, int threads);

}  // namespace vxpg
