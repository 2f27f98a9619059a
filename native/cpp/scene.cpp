#include "scene.h"

#include "cancel.h"

#include <chrono>
#include <stdexcept>

namespace vxpg {

std::string embree_error_string(RTCError e) {
  switch (e) {
    case RTC_ERROR_NONE: return "none";
    case RTC_ERROR_UNKNOWN: return "unknown";
    case RTC_ERROR_INVALID_ARGUMENT: return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION: return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY: return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU: return "unsupported CPU";
    case RTC_ERROR_CANCELLED: return "cancelled";
    default: return "error " + std::to_string(int(e));
  }
}

Scene::Scene() {
  // No "threads=" config: it would install a process-wide TBB limit inside Blender.
  device_ = rtcNewDevice(nullptr);
  if (!device_)
    throw std::runtime_error("Embree: could not create a device (" + embree_error_string(rtcGetDeviceError(nullptr)) +
                             ")");
  // Embree's own words for an error (the code alone says little), kept for commit's message.
  rtcSetDeviceErrorFunction(
      device_,
      [](void* self, RTCError, const char* str) {
        auto* s = static_cast<Scene*>(self);
        std::lock_guard<std::mutex> lock(s->embree_message_mutex_);
        if (s->embree_message_.empty() && str) s->embree_message_ = str;
      },
      this);
  // Counts BVH memory, and fails Embree's allocations once a build is cancelled (it then
  // unwinds at once instead of finishing the level it is on).
  rtcSetDeviceMemoryMonitorFunction(
      device_,
      [](void* self, ssize_t bytes, bool post) {
        auto* s = static_cast<Scene*>(self);
        const bool refuse = bytes > 0 && s->cancelled();
        if (!refuse || post) s->embree_bytes_ += bytes;  // post: allocated anyway, freed later (and counted then)
        return !refuse;
      },
      this);
}

size_t Scene::memory_bytes() const {
  auto bytes = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  size_t b = size_t(std::max<int64_t>(0, embree_bytes())) + bytes(instances_) + bytes(lights_) + bytes(user_lights_);
  for (const auto& m : meshes_) {
    b += bytes(m->P) + bytes(m->tri) + bytes(m->N) + bytes(m->Nc) + bytes(m->uv) + bytes(m->slot);
    for (const auto& l : m->uv_layers) b += bytes(l.second);
    for (const auto& l : m->tangents) b += bytes(l.second);
  }
  for (const auto& in : instances_) b += bytes(in.Pw) + bytes(in.materials) + bytes(in.motion);
  for (const auto& im : images_) b += bytes(im->u8) + bytes(im->f32);
  return b;
}

RTCScene Scene::new_scene() {
  RTCScene sc = rtcNewScene(device_);
  rtcSetSceneProgressMonitorFunction(
      sc, [](void* self, double) { return !static_cast<Scene*>(self)->cancelled(); }, this);
  return sc;
}

void Scene::abandon_build() {
  if (top_) rtcReleaseScene(top_);
  top_ = nullptr;
  for (auto& m : meshes_)
    if (m->proto) rtcReleaseScene(m->proto), m->proto = nullptr;
  rtcGetDeviceError(device_);  // the cancelled build's error is not the next commit's
  top_dirty_ = lights_dirty_ = true;
  committed_ = false;
  cancel_ = nullptr;
}

Scene::~Scene() {
  if (top_) rtcReleaseScene(top_);
  for (auto& m : meshes_)
    if (m->proto) rtcReleaseScene(m->proto);
  if (device_) rtcReleaseDevice(device_);
}

void Scene::set_dynamic(bool d) {
  if (committed_) throw std::runtime_error("set_dynamic: scene already committed");
  dynamic_ = d;
}

void Scene::check_editable() const {
  if (committed_ && !dynamic_) throw std::runtime_error("scene already committed");
  if (active_renders.load() > 0) throw std::runtime_error("scene is being rendered; stop the render before editing it");
}

void Scene::sanitize(Mesh& m) {
  m.num_verts = m.P.size() / 3;
  m.num_tris = m.tri.size() / 3;
  if (m.num_verts == 0 && m.num_tris > 0) {  // no vertex to point a bad index at: no triangles
    m.bad_tris = m.num_tris;
    m.tri.clear();
    m.num_tris = 0;
  }
  // Sanitise: non-finite vertices are zeroed and every triangle using one (or an index out of
  // range) is made degenerate, which Embree skips; the counts are reported to the user.
  std::vector<uint8_t> bad(m.num_verts, 0);
  for (size_t i = 0; i < m.num_verts; ++i) {
    float* p = &m.P[3 * i];
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
      bad[i] = 1;
      p[0] = p[1] = p[2] = 0;
      ++m.bad_verts;
    }
  }
  for (size_t t = 0; t < m.num_tris; ++t) {
    uint32_t* v = &m.tri[3 * t];
    bool ok = v[0] < m.num_verts && v[1] < m.num_verts && v[2] < m.num_verts;
    if (ok) ok = !bad[v[0]] && !bad[v[1]] && !bad[v[2]];
    if (!ok) {
      v[0] = v[1] = v[2] = 0;
      ++m.bad_tris;
    }
  }
  if (!m.N.empty() && m.N.size() != m.P.size()) m.N.clear();
  if (!m.Nc.empty() && m.Nc.size() != 9 * m.num_tris) m.Nc.clear();
  if (!m.uv.empty() && m.uv.size() != 6 * m.num_tris) m.uv.clear();
  if (!m.slot.empty() && m.slot.size() != m.num_tris) m.slot.clear();
  for (auto& l : m.uv_layers)
    if (l.second.size() != 6 * m.num_tris) l.second.clear();
  for (auto& l : m.tangents)
    if (l.second.size() != 12 * m.num_tris) l.second.clear();
  for (int a = 0; a < 3; ++a)
    if (!std::isfinite(m.texspace_size[a]) || m.texspace_size[a] == 0) m.texspace_size[a] = 1;
  if (!is_finite(m.texspace_loc)) m.texspace_loc = Vec3(0);
  m.P.push_back(0);  // Embree reads vertices with 16-byte loads
}

