// The native core under ASan/UBSan (make sanitize): small scenes that reach every part of it the
// Python tests reach through the binding — meshes with textures and stacked Bumps, guiding (both
// estimators), many emissive triangles with the light tree, the viewport renderer, cancelled
// BVH builds, worker exceptions. Exits non-zero on the first failed check; the sanitizers abort
// on any memory error or undefined behaviour.
#include "../cpp/cancel.h"
#include "../cpp/interactive.h"
#include "../cpp/parallel.h"
#include "../cpp/renderer.h"
#include "../cpp/scene.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <thread>

using namespace vxpg;

namespace {

int failures = 0;
void check(bool ok, const char* what) {
  std::printf("%s %s\n", ok ? "ok  " : "FAIL", what);
  failures += !ok;
}

// A w x w grid of quads in z = 0 with UVs, tangents and a little relief.
Mesh grid(int w, float z0) {
  Mesh m;
  for (int j = 0; j <= w; ++j)
    for (int i = 0; i <= w; ++i) {
      float x = 2.0f * i / w - 1, y = 2.0f * j / w - 1;
      m.P.insert(m.P.end(), {x, y, z0 + 0.05f * std::sin(7 * x) * std::cos(5 * y)});
    }
  std::vector<float> uv, tan;
  for (int j = 0; j < w; ++j)
    for (int i = 0; i < w; ++i) {
      uint32_t a = j * (w + 1) + i, b = a + 1, c = a + w + 1, d = c + 1;
      for (auto t : {std::array<uint32_t, 3>{a, b, d}, std::array<uint32_t, 3>{a, d, c}}) {
        m.tri.insert(m.tri.end(), t.begin(), t.end());
        for (uint32_t v : t) {
          uv.insert(uv.end(), {float(v % (w + 1)) / w, float(v / (w + 1)) / w});
          tan.insert(tan.end(), {1, 0, 0, 1});
        }
      }
    }
  m.uv = uv;
  m.uv_layers.push_back({0, uv});
  m.tangents.push_back({0, tan});
  return m;
}

// Image -> Noise -> 3 stacked Bumps -> Principled base colour and normal.
Material textured() {
  auto g = std::make_shared<ShaderGraph>();
  auto node = [&](GOp op, std::initializer_list<int> in, int mode = 0) {
    GraphNode n;
    n.op = op, n.mode = mode;
    int k = 0;
    for (int i : in) n.in[k++] = i;
    g->nodes.push_back(n);
    return int(g->nodes.size()) - 1;
  };
  int uv = node(GOp::UV, {});
  int img = node(GOp::Image, {uv});
  g->nodes[img].tex = 0;
  int pos = node(GOp::Position, {});
  int noise = node(GOp::NoiseTex, {pos}, 3);
  int strength = node(GOp::Const, {}), distance = node(GOp::Const, {});
  g->nodes[strength].p[0] = 0.5f, g->nodes[distance].p[0] = 0.1f;
  int bump = -1;
  for (int k = 0; k < 3; ++k) bump = node(GOp::Bump, {noise, strength, distance, bump});
  Material m;
  Closure c;
  c.kind = ClosureKind::Principled;
  c.ref[kParamBase] = int16_t(img);
  m.front.closures.push_back(c);
  m.front.normal_ref = int16_t(bump);
  m.back = m.front;
  m.graph = g;
  return m;
}

Camera camera(int w) {
  Camera c;
  c.width = c.height = w;
  c.cam_to_world.m[11] = 3;
  const float n = 0.1f, f = 100.0f;
  const float inv[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, -1, 0, 0, (n - f) / (2 * f * n), (f + n) / (2 * f * n)};
  std::copy(inv, inv + 16, c.inv_proj);
  return c;
}

std::shared_ptr<Scene> scene(int emitters) {
  auto s = std::make_shared<Scene>();
  auto img = std::make_unique<ImageTexture>();
  img->width = img->height = 4;
  for (int i = 0; i < 64; ++i) img->u8.push_back(uint8_t(37 * i));
  for (int i = 0; i < 256; ++i) img->lut[i] = i / 255.0f;
  s->add_image(std::move(img));
  int mat = s->add_material(textured());
  float id[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  s->add_instance(s->add_mesh(grid(24, 0)), id, {mat}, 0);
  Material glow;
  glow.front.emission = Color(4, 3, 2);
  glow.back = glow.front;
  int em = s->add_material(std::move(glow));
  for (int k = 0; k < emitters; ++k) {  // small emissive tiles above the grid
    float t[16] = {
        0.05f, 0, 0, -0.9f + 1.8f * (k % 17) / 16, 0, 0.05f, 0, -0.9f + 1.8f * (k / 17 % 17) / 16, 0, 0, 1, 1.5f, 0,
        0,     0, 1};
    s->add_instance(s->add_mesh(grid(1, 0)), t, {em}, 0);
  }
  Light l;
  l.type = LightType::Point, l.L = Color(20), l.pos = Vec3(0.5f, 0.5f, 2);
  s->add_light(l);
  s->set_world(Color(0.1f));
  s->set_camera(camera(16));
  return s;
}

bool finite_film(const Renderer& r) {
  for (float v : r.film().combined)
    if (!std::isfinite(v)) return false;
  return true;
}

void render_checks() {
  for (int estimator = 0; estimator < 3; ++estimator) {
    auto s = scene(estimator == 2 ? 300 : 4);
    s->commit();
    RenderSettings rs;
    rs.max_bounces = 4;
    rs.guide.enabled = estimator < 2;
    rs.guide.resolution = 16;
    rs.guide.estimator = estimator == 0 ? GuideEstimator::Paper : GuideEstimator::Path;
    Renderer r(s, rs, 2, nullptr, nullptr, nullptr);
    r.render(8, 0, 2, nullptr);
    check(r.samples_done() == 8 && finite_film(r), estimator == 2   ? "300 emitters, light tree"
                                                   : estimator == 1 ? "guided render, PATH"
                                                                    : "guided render, paper");
  }
}

void viewport_checks() {
  auto s = scene(4);
  s->commit();
  auto ir = std::make_unique<InteractiveRenderer>(2);
  InteractiveJob job;
  job.scene = s, job.camera = camera(16), job.max_samples = 0, job.aux = true;
  ir->start(job);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  InteractiveFrame f;
  ir->start(job);  // restart while running
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  check(ir->frame(0, &f) && !f.rgba.empty(), "viewport renderer publishes frames");
  ir.reset();  // destroyed while running
  check(true, "viewport renderer destroyed while running");
}

void cancel_checks() {
  float id[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  for (int mid_build = 0; mid_build < 2; ++mid_build) {
    auto s = std::make_shared<Scene>();
    s->add_instance(s->add_mesh(grid(mid_build ? 700 : 50, 0)), id, {0}, 0);
    s->add_instance(s->add_mesh(grid(50, 0.5f)), id, {0}, 0);
    std::atomic<bool> cancel{!mid_build};
    std::thread t([&] {  // Esc 30 ms into the build: Embree's progress/memory monitors see it
      std::this_thread::sleep_for(std::chrono::milliseconds(30));
      cancel = true;
    });
    bool cancelled = false;
    try {
      s->commit(&cancel);
    } catch (const Cancelled&) { cancelled = true; }
    t.join();
    check(cancelled,
          mid_build ? "BVH build cancelled mid-way throws Cancelled" : "cancelled BVH build throws Cancelled");
    s->commit();
    Hit h;
    check(s->intersect(Ray{Vec3(0.1f, 0.1f, 2), Vec3(0, 0, -1), 0, 10}, &h), "the next commit rebuilds (a ray hits)");
  }
}

void thread_checks() {
  bool caught = false;
  try {
    parallel_for(2, 100, [](size_t i) {
      if (i == 57) throw std::runtime_error("worker");
    });
  } catch (const std::runtime_error&) { caught = true; }
  check(caught, "worker exception reaches the caller");
}

}  // namespace

int main() {
  render_checks();
  viewport_checks();
  cancel_checks();
  thread_checks();
  std::printf("%d failure(s)\n", failures);
  return failures ? 1 : 0;
}
