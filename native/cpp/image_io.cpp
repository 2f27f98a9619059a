#include "image_io.h"

#include <atomic>
#include <cstdlib>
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

inline uint8_t paeth(int a, int b, int c) {
  int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return uint8_t(pa <= pb && pa <= pc ? a : (pb <= pc ? b : c));
}

// PNG scanline filters (spec section 9) on inflated data, expanded to RGBA, bottom row first.
DecodedImage unfilter_png(const ImageSource& src) {
  DecodedImage out;
  const int w = src.raw_width, h = src.raw_height, ch = src.raw_channels;
  const size_t stride = size_t(w) * ch;
  if (src.data.size() != size_t(h) * (stride + 1)) {
    out.error = "truncated PNG data";
    return out;
  }
  std::vector<uint8_t> prev(stride, 0), cur(stride);
  auto img = std::make_unique<ImageTexture>();
  img->width = w;
  img->height = h;
  img->u8.resize(size_t(w) * h * 4);
  for (int y = 0; y < h; ++y) {
    const uint8_t* line = src.data.data() + size_t(y) * (stride + 1);
    const uint8_t f = line[0];
    const uint8_t* in = line + 1;
    for (size_t i = 0; i < stride; ++i) {
      int a = i >= size_t(ch) ? cur[i - ch] : 0, b = prev[i], c = i >= size_t(ch) ? prev[i - ch] : 0;
      int x = in[i];
      switch (f) {
        case 0: break;
        case 1: x += a; break;
        case 2: x += b; break;
        case 3: x += (a + b) >> 1; break;
        case 4: x += paeth(a, b, c); break;
        default: out.error = "invalid PNG filter"; return out;
      }
      cur[i] = uint8_t(x);
    }
    uint8_t* dst = img->u8.data() + size_t(h - 1 - y) * size_t(w) * 4;
    for (int x = 0; x < w; ++x) {
      const uint8_t* p = &cur[size_t(x) * ch];
      uint8_t* q = dst + 4 * size_t(x);
      if (ch == 4) { q[0] = p[0]; q[1] = p[1]; q[2] = p[2]; q[3] = p[3]; }
      else if (ch == 3) { q[0] = p[0]; q[1] = p[1]; q[2] = p[2]; q[3] = 255; }
      else if (ch == 2) { q[0] = q[1] = q[2] = p[0]; q[3] = p[1]; }
      else { q[0] = q[1] = q[2] = p[0]; q[3] = 255; }
    }
    std::swap(prev, cur);
  }
  out.image = std::move(img);
  return out;
}

DecodedImage decode_one(const ImageSource& src) {
  if (src.raw_channels > 0) {
    DecodedImage out = unfilter_png(src);
    if (out.image) {
      if (src.opaque)
        for (size_t i = 3; i < out.image->u8.size(); i += 4) out.image->u8[i] = 255;
      std::copy(src.lut, src.lut + 256, out.image->lut);
    }
    return out;
  }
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