int Scene::add_mesh(Mesh&& m) {
  check_editable();
  sanitize(m);
  meshes_.push_back(std::make_unique<Mesh>(std::move(m)));
  return int(meshes_.size()) - 1;
}

void Scene::replace_mesh(int id, Mesh&& m) {
  if (!dynamic_) throw std::runtime_error("replace_mesh needs a dynamic scene");
  check_editable();
  if (id < 0 || id >= int(meshes_.size())) throw std::runtime_error("replace_mesh: invalid mesh id");
  sanitize(m);
  Mesh& old = *meshes_[id];
  m.users = old.users;
  if (old.proto) rtcReleaseScene(old.proto);
  old = std::move(m);
  old.proto = nullptr;
  top_dirty_ = lights_dirty_ = true;
}

void Scene::remove_mesh(int id) {
  if (!dynamic_) throw std::runtime_error("remove_mesh needs a dynamic scene");
  check_editable();
  if (id < 0 || id >= int(meshes_.size())) throw std::runtime_error("remove_mesh: invalid mesh id");
  for (const Instance& in : instances_)
    if (in.mesh == id) throw std::runtime_error("remove_mesh: the mesh still has instances");
  Mesh& old = *meshes_[id];
  if (old.proto) rtcReleaseScene(old.proto);
  old = Mesh();  // frees the arrays; the id stays reserved
  old.P.push_back(0);
}

void Scene::clear_instances() {
  if (!dynamic_) throw std::runtime_error("clear_instances needs a dynamic scene");
  check_editable();
  instances_.clear();
  for (auto& m : meshes_) m->users = 0;
  top_dirty_ = lights_dirty_ = true;
}

void Scene::clear_lights() {
  check_editable();
  user_lights_.clear();
  lights_dirty_ = true;
}

void Scene::set_material(int id, Material&& m) {
  check_editable();
  if (id < 0 || id >= int(materials_.size())) throw std::runtime_error("set_material: invalid material id");
  if (m.graph) m.graph->validate(images_.size());
  m.validate_refs();
  m.prepare();
  materials_[id] = std::move(m);
  lights_dirty_ = true;  // emission may have changed
}

namespace {
thread_local float tls_ray_time = 0.5f;
}

void Scene::set_thread_time(float t) { tls_ray_time = t; }
float Scene::thread_time() { return tls_ray_time; }

Xform Instance::at_time(float t, Xform* normal_matrix) const {
  // Piecewise-linear between steps, as Embree interpolates instance transforms.
  int n = int(motion.size());
  float f = clampf(t, 0, 1) * (n - 1);
  int i = std::min(n - 2, int(f));
  float a = f - i;
  Xform r;
  for (int k = 0; k < 12; ++k) r.m[k] = motion[i].m[k] * (1 - a) + motion[i + 1].m[k] * a;
  if (normal_matrix) *normal_matrix = r.normal_matrix();
  return r;
}

