#include "image_io.h"

#include "parallel.h"

#include <atomic>
#include <fstream>
#include <iterator>
#include <thread>

#define STBI_ONLY_PNG
#define STBI_ONLY_BMP
#define STBI_ONLY_TGA
#define STBI_NO_STDIO
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#include <stb_image.h>

namespace vxpg {
namespace {

DecodedImage decode_one(const ImageSource& src) {
  DecodedImage out;
  std::vector<uint8_t> file;
  const std::vector<uint8_t>* bytes = &src.data;
  if (bytes->empty()) {
    std::ifstream f(src.path, std::ios::binary);
    if (!f) {
      out.error = "cannot open '" + src.path + "'";
      return out;
    }
    file.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
    bytes = &file;
  }
  if (bytes->size() > size_t(INT32_MAX)) {
    out.error = "file too large";
    return out;
  }
  const auto* p = bytes->data();
  const int n = int(bytes->size());
  // 16-bit images become float images in Blender (with its colour handling): not ours to decode.
  if (stbi_is_16_bit_from_memory(p, n)) {
    out.error = "16-bit image";
    return out;
  }
  int w = 0, h = 0, comp = 0;
  // Freed on every path, also when an allocation below throws.
  std::unique_ptr<stbi_uc, void (*)(void*)> decoded(stbi_load_from_memory(p, n, &w, &h, &comp, 4), stbi_image_free);
  stbi_uc* px = decoded.get();
  if (!px) {
    out.error = stbi_failure_reason() ? stbi_failure_reason() : "decode failed";
    return out;
  }
  auto img = std::make_unique<ImageTexture>();
  img->width = w;
  img->height = h;
  img->u8.resize(size_t(w) * h * 4);
  // Files store the top row first; Blender's pixels (and our lookups) start at the bottom.
  const size_t row = size_t(w) * 4;
  for (int y = 0; y < h; ++y) std::copy(px + size_t(h - 1 - y) * row, px + size_t(h - y) * row, img->u8.data() + size_t(y) * row);
  decoded.reset();
  if (src.opaque)
    for (size_t i = 3; i < img->u8.size(); i += 4) img->u8[i] = 255;
  std::copy(src.lut, src.lut + 256, img->lut);
  img->srgb_encoded = src.srgb_encoded;
  out.image = std::move(img);
  return out;
}

}  // namespace

std::vector<DecodedImage> decode_images(const std::vector<ImageSource>& sources, int threads) {
  std::vector<DecodedImage> out(sources.size());
  int t = threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency()));
  t = std::max(1, std::min<int>(t, int(sources.size())));
  // One image that cannot be decoded (even for lack of memory) is that image's error: the
  // add-on falls back to Blender's loader for it; the other images are unaffected.
  parallel_for(t, sources.size(), [&](size_t i) {
    try {
      out[i] = decode_one(sources[i]);
    } catch (const std::bad_alloc&) {
      out[i] = DecodedImage{nullptr, "out of memory while decoding"};
    } catch (const std::exception& e) {
      out[i] = DecodedImage{nullptr, e.what()};
    }
  });
  return out;
}

}  // namespace vxpg
