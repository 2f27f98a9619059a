#include "image_io.h"
#include "memory.h"

#include "parallel.h"

#include <cstdio>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <mutex>
#include <thread>

namespace vxpg {
namespace {

// ---- stb_image's allocator: capped per decode, zero-filled, counted ------------------------------
// The cap is what the file's header implies (set by decode_one); a file whose data needs more is
// malformed and fails with stb's "outofmem" instead of taking the machine's memory.
struct Allowance {
  size_t used = 0, cap = SIZE_MAX;
  bool out_of_memory = false;  // an allocation within the cap failed: the machine's memory, not the file
};
thread_local Allowance* t_allowance = nullptr;
std::atomic<size_t> g_live{0}, g_peak{0};
constexpr size_t kHeader = 16;  // the block's size, keeping malloc's 16-byte alignment

void count(size_t add, size_t sub) {
  size_t now = g_live.fetch_add(add) + add;
  g_live.fetch_sub(sub);
  size_t peak = g_peak.load();
  while (now > peak && !g_peak.compare_exchange_weak(peak, now)) {}
}

bool allowed(size_t more) {
  const Allowance* a = t_allowance;
  return !a || (more <= a->cap && a->used <= a->cap - more);
}

void* stb_malloc(size_t n) {
  if (!allowed(n) || n > SIZE_MAX - kHeader) return nullptr;
  auto* p = static_cast<char*>(std::calloc(1, n + kHeader));  // zeroed: truncated data reads as 0
  if (!p) {
    if (t_allowance) t_allowance->out_of_memory = true;
    return nullptr;
  }
  std::memcpy(p, &n, sizeof n);
  if (t_allowance) t_allowance->used += n;
  count(n, 0);
  return p + kHeader;
}

void stb_free(void* q) {
  if (!q) return;
  char* p = static_cast<char*>(q) - kHeader;
  size_t n;
  std::memcpy(&n, p, sizeof n);
  if (t_allowance) t_allowance->used -= std::min(n, t_allowance->used);
  count(0, n);
  std::free(p);
}

void* stb_realloc(void* q, size_t n) {
  if (!q) return stb_malloc(n);
  char* p = static_cast<char*>(q) - kHeader;
  size_t old;
  std::memcpy(&old, p, sizeof old);
  if ((n > old && !allowed(n - old)) || n > SIZE_MAX - kHeader) return nullptr;
  auto* r = static_cast<char*>(std::realloc(p, n + kHeader));
  if (!r) {  // the old block stays valid: stb frees it
    if (t_allowance) t_allowance->out_of_memory = true;
    return nullptr;
  }
  if (n > old) std::memset(r + kHeader + old, 0, n - old);
  std::memcpy(r, &n, sizeof n);
  if (t_allowance) t_allowance->used = t_allowance->used - std::min(old, t_allowance->used) + n;
  count(n, old);
  return r + kHeader;
}

}  // namespace
}  // namespace vxpg

#define STBI_MALLOC(sz) vxpg::stb_malloc(sz)
#define STBI_REALLOC(p, sz) vxpg::stb_realloc(p, sz)
#define STBI_FREE(p) vxpg::stb_free(p)
#define STBI_ONLY_PNG
#define STBI_ONLY_BMP
#define STBI_ONLY_TGA
#define STBI_NO_STDIO
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#include <stb_image.h>