int Scene::add_instance(int mesh, const float* m4, std::vector<int32_t> materials, int object_index,
                        const float* motion, int steps) {
  check_editable();
  if (mesh < 0 || mesh >= int(meshes_.size())) throw std::runtime_error("add_instance: invalid mesh id");
  Instance in;
  in.mesh = mesh;
  for (int i = 0; i < 12; ++i) in.xf.m[i] = m4[i];
  for (float v : in.xf.m)
    if (!std::isfinite(v)) throw std::runtime_error("add_instance: non-finite transform");
  in.nxf = in.xf.normal_matrix();
  {
    // Affine inverse: the 3x3 inverse is the transpose of the normal matrix.
    const float* n = in.nxf.m;
    float* r = in.inv.m;
    r[0] = n[0];
    r[1] = n[4];
    r[2] = n[8];
    r[4] = n[1];
    r[5] = n[5];
    r[6] = n[9];
    r[8] = n[2];
    r[9] = n[6];
    r[10] = n[10];
    Vec3 t(in.xf.m[3], in.xf.m[7], in.xf.m[11]);
    Vec3 it = in.inv.vector(t);
    r[3] = -it.x;
    r[7] = -it.y;
    r[11] = -it.z;
  }
  {
    const float* a = in.xf.m;
    float det =
        a[0] * (a[5] * a[10] - a[6] * a[9]) - a[1] * (a[4] * a[10] - a[6] * a[8]) + a[2] * (a[4] * a[9] - a[5] * a[8]);
    in.winding = det < 0 ? -1.0f : 1.0f;  // mirrored objects keep their outside as the front
  }
  in.materials = std::move(materials);
  in.object_index = object_index;
  if (motion && steps >= 2) {
    bool moves = false;
    for (int st = 0; st < steps; ++st) {
      Xform x;
      for (int k = 0; k < 12; ++k) {
        x.m[k] = motion[16 * st + k];
        if (!std::isfinite(x.m[k])) throw std::runtime_error("add_instance: non-finite motion transform");
        moves |= x.m[k] != in.xf.m[k];
      }
      in.motion.push_back(x);
    }
    if (!moves) in.motion.clear();  // static over the shutter: keep the fast path
    has_motion_ |= !in.motion.empty();
  }
  meshes_[mesh]->users++;
  top_dirty_ = lights_dirty_ = true;
  instances_.push_back(std::move(in));
  return int(instances_.size()) - 1;
}

int Scene::add_material(Material&& m) {
  check_editable();
  if (m.graph) m.graph->validate(images_.size());
  m.validate_refs();
  m.prepare();
  materials_.push_back(std::move(m));
  lights_dirty_ = true;
  return int(materials_.size()) - 1;
}

void Scene::replace_image(int id, std::unique_ptr<ImageTexture> img) {
  check_editable();
  if (id < 0 || id >= int(images_.size()) || !img) throw std::runtime_error("replace_image: invalid image");
  images_[id] = std::move(img);
}

int Scene::add_image(std::unique_ptr<ImageTexture> img) {
  check_editable();
  images_.push_back(std::move(img));
  return int(images_.size()) - 1;
}

void Scene::set_world_texture(std::shared_ptr<const EnvMap> env, const Color& strength) {
  check_editable();
  if (!env) throw std::invalid_argument("set_world_texture: no environment map");
  world_env_ = std::move(env);
  world_ = strength;
  lights_dirty_ = true;
}

void Scene::add_light(const Light& l) {
  check_editable();
  user_lights_.push_back(l);
  lights_dirty_ = true;
}

size_t Scene::num_triangles() const {
  size_t n = 0;
  for (const auto& in : instances_) n += meshes_[in.mesh]->num_tris;
  return n;
}
size_t Scene::num_meshes() const {
  size_t n = 0;
  for (const auto& m : meshes_) n += m->num_tris > 0;
  return n;
}
size_t Scene::bad_vertices() const {
  size_t n = 0;
  for (const auto& m : meshes_) n += m->bad_verts;
  return n;
}
size_t Scene::bad_triangles() const {
  size_t n = 0;
  for (const auto& m : meshes_) n += m->bad_tris;
  return n;
}

static RTCGeometry make_triangles(RTCDevice dev, const float* P, size_t nv, const uint32_t* tri, size_t nt) {
  RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
  rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, P, 0, 3 * sizeof(float), nv);
  rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, tri, 0, 3 * sizeof(uint32_t), nt);
  rtcCommitGeometry(g);
  return g;
}

