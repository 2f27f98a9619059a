// What the binding hands the core from an exported .blend: a mesh (any vertices and indices),
// a material with a shader graph (any ops, modes, inputs and constants; also graphs and
// references the core must refuse), an image, a light, an instance transform and settings. The
// core must refuse what is invalid with an exception and render the rest, and never read or
// write out of bounds or run into undefined behaviour.
#include "../cpp/renderer.h"
#include "../cpp/scene.h"
#include "fuzz_input.h"

#include <cmath>
#include <memory>
#include <stdexcept>

using namespace vxpg;
using vxpg::fuzz::Input;

namespace {

Mesh make_mesh(Input& in) {
  Mesh m;
  const int nv = in.below(26), nt = 1 + in.below(24);  // no vertices at all, too
  for (int i = 0; i < 3 * nv; ++i) m.P.push_back(in.flag() ? in.value() : in.unit() * 2 - 1);
  for (int i = 0; i < 3 * nt; ++i) m.tri.push_back(uint32_t(in.below(nv + 2)));  // some out of range
  if (in.flag())
    for (int i = 0; i < 6 * nt; ++i) m.uv.push_back(in.value());
  if (in.flag())
    for (int i = 0; i < 3 * nv; ++i) m.N.push_back(in.value());
  if (in.flag())
    for (int i = 0; i < nt; ++i) m.slot.push_back(in.below(4) - 1);
  if (in.flag()) {
    std::vector<float> layer, tangent;
    for (int i = 0; i < 6 * nt; ++i) layer.push_back(in.value());
    for (int i = 0; i < 12 * nt; ++i) tangent.push_back(in.value());
    m.uv_layers.push_back({in.below(3), layer});
    m.tangents.push_back({in.below(3), tangent});
  }
  return m;
}

std::shared_ptr<const ShaderGraph> make_graph(Input& in) {
  auto g = std::make_shared<ShaderGraph>();
  g->luts.push_back(std::vector<float>(4 * (2 + in.below(8)), 0.5f));
  const int n = in.below(20);
  for (int i = 0; i < n; ++i) {
    GraphNode node;
    node.op = GOp(in.below(int(GOp::Count) + 1));  // Count itself must be refused
    node.mode = in.flag() ? in.below(64) : int(int16_t(in.u16()));
    for (int& k : node.in) k = in.flag() ? in.below(i + 2) - 1 : -1;  // k == i: must be refused
    for (float& p : node.p) p = in.value();
    node.tex = in.below(3) - 1;
    g->nodes.push_back(node);
  }
  return g;
}

Material make_material(Input& in) {
  Material m;
  m.graph = make_graph(in);
  const int refs = int(m.graph->nodes.size()) + 2;
  for (int c = 0, n = 1 + in.below(3); c < n; ++c) {
    Closure cl;
    cl.kind = ClosureKind(in.below(4));
    cl.base = Color(in.value(), in.value(), in.value());
    cl.roughness = in.value(), cl.ior = in.value(), cl.metallic = in.value(), cl.transmission = in.value();
    cl.anisotropic = in.value(), cl.coat_weight = in.value();
    for (int16_t& r : cl.ref) r = int16_t(in.flag() ? in.below(refs) - 1 : -1);
    m.front.closures.push_back(cl);
  }
  m.front.emission = Color(in.value(), 0, 0);
  if (in.flag()) m.front.emission_ref = int16_t(in.below(refs) - 1);
  if (in.flag()) m.front.normal_ref = int16_t(in.below(refs) - 1);
  if (in.flag()) m.front.transparency_ref = int16_t(in.below(refs) - 1);
  m.back = m.front;
  return m;
}

Camera make_camera() {
  Camera c;
  c.width = c.height = 8;
  c.cam_to_world.m[3] = 0, c.cam_to_world.m[7] = 0, c.cam_to_world.m[11] = 5;  // at +5 Z looking down -Z
  const float n = 0.1f, f = 100.0f;  // inverse of a 90-degree perspective projection
  const float inv[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, -1, 0, 0, (n - f) / (2 * f * n), (f + n) / (2 * f * n)};
  std::copy(inv, inv + 16, c.inv_proj);
  return c;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Input in(data, size);
  auto scene = std::make_shared<Scene>();
  try {
    auto img = std::make_unique<ImageTexture>();
    img->width = img->height = 2;
    img->u8.assign(16, 200);
    for (int i = 0; i < 256; ++i) img->lut[i] = i / 255.0f;
    scene->add_image(std::move(img));
    int mesh = scene->add_mesh(make_mesh(in));
    int mat = 0;
    try {
      mat = scene->add_material(make_material(in));
    } catch (const std::invalid_argument&) {
      mat = scene->add_material(Material{});  // refused: the add-on's grey fallback
    }
    float xf[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    if (in.flag())
      for (float& v : xf) v = in.value();
    try {
      scene->add_instance(mesh, xf, {mat, in.below(mat + 3) - 1}, 0);
    } catch (const std::runtime_error&) {  // a non-finite transform: the object is skipped
    }
    Light l;
    l.type = LightType(in.below(5));
    l.L = Color(in.value(), in.value(), in.value());
    l.pos = Vec3(in.value(), in.value(), in.value());
    l.axis_u = Vec3(in.value(), 0, 0), l.axis_v = Vec3(0, in.value(), 0);
    l.radius = in.value(), l.spot_cos = in.value(), l.cos_spread = in.value();
    scene->add_light(l);
    scene->set_world(Color(in.unit(), in.unit(), in.unit()));
    scene->set_camera(make_camera());
    scene->commit();
    RenderSettings s;
    s.max_bounces = in.below(6);
    s.guide.enabled = in.flag();
    s.guide.resolution = 8 + in.below(16);
    Camera cam = make_camera();
    Renderer r(scene, s, 1, &cam, nullptr, nullptr);
    // (The film may still overflow to inf: finite samples near FLT_MAX sum past it, as in Cycles.)
    r.render(1 + in.below(2), 0, 1, nullptr);
  } catch (const std::exception&) {
    // refused input: fine, as long as nothing crashed
  }
  return 0;
}