namespace vxpg {
namespace {

constexpr size_t kHeaderRead = 1 << 20;  // enough for any PNG IHDR / BMP / TGA header
constexpr size_t MiB = size_t(1) << 20;

std::string mib(size_t bytes) { return std::to_string((bytes + MiB / 2) / MiB) + " MiB"; }

// What one source's header says (phase 1), and whether it is decoded (phase 2).
struct Plan {
  std::vector<uint8_t> head;  // the first bytes of a file (packed images use their data)
  size_t file_bytes = 0;
  int w = 0, h = 0;
  bool accept = false;
};

void fail(DecodedImage& out, std::string why, bool refused = false) {
  out.error = std::move(why);
  out.refused = refused;
}

const std::vector<uint8_t>& bytes_of(const ImageSource& src, const Plan& plan) {
  return src.data.empty() ? plan.head : src.data;
}

uint32_t le(const std::vector<uint8_t>& b, size_t at, int bytes) {
  uint32_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | (at + i < b.size() ? b[at + i] : 0);
  return v;
}

// The bytes an uncompressed BMP or TGA must have for its declared size (0 = not such a file).
// stb_image reads past the end of a truncated file as zeros and reports success: such a file is
// corrupt, and Blender's loader (which says so) gets it instead.
size_t declared_file_bytes(const std::vector<uint8_t>& b, int w, int h) {
  const size_t px = size_t(w) * size_t(h);
  if (b.size() >= 34 && b[0] == 'B' && b[1] == 'M' && le(b, 14, 4) >= 40) {
    const uint32_t bits = le(b, 28, 2), compression = le(b, 30, 4);
    if (compression != 0 && compression != 3) return 0;  // RLE: no fixed size
    const size_t stride = (size_t(w) * bits + 31) / 32 * 4;
    return size_t(le(b, 10, 4)) + stride * size_t(h);
  }
  if (b.size() >= 18 && (b[2] == 1 || b[2] == 2 || b[2] == 3)) {  // TGA, uncompressed types
    const size_t map = b[1] ? size_t(le(b, 5, 2)) * ((b[7] + 7) / 8) : 0;
    return 18 + size_t(b[0]) + map + px * ((b[16] + 7) / 8);
  }
  return 0;
}

// False (with the error) when an uncompressed BMP/TGA of `bytes` bytes, starting with `head`, is
// shorter than its header says.
bool check_complete(const std::vector<uint8_t>& head, size_t bytes, const Plan& plan, DecodedImage& out) {
  const size_t need = declared_file_bytes(head, plan.w, plan.h);
  if (need <= bytes) return true;
  fail(out, "truncated file (" + std::to_string(bytes) + " of " + std::to_string(need) + " bytes)");
  return false;
}

// Phase 1: read the header (never the whole file) and ask stb what it declares.
void inspect(const ImageSource& src, Plan& plan, DecodedImage& out) {
  if (src.data.empty()) {
    std::ifstream f(src.path, std::ios::binary | std::ios::ate);
    if (!f) return fail(out, "cannot open '" + src.path + "'");
    plan.file_bytes = size_t(f.tellg());
    f.seekg(0);
    plan.head.resize(std::min(plan.file_bytes, kHeaderRead));
    if (!f.read(reinterpret_cast<char*>(plan.head.data()), std::streamsize(plan.head.size())))
      return fail(out, "cannot read '" + src.path + "'");
  } else {
    plan.file_bytes = src.data.size();
  }
  if (plan.file_bytes > size_t(INT32_MAX)) return fail(out, "file over 2 GiB");
  const auto& b = bytes_of(src, plan);
  int comp = 0;
  if (!stbi_info_from_memory(b.data(), int(b.size()), &plan.w, &plan.h, &comp))
    return fail(out, std::string("not a readable PNG, BMP or TGA (") +
                         (stbi_failure_reason() ? stbi_failure_reason() : "unknown") + ")");
  // 16-bit images become float images in Blender (with its colour handling): not ours to decode.
  if (stbi_is_16_bit_from_memory(b.data(), int(b.size()))) return fail(out, "16-bit image");
  if (plan.w <= 0 || plan.h <= 0) return fail(out, "empty image");
  check_complete(b, plan.file_bytes, plan, out);
}

// Bytes stb may allocate for a w x h image read from a file of n bytes: the compressed data
// (gathered, grown by doubling), the inflated scanlines, the decoded and the RGBA-converted image.
size_t stb_allowance(const Plan& p) { return 2 * p.file_bytes + size_t(p.w) * p.h * 12 + 2 * size_t(p.h) + MiB; }
size_t reservation(const Plan& p) { return p.file_bytes + stb_allowance(p) + size_t(p.w) * p.h * 4; }

// Polled rather than a condition variable: std::condition_variable::wait is a GCC 12 symbol
// (GLIBCXX_3.4.30) that would lift the wheel above manylinux_2_34; a decode waits rarely and
// takes milliseconds or more.
class MemoryBudget {
 public:
  explicit MemoryBudget(size_t cap) : cap_(cap) {}
  void acquire(size_t n) {  // one decode always runs, however large: it was accepted
    for (;;) {
      {
        std::lock_guard<std::mutex> lock(m_);
        if (used_ == 0 || (n <= cap_ && used_ <= cap_ - n)) {
          used_ += n;
          return;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  void release(size_t n) {
    std::lock_guard<std::mutex> lock(m_);
    used_ -= n;
  }

 private:
  std::mutex m_;
  size_t cap_, used_ = 0;
};

// Phase 3: the whole file, decoded under the allowance its header implies.
void decode(const ImageSource& src, Plan& plan, DecodedImage& out) {
  std::vector<uint8_t> file;
  if (src.data.empty()) {
    std::ifstream f(src.path, std::ios::binary);
    if (!f) return fail(out, "cannot open '" + src.path + "'");
    file.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
    plan.file_bytes = std::max(plan.file_bytes, file.size());
  }
  plan.head.clear();
  plan.head.shrink_to_fit();
  const auto& b = src.data.empty() ? file : src.data;
  if (b.size() > size_t(INT32_MAX)) return fail(out, "file over 2 GiB");
  if (!check_complete(b, b.size(), plan, out)) return;  // again: the file may have changed since
  Allowance allowance{0, stb_allowance(plan)};
  struct Scope {  // the allowance covers the decode and the free of its result
    explicit Scope(Allowance* a) { t_allowance = a; }
    ~Scope() { t_allowance = nullptr; }
  } scope(&allowance);
  int w = 0, h = 0, comp = 0;
  std::unique_ptr<stbi_uc, void (*)(void*)> decoded(stbi_load_from_memory(b.data(), int(b.size()), &w, &h, &comp, 4),
                                                    stbi_image_free);
  stbi_uc* px = decoded.get();
  if (!px) {
    const char* why = stbi_failure_reason();
    if (why && std::strcmp(why, "outofmem") == 0 && allowance.out_of_memory)
      return fail(out, "out of memory while decoding (" + mib(stb_allowance(plan)) + " needed)");
    if (why && std::strcmp(why, "outofmem") == 0)
      return fail(out, "its data needs more memory than its " + std::to_string(plan.w) + "x" + std::to_string(plan.h) +
                           " size allows (corrupt or hostile file)");
    return fail(out, std::string("corrupt file (") + (why ? why : "decode failed") + ")");
  }
  if (w != plan.w || h != plan.h) return fail(out, "header and data disagree on the size");
  auto img = std::make_unique<ImageTexture>();
  img->width = w;
  img->height = h;
  img->u8.resize(size_t(w) * h * 4);
  // Files store the top row first; Blender's pixels (and our lookups) start at the bottom.
  const size_t row = size_t(w) * 4;
  for (int y = 0; y < h; ++y)
    std::copy(px + size_t(h - 1 - y) * row, px + size_t(h - y) * row, img->u8.data() + size_t(y) * row);
  decoded.reset();
  if (src.opaque)
    for (size_t i = 3; i < img->u8.size(); i += 4) img->u8[i] = 255;
  std::copy(src.lut, src.lut + 256, img->lut);
  img->srgb_encoded = src.srgb_encoded;
  out.image = std::move(img);
}

}  // namespace

size_t last_decode_peak_bytes() { return g_peak.load(); }

std::vector<DecodedImage> decode_images(const std::vector<ImageSource>& sources, int threads,
                                        const DecodeLimits& limits) {
  const size_t n = sources.size();
  std::vector<DecodedImage> out(n);
  std::vector<Plan> plans(n);
  int t = threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency()));
  t = std::max(1, std::min<int>(t, int(n)));
  g_peak.store(g_live.load());
  // One image that cannot be decoded (even for lack of memory) is that image's error: the
  // add-on falls back to Blender's loader for it; the other images are unaffected.
  auto guarded = [&](auto&& step) {
    return [&, step](size_t i) {
      try {
        step(sources[i], plans[i], out[i]);
      } catch (const std::bad_alloc&) {
        fail(out[i], "out of memory while decoding");
      } catch (const std::exception& e) { fail(out[i], e.what()); }
    };
  };
  parallel_for(t, n, guarded(&inspect));
  // Accepted in source order, so that the same scene always keeps the same images.
  size_t total = 0;
  for (size_t i = 0; i < n; ++i) {
    Plan& p = plans[i];
    if (!out[i].error.empty()) continue;
    const size_t texels = size_t(p.w) * p.h * 4;
    if (p.w > limits.max_side || p.h > limits.max_side)
      fail(out[i],
           std::to_string(p.w) + "x" + std::to_string(p.h) + " is over the largest supported size (" +
               std::to_string(limits.max_side) + " pixels a side)",
           true);
    else if (texels > limits.texel_bytes || total > limits.texel_bytes - texels)
      fail(out[i],
           "its " + mib(texels) + " of texels would exceed the texture memory limit (" + mib(limits.texel_bytes) +
               ", " + mib(total) + " already used)",
           true);
    else total += texels, p.accept = true;
  }
  MemoryBudget budget(limits.in_flight_bytes == SIZE_MAX ? available_memory() / 4 : limits.in_flight_bytes);
  parallel_for(t, n, guarded([&](const ImageSource& src, Plan& p, DecodedImage& o) {
                 if (!p.accept) return;
                 const size_t need = reservation(p);
                 budget.acquire(need);
                 struct Release {
                   MemoryBudget& b;
                   size_t n;
                   ~Release() { b.release(n); }
                 } release{budget, need};
                 decode(src, p, o);
               }));
  return out;
}

}  // namespace vxpg