static RTCBuildQuality quality_for(size_t tris) {
  // High-quality BVHs trace faster but build ~3x slower: keep big scenes fast to start.
  return tris < 200000 ? RTC_BUILD_QUALITY_HIGH : tris < 500000 ? RTC_BUILD_QUALITY_MEDIUM : RTC_BUILD_QUALITY_LOW;
}

void Scene::commit(const std::atomic<bool>* cancel) {
  if (committed_ && !dynamic_) return;
  check_editable();
  auto t0 = std::chrono::steady_clock::now();
  if (materials_.empty()) {
    Material def;
    def.front.closures.push_back(Closure{});
    def.back = def.front;
    def.prepare();
    materials_.push_back(def);
  }
  // Shading indexes materials_ with these ids unchecked.
  for (size_t i = 0; i < instances_.size(); ++i)
    for (int32_t mid : instances_[i].materials)
      if (mid < 0 || mid >= int32_t(materials_.size()))
        throw std::invalid_argument("instance " + std::to_string(i) + " uses material " + std::to_string(mid) + " of " +
                                    std::to_string(materials_.size()));
  {
    std::lock_guard<std::mutex> lock(embree_message_mutex_);
    embree_message_.clear();
  }
  // The flag is read by Embree's callbacks during the build only: never past this function, and on
  // any failure (a cancel, an Embree error, bad_alloc) every BVH is released, so that the next
  // commit builds from scratch rather than on a half-built prototype.
  cancel_ = cancel;
  try {
    if (!dynamic_) build_static();
    else if (top_dirty_) build_dynamic();
    if (cancelled()) throw Cancelled("cancelled while building the BVH");
    RTCError err = top_dirty_ ? rtcGetDeviceError(device_) : RTC_ERROR_NONE;
    if (err != RTC_ERROR_NONE) {
      std::lock_guard<std::mutex> lock(embree_message_mutex_);
      throw std::runtime_error("Embree BVH build failed: " + embree_error_string(err) +
                               (embree_message_.empty() ? "" : " (" + embree_message_ + ")"));
    }
  } catch (...) {
    abandon_build();
    throw;
  }
  cancel_ = nullptr;
  if (top_dirty_) {
    if (!(bmin_.x <= bmax_.x)) {
      bmin_ = Vec3(-1);
      bmax_ = Vec3(1);
    }
    ++geometry_version_;
  }
  if (lights_dirty_) build_lights();
  bump_eps_ = 2e-5f * length(bmax_ - bmin_) + 1e-7f;  // Bump's finite-difference step, per scene size
  top_dirty_ = lights_dirty_ = false;
  committed_ = true;
  build_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Instance of mesh m's prototype BVH (built on first use) in the top level, with its transform
// (or its motion steps); grows the scene bounds by the prototype's bounds at every step.
unsigned Scene::attach_instance(const Instance& in, Mesh& m) {
  if (!m.proto) {
    m.proto = new_scene();
    rtcSetSceneBuildQuality(m.proto, quality_for(m.num_tris));
    RTCGeometry g = make_triangles(device_, m.P.data(), m.num_verts, m.tri.data(), m.num_tris);
    rtcAttachGeometry(m.proto, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(m.proto);
  }
  if (cancelled()) return 0;  // commit() abandons the build (its bounds query would fail)
  RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_INSTANCE);
  rtcSetGeometryInstancedScene(g, m.proto);
  if (in.motion.empty()) {
    rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT3X4_ROW_MAJOR, in.xf.m);
  } else {
    rtcSetGeometryTimeStepCount(g, unsigned(in.motion.size()));
    for (size_t st = 0; st < in.motion.size(); ++st)
      rtcSetGeometryTransform(g, unsigned(st), RTC_FORMAT_FLOAT3X4_ROW_MAJOR, in.motion[st].m);
  }
  rtcCommitGeometry(g);
  unsigned gid = rtcAttachGeometry(top_, g);
  rtcReleaseGeometry(g);
  RTCBounds b;
  rtcGetSceneBounds(m.proto, &b);
  for (size_t st = 0; st < std::max<size_t>(1, in.motion.size()); ++st) {
    const Xform& x = in.motion.empty() ? in.xf : in.motion[st];
    for (int c = 0; c < 8; ++c) {
      Vec3 q =
          x.point(Vec3(c & 1 ? b.upper_x : b.lower_x, c & 2 ? b.upper_y : b.lower_y, c & 4 ? b.upper_z : b.lower_z));
      if (is_finite(q)) {
        bmin_ = vmin(bmin_, q);
        bmax_ = vmax(bmax_, q);
      }
    }
  }
  return gid;
}

