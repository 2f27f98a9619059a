// Reads a fuzzer's bytes as the values the harnesses need; past the end every read is zero, so
// any input (also an empty one) is a complete case. Floats come from a table of the values that
// break geometry code (0, ±1e20, NaN, ±inf, denormals, FLT_MAX) half of the time.
#pragma once
#include <cfloat>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>

namespace vxpg::fuzz {

class Input {
 public:
  Input(const uint8_t* data, size_t size) : p_(data), n_(size) {}
  uint8_t u8() { return i_ < n_ ? p_[i_++] : 0; }
  uint16_t u16() { return uint16_t(u8() | (u8() << 8)); }
  bool flag() { return u8() & 1; }
  int below(int n) { return n > 0 ? int(u16() % unsigned(n)) : 0; }
  float value() {
    static const float special[] = {0.0f,
                                    1.0f,
                                    -1.0f,
                                    0.5f,
                                    2.0f,
                                    1e20f,
                                    -1e20f,
                                    1e-30f,
                                    FLT_MAX,
                                    -FLT_MAX,
                                    std::numeric_limits<float>::quiet_NaN(),
                                    INFINITY,
                                    -INFINITY,
                                    1e-40f,
                                    3.0f,
                                    100.0f};
    uint8_t k = u8();
    if (k < 128) return special[k % 16];
    uint32_t bits = uint32_t(u8()) | uint32_t(u8()) << 8 | uint32_t(u8()) << 16 | uint32_t(u8()) << 24;
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return f;
  }
  float unit() { return float(u16()) / 65535.0f; }  // [0, 1]
  size_t left() const { return n_ - i_; }
  const uint8_t* rest() const { return p_ + i_; }

 private:
  const uint8_t* p_;
  size_t n_, i_ = 0;
};

}  // namespace vxpg::fuzz
