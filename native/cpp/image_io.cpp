#include "image_io.h"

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
  stbi_uc* px = stbi_load_from_memory(p, n, &w, &h, &comp, 4);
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
  stbi_image_free(px);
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
  std::atomic<size_t> next{0};
  std::vector<std::thread> pool;
  for (int k = 0; k < t; ++k)
    pool.emplace_back([&] {
      for (size_t i; (i = next.fetch_add(1)) < sources.size();) out[i] = decode_one(sources[i]);
    });
  for (auto& th : pool) th.join();
  return out;
}

}  // namespace vxpg