void Scene::build_dynamic() {
  // Every mesh is a prototype; the top level holds one instance per object. Rebuilding the top
  // level is cheap (one leaf per instance), so any instance change rebuilds it whole.
  if (top_) rtcReleaseScene(top_);
  top_ = new_scene();
  rtcSetSceneBuildQuality(top_, RTC_BUILD_QUALITY_LOW);
  geom_to_inst_.clear();
  bmin_ = Vec3(kInf);
  bmax_ = Vec3(-kInf);
  for (size_t ii = 0; ii < instances_.size() && !cancelled(); ++ii) {
    Instance& in = instances_[ii];
    Mesh& m = *meshes_[in.mesh];
    in.flattened = false;
    in.Pw.clear();
    if (m.num_tris == 0) continue;
    unsigned gid = attach_instance(in, m);
    if (geom_to_inst_.size() <= gid) geom_to_inst_.resize(gid + 1, -1);
    geom_to_inst_[gid] = int(ii);
  }
  rtcCommitScene(top_);
}

void Scene::build_static() {
  if (top_) rtcReleaseScene(top_);  // a failed earlier build
  top_ = new_scene();
  geom_to_inst_.clear();
  bmin_ = Vec3(kInf);
  bmax_ = Vec3(-kInf);
  rtcSetSceneBuildQuality(top_, quality_for(num_triangles()));
  for (size_t ii = 0; ii < instances_.size() && !cancelled(); ++ii) {
    Instance& in = instances_[ii];
    Mesh& m = *meshes_[in.mesh];
    if (m.num_tris == 0) continue;
    unsigned gid;
    if (m.users == 1 && in.motion.empty()) {
      in.flattened = true;
      in.Pw.resize(m.P.size());
      for (size_t i = 0; i < m.num_verts; ++i) {
        Vec3 q = in.xf.point(Vec3(m.P[3 * i], m.P[3 * i + 1], m.P[3 * i + 2]));
        in.Pw[3 * i] = q.x;
        in.Pw[3 * i + 1] = q.y;
        in.Pw[3 * i + 2] = q.z;
        bmin_ = vmin(bmin_, q);
        bmax_ = vmax(bmax_, q);
      }
      in.Pw.back() = 0;
      RTCGeometry g = make_triangles(device_, in.Pw.data(), m.num_verts, m.tri.data(), m.num_tris);
      gid = rtcAttachGeometry(top_, g);
      rtcReleaseGeometry(g);
    } else {
      gid = attach_instance(in, m);
    }
    if (geom_to_inst_.size() <= gid) geom_to_inst_.resize(gid + 1, -1);
    geom_to_inst_[gid] = int(ii);
  }
  rtcCommitScene(top_);
}

