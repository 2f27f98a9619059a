// Image decoding of untrusted files (packed images of a .blend): any bytes must decode or fail
// with an error, within the memory limits, with a texel buffer of the declared size.
#include "../cpp/image_io.h"

#include <cstddef>
#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vxpg;
  std::vector<ImageSource> src(1);
  src[0].data.assign(data, data + size);
  for (int i = 0; i < 256; ++i) src[0].lut[i] = i / 255.0f;
  DecodeLimits limits;
  limits.texel_bytes = size_t(4) << 20;  // 1M texels: big enough for every decoder path, fast to fuzz
  limits.in_flight_bytes = size_t(256) << 20;
  std::vector<DecodedImage> out = decode_images(src, 1, limits);
  if (out[0].image) {  // read every texel: a short buffer shows up under ASan
    const ImageTexture& im = *out[0].image;
    if (im.u8.size() != size_t(im.width) * im.height * 4) __builtin_trap();
    unsigned sum = 0;
    for (uint8_t b : im.u8) sum += b;
    volatile unsigned sink = sum;
    (void)sink;
  } else if (out[0].error.empty()) {
    __builtin_trap();  // a failure must say why
  }
  return 0;
}