// Lights: user lights, world, then one light per emissive triangle.
void Scene::build_lights() {
  float radius = 0.5f * length(bmax_ - bmin_) + 1e-3f;
  lights_ = user_lights_;
  for (Light& l : lights_) {
    float lum = std::max(0.0f, luminance(l.L));
    switch (l.type) {
      case LightType::Point:
      case LightType::Spot: l.power = l.radius > 0 ? lum * kPi * 4 * kPi * l.radius * l.radius : lum * 4 * kPi; break;
      case LightType::Sun:
        l.power = (l.delta() ? lum : lum * kPi * (1 - l.cos_spread * l.cos_spread)) * kPi * radius * radius;
        break;
      case LightType::Rect:
      case LightType::Ellipse: l.power = lum * kPi * l.area; break;
      default: l.power = lum;
    }
  }
  world_light_ = -1;
  world_env_used_ = world_env_;
  const EnvMap* env = world_env_used_.get();
  if (!is_black(world_) && !(env && env->black())) {
    Light w;
    w.type = LightType::World;
    w.L = world_;  // with a texture: its strength
    w.env = env;
    Color avg = env ? world_ * env->average() : world_;  // average radiance over the sphere
    w.power = std::max(0.0f, luminance(avg)) * kPi * 4 * kPi * radius * radius;
    world_light_ = int(lights_.size());
    lights_.push_back(w);
  }
  has_transparency_ = false;
  for (const Material& mat : materials_) has_transparency_ |= mat.transparent();
  for (auto& in : instances_) {
    const Mesh& m = *meshes_[in.mesh];
    in.tri_light.clear();
    if (!in.motion.empty()) continue;  // a moving emitter is found by BSDF rays only (lights are static)
    bool any = false;
    for (int32_t mid : in.materials) {
      const Material& mat = material(mid);
      if (mat.emissive() && !mat.textured_emission() && mat.emission_sampling != kEmitNone) any = true;
    }
    if (!any) continue;
    in.tri_light.assign(m.num_tris, -1);
    for (size_t t = 0; t < m.num_tris; ++t) {
      int slot = m.slot.empty() ? 0 : m.slot[t];
      int mid = (slot >= 0 && slot < int(in.materials.size())) ? in.materials[slot] : 0;
      const Material& mat = material(mid);
      // Textured emission is found by BSDF rays only (a constant light would not match it).
      if (!mat.emissive() || mat.textured_emission() || mat.emission_sampling == kEmitNone) continue;
      const uint32_t* v = &m.tri[3 * t];
      auto P = [&](uint32_t i) { return in.xf.point(Vec3(m.P[3 * i], m.P[3 * i + 1], m.P[3 * i + 2])); };
      Vec3 p0 = P(v[0]), p1 = P(v[1]), p2 = P(v[2]);
      Vec3 c = cross(p1 - p0, p2 - p0) * in.winding;
      float a2 = length(c);
      if (!(a2 > 0) || !std::isfinite(a2)) continue;
      Light l;
      l.type = LightType::Triangle;
      l.pos = p0;
      l.axis_u = p1 - p0;
      l.axis_v = p2 - p0;
      l.n = c / a2;
      l.area = 0.5f * a2;
      l.L = mat.front.emission;
      l.L_back = mat.back.emission;
      l.sides = mat.emission_sampling;
      float lum = 0;
      if (l.sides & kEmitFront) lum += std::max(0.0f, luminance(l.L));
      if (l.sides & kEmitBack) lum += std::max(0.0f, luminance(l.L_back));
      l.power = lum * kPi * l.area;
      if (!(l.power > 0)) continue;
      in.tri_light[t] = int(lights_.size());
      lights_.push_back(l);
    }
  }
  analytic_.clear();
  infinite_.clear();
  for (size_t i = 0; i < lights_.size(); ++i) {
    const Light& l = lights_[i];
    if (((l.type == LightType::Point || l.type == LightType::Spot) && l.radius > 0) || l.type == LightType::Rect ||
        l.type == LightType::Ellipse)
      analytic_.push_back(int(i));
    if (l.infinite()) infinite_.push_back(int(i));
  }
  sampler_.build(lights_, light_tree_);
}

bool Scene::intersect(const Ray& r, Hit* h) const {
  RTCRayHit rh;
  rh.ray.org_x = r.o.x;
  rh.ray.org_y = r.o.y;
  rh.ray.org_z = r.o.z;
  rh.ray.dir_x = r.d.x;
  rh.ray.dir_y = r.d.y;
  rh.ray.dir_z = r.d.z;
  rh.ray.tnear = r.tmin;
  rh.ray.tfar = r.tmax;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.flags = 0;
  rh.ray.time = has_motion_ ? tls_ray_time : 0.0f;  // TLS reads cost: only scenes with motion
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(top_, &rh, nullptr);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  unsigned top = rh.hit.instID[0] != RTC_INVALID_GEOMETRY_ID ? rh.hit.instID[0] : rh.hit.geomID;
  h->t = rh.ray.tfar;
  h->inst = top < geom_to_inst_.size() ? geom_to_inst_[top] : -1;
  h->prim = rh.hit.primID;
  h->u = rh.hit.u;
  h->v = rh.hit.v;
  return h->inst >= 0;
}

bool Scene::occluded(const Ray& r) const {
  RTCRay er;
  er.org_x = r.o.x;
  er.org_y = r.o.y;
  er.org_z = r.o.z;
  er.dir_x = r.d.x;
  er.dir_y = r.d.y;
  er.dir_z = r.d.z;
  er.tnear = r.tmin;
  er.tfar = r.tmax;
  er.mask = 0xFFFFFFFFu;
  er.flags = 0;
  er.time = has_motion_ ? tls_ray_time : 0.0f;
  rtcOccluded1(top_, &er, nullptr);
  return er.tfar < 0;
}

void Scene::triangle(int i, size_t t, Vec3* p0, Vec3* p1, Vec3* p2) const {
  const Instance& in = instances_[i];
  const Mesh& m = *meshes_[in.mesh];
  const uint32_t* v = &m.tri[3 * t];
  auto P = [&](uint32_t k) {
    if (in.flattened) return Vec3(in.Pw[3 * k], in.Pw[3 * k + 1], in.Pw[3 * k + 2]);
    return in.xf.point(Vec3(m.P[3 * k], m.P[3 * k + 1], m.P[3 * k + 2]));
  };
  *p0 = P(v[0]);
  *p1 = P(v[1]);
  *p2 = P(v[2]);
}

// The shading point of hit h on instance `in` (mesh m) placed by xf (normals by nxf).
static inline SurfacePoint surface_at(const Hit& h, const Instance& in, const Mesh& m, const Xform& xf,
                                      const Xform& nxf) {
  const uint32_t* v = &m.tri[3 * h.prim];
  auto P = [&](uint32_t i) {
    if (in.flattened) return Vec3(in.Pw[3 * i], in.Pw[3 * i + 1], in.Pw[3 * i + 2]);
    return xf.point(Vec3(m.P[3 * i], m.P[3 * i + 1], m.P[3 * i + 2]));
  };
  Vec3 p0 = P(v[0]), p1 = P(v[1]), p2 = P(v[2]);
  float b1 = h.u, b2 = h.v, b0 = 1 - b1 - b2;
  SurfacePoint sp;
  sp.p = p0 * b0 + p1 * b1 + p2 * b2;
  Vec3 c = cross(p1 - p0, p2 - p0);
  sp.area = 0.5f * length(c);
  sp.ng = normalize(c) * in.winding;
  Vec3 ns = sp.ng;
  if (!m.Nc.empty()) {
    const float* n = &m.Nc[9 * h.prim];
    ns = Vec3(n[0], n[1], n[2]) * b0 + Vec3(n[3], n[4], n[5]) * b1 + Vec3(n[6], n[7], n[8]) * b2;
    ns = normalize(nxf.vector(ns));
  } else if (!m.N.empty()) {
    auto N = [&](uint32_t i) { return Vec3(m.N[3 * i], m.N[3 * i + 1], m.N[3 * i + 2]); };
    ns = normalize(nxf.vector(N(v[0]) * b0 + N(v[1]) * b1 + N(v[2]) * b2));
  }
  if (!m.Nc.empty() || !m.N.empty()) {  // (flat shading: ns is ng)
    if (!is_finite(ns) || dot(ns, ns) < 0.5f) ns = sp.ng;
    if (dot(ns, sp.ng) < 0) ns = -ns;
  }
  sp.ns = ns;
  int slot = m.slot.empty() ? 0 : m.slot[h.prim];
  sp.material = (slot >= 0 && slot < int(in.materials.size())) ? in.materials[slot] : 0;
  sp.object_index = in.object_index;
  sp.light = in.tri_light.empty() ? -1 : in.tri_light[h.prim];
  sp.inst = h.inst;
  sp.prim = h.prim;
  sp.b1 = b1;
  sp.b2 = b2;
  return sp;
}

SurfacePoint Scene::surface(const Hit& h, const Vec3& ray_d) const {
  (void)ray_d;
  const Instance& in = instances_[h.inst];
  const Mesh& m = *meshes_[in.mesh];
  // Static instances use their stored transforms (no per-hit Xform copies: ~6 % of a path).
  if (in.motion.empty()) return surface_at(h, in, m, in.xf, in.nxf);
  Xform nxf_t;
  const Xform xf_t = in.at_time(tls_ray_time, &nxf_t);
  return surface_at(h, in, m, xf_t, nxf_t);
}

void Scene::shade_context(const SurfacePoint& sp, const Vec3& wo, ShadeContext* ctx) const {
  const Instance& in = instances_[sp.inst];
  const Mesh& m = *meshes_[in.mesh];
  ctx->P = sp.p;
  ctx->I = wo;
  ctx->backfacing = dot(wo, sp.ng) < 0;  // Cycles flips both normals towards the viewer
  ctx->N = ctx->backfacing ? -sp.ns : sp.ns;
  ctx->Ng = ctx->backfacing ? -sp.ng : sp.ng;
  {  // object space from the mesh's own vertices: exact for moving instances too
    const uint32_t* v = &m.tri[3 * size_t(sp.prim)];
    auto Po = [&](uint32_t i) { return Vec3(m.P[3 * i], m.P[3 * i + 1], m.P[3 * i + 2]); };
    float b0 = 1 - sp.b1 - sp.b2;
    ctx->Pobj = Po(v[0]) * b0 + Po(v[1]) * sp.b1 + Po(v[2]) * sp.b2;
  }
  // World -> object for normals is the transpose of the object -> world 3x3.
  const float* a = in.xf.m;
  Vec3 n = ctx->N;
  Vec3 no(a[0] * n.x + a[4] * n.y + a[8] * n.z, a[1] * n.x + a[5] * n.y + a[9] * n.z,
          a[2] * n.x + a[6] * n.y + a[10] * n.z);
  ctx->Nobj = normalize(no);
  Vec3 lo = m.texspace_loc - m.texspace_size;
  ctx->gen = (ctx->Pobj - lo) / (m.texspace_size * 2.0f);
  ctx->mesh = &m;
  ctx->inst = &in;
  ctx->bump_eps = bump_eps_;
  ctx->prim = sp.prim;
  ctx->b1 = sp.b1;
  ctx->b2 = sp.b2;
  ctx->b0 = 1 - sp.b1 - sp.b2;
}

Vec3 ShadeContext::uv(int layer) const {
  for (const auto& l : mesh->uv_layers) {
    if (l.first != layer || l.second.empty()) continue;
    const float* t = &l.second[6 * size_t(prim)];
    return Vec3(t[0] * b0 + t[2] * b1 + t[4] * b2, t[1] * b0 + t[3] * b1 + t[5] * b2, 0);
  }
  return Vec3(0);
}

bool ShadeContext::tangent(int layer, Vec3* T, float* sign) const {
  for (const auto& l : mesh->tangents) {
    if (l.first != layer || l.second.empty()) continue;
    const float* t = &l.second[12 * size_t(prim)];
    Vec3 to = Vec3(t[0], t[1], t[2]) * b0 + Vec3(t[4], t[5], t[6]) * b1 + Vec3(t[8], t[9], t[10]) * b2;
    Vec3 tw = inst->xf.vector(to);
    // Orthogonalise against the shading normal (interpolated tangents drift off it).
    tw = tw - N * dot(N, tw);
    if (!(dot(tw, tw) > 0)) return false;
    *T = normalize(tw);
    *sign = t[3] < 0 ? -1.0f : 1.0f;
    return true;
  }
  return false;
}

Vec3 ShadeContext::object_normal_to_world(const Vec3& n) const { return normalize(inst->nxf.vector(n)); }

Vec3 ShadeContext::radial_tangent(int axis) const {
  // Blender's radial tangent: the centred Generated coordinate rotated a quarter turn about the axis.
  Vec3 g = gen - Vec3(0.5f), to;
  if (axis == 0) to = Vec3(0, -g.z, g.y);
  else if (axis == 1) to = Vec3(-g.z, 0, g.x);
  else to = Vec3(-g.y, g.x, 0);
  return inst->xf.vector(to);
}

void ShadeContext::shifted(const Vec3& dP, ShadeContext* out) const {
  *out = *this;
  out->P = P + dP;
  // Barycentric change for dP: least squares in the triangle's (world-space) edge basis.
  const uint32_t* v = &mesh->tri[3 * size_t(prim)];
  auto Pw = [&](uint32_t i) { return inst->xf.point(Vec3(mesh->P[3 * i], mesh->P[3 * i + 1], mesh->P[3 * i + 2])); };
  Vec3 p0 = Pw(v[0]), e1 = Pw(v[1]) - p0, e2 = Pw(v[2]) - p0;
  float a11 = dot(e1, e1), a12 = dot(e1, e2), a22 = dot(e2, e2), r1 = dot(e1, dP), r2 = dot(e2, dP);
  float det = a11 * a22 - a12 * a12;
  if (!(std::fabs(det) > 0)) return;
  float db1 = (r1 * a22 - r2 * a12) / det, db2 = (a11 * r2 - a12 * r1) / det;
  out->b1 = b1 + db1;
  out->b2 = b2 + db2;
  out->b0 = 1 - out->b1 - out->b2;
  auto Po = [&](uint32_t i) { return Vec3(mesh->P[3 * i], mesh->P[3 * i + 1], mesh->P[3 * i + 2]); };
  out->Pobj = Po(v[0]) * out->b0 + Po(v[1]) * out->b1 + Po(v[2]) * out->b2;
  Vec3 lo = mesh->texspace_loc - mesh->texspace_size;
  out->gen = (out->Pobj - lo) / (mesh->texspace_size * 2.0f);
}

}  // namespace vxpg
