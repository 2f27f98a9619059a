// The native scene: meshes (prototypes), instances, materials, lights, camera, world, and the
// Embree BVH over them. Meshes used by a single instance are flattened into world space;
// shared meshes become Embree instances of one prototype BVH.
// A dynamic scene (the viewport) instead keeps every mesh as a prototype so that it can be edited
// after commit(): transforms only rebuild the small top-level BVH, a mesh edit only that mesh's BVH.
// Edits are allowed only while no Renderer is rendering it (checked: active_renders).
#pragma once
#include <embree4/rtcore.h>
#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <vector>
#include "camera.h"
#include "lights.h"
#include "material.h"

namespace vxpg {

struct Mesh {
  std::vector<float> P;       // 3 floats per vertex (+ padding for Embree's 16-byte reads)
  std::vector<uint32_t> tri;  // 3 per triangle
  std::vector<float> N;       // per-vertex normals (3 per vertex) or empty
  std::vector<float> Nc;      // per-corner normals (9 per triangle) or empty
  std::vector<float> uv;      // per-corner UVs (6 per triangle) or empty
  std::vector<int32_t> slot;  // material slot per triangle or empty (= slot 0)
  // Texture inputs, exported only for meshes whose materials read them: per UV layer (scene-wide
  // layer id, see Scene::uv_layer_id) 6 floats per triangle, and MikkTSpace tangents (xyz +
  // bitangent sign per corner, 12 floats per triangle). Texture space for Generated coordinates.
  std::vector<std::pair<int, std::vector<float>>> uv_layers, tangents;
  Vec3 texspace_loc{0}, texspace_size{1};
  size_t num_verts = 0, num_tris = 0;
  size_t bad_verts = 0, bad_tris = 0;  // non-finite vertices, triangles made degenerate
  int users = 0;
  RTCScene proto = nullptr;
};

struct Instance {
  int mesh = -1;
  Xform xf, nxf, inv;              // object to world, normal matrix, world to object
  float winding = 1;               // -1 for mirroring transforms (negative determinant)
  std::vector<int32_t> materials;  // slot -> material id
  int object_index = 0;            // Blender pass_index
  std::vector<float> Pw;           // world-space positions when flattened
  bool flattened = false;
  std::vector<int32_t> tri_light;  // per triangle: index into lights or -1 (emissive meshes)
  // Motion blur: object -> world at evenly spaced shutter times (empty = static). Moving
  // instances always use the two-level BVH (Embree interpolates the transform per ray time).
  std::vector<Xform> motion;
  Xform at_time(float t, Xform* normal_matrix) const;
};

struct Hit {
  float t = kInf;
  int inst = -1;
  uint32_t prim = 0;
  float u = 0, v = 0;
};

struct SurfacePoint {
  Vec3 p, ng, ns;  // ng: geometric normal (triangle winding side), ns: shading normal (same side)
  int material = 0;
  int object_index = 0;
  int light = -1;  // light index if this triangle is a sampled emitter
  float area = 0;
  int inst = -1;  // hit record, for texture coordinates (Scene::shade_context)
  uint32_t prim = 0;
  float b1 = 0, b2 = 0;
};

class Scene {
 public:
  Scene();
  ~Scene();
  Scene(const Scene&) = delete;
  Scene& operator=(const Scene&) = delete;

  void set_dynamic(bool d);
  // Finite lights picked by the light tree (default) or by power alone (light_tree.h).
  void set_light_tree(bool on) {
    check_editable();
    if (on != light_tree_) lights_dirty_ = true;
    light_tree_ = on;
  }
  bool light_tree() const { return light_tree_; }
  bool dynamic() const { return dynamic_; }
  int add_mesh(Mesh&& m);
  // Dynamic scenes only: replace a mesh's data (its instances keep referring to it), free one, or
  // drop all instances / user lights before re-adding them. commit() then rebuilds what changed.
  void replace_mesh(int id, Mesh&& m);
  void remove_mesh(int id);
  void clear_instances();
  void clear_lights();
  void set_material(int id, Material&& m);
  // Bumped whenever geometry or transforms change (guide geometry caches key on it).
  uint64_t geometry_version() const { return geometry_version_; }
  std::atomic<int> active_renders{0};
  // motion: optional 4x4 row-major matrices at `steps` shutter times (steps >= 2).
  int add_instance(int mesh, const float* m4x4_rowmajor, std::vector<int32_t> materials, int object_index,
                   const float* motion = nullptr, int steps = 0);
  bool has_motion() const { return has_motion_; }
  // Ray time in [0, 1] over the shutter for the calling thread's rays (set per camera sample).
  static void set_thread_time(float t);
  static float thread_time();
  int add_material(Material&& m);
  int add_image(std::unique_ptr<ImageTexture> img);
  void replace_image(int id, std::unique_ptr<ImageTexture> img);
  const std::vector<std::unique_ptr<ImageTexture>>& images() const { return images_; }
  bool has_transparency() const { return has_transparency_; }
  // Inputs of a material graph at a surface point seen from wo.
  void shade_context(const SurfacePoint& sp, const Vec3& wo, ShadeContext* ctx) const;
  void add_light(const Light& l);
  // The world: a constant colour, or an environment map times strength (replaces the colour).
  void set_world(const Color& L) {
    check_editable();
    world_ = L;
    world_env_.reset();
    lights_dirty_ = true;
  }
  void set_world_texture(std::shared_ptr<const EnvMap> env, const Color& strength);
  const EnvMap* world_texture() const { return world_env_.get(); }
  void set_camera(const Camera& c) {
    check_editable();
    camera_ = c;
  }
  // Builds BVHs, emissive-triangle lights and the light sampler (dynamic: what changed). When
  // *cancel becomes true the BVH build stops within Embree's next progress report and commit
  // throws Cancelled; the scene is then uncommitted and its next commit builds everything again.
  void commit(const std::atomic<bool>* cancel = nullptr);
  // Bytes Embree holds for this scene's BVHs (its memory monitor's running sum).
  int64_t embree_bytes() const { return embree_bytes_.load(); }
  size_t memory_bytes() const;  // meshes, instances, images, lights and embree_bytes()

  // The first hit on r's segment [tmin, tmax] / whether anything is on it (at the thread's ray time).
  bool intersect(const Ray& r, Hit* h) const;
  bool occluded(const Ray& r) const;
  SurfacePoint surface(const Hit& h, const Vec3& ray_d) const;

  const Camera& camera() const { return camera_; }
  const std::vector<Light>& lights() const { return lights_; }
  const std::vector<int>& analytic_lights() const { return analytic_; }
  const LightSampler& light_sampler() const { return sampler_; }
  const Material& material(int id) const { return materials_[(id >= 0 && id < int(materials_.size())) ? id : 0]; }
  int world_light() const { return world_light_; }
  const std::vector<int>& infinite_lights() const { return infinite_; }
  Vec3 bounds_min() const { return bmin_; }
  Vec3 bounds_max() const { return bmax_; }
  bool committed() const { return committed_; }
  size_t num_triangles() const;
  size_t num_meshes() const;
  size_t bad_vertices() const;
  size_t bad_triangles() const;
  const std::vector<Instance>& instances() const { return instances_; }
  const Mesh& mesh(int i) const { return *meshes_[i]; }
  // World-space vertices of triangle t of instance i.
  void triangle(int i, size_t t, Vec3* p0, Vec3* p1, Vec3* p2) const;
  double build_seconds = 0;

 private:
  static void sanitize(Mesh& m);
  void check_editable() const;
  void build_static();
  void build_dynamic();
  unsigned attach_instance(const Instance& in, Mesh& m);
  void build_lights();
  RTCDevice device_ = nullptr;
  const std::atomic<bool>* cancel_ = nullptr;  // during commit() only
  std::atomic<int64_t> embree_bytes_{0};
  std::string embree_message_;  // Embree's first error text since the last commit
  std::mutex embree_message_mutex_;
  RTCScene new_scene();  // with the progress monitor that honours cancel_
  bool cancelled() const { return cancel_ && cancel_->load(); }
  void abandon_build();  // after a cancelled build: release every BVH, mark all dirty
  RTCScene top_ = nullptr;
  std::vector<std::unique_ptr<Mesh>> meshes_;
  std::vector<Instance> instances_;
  std::vector<int> geom_to_inst_;
  std::vector<Material> materials_;
  std::vector<std::unique_ptr<ImageTexture>> images_;
  bool has_transparency_ = false;
  bool has_motion_ = false;
  float bump_eps_ = 1e-4f;
  std::vector<Light> user_lights_, lights_;
  std::vector<int> analytic_, infinite_;
  LightSampler sampler_;
  Color world_{0};
  // world_env_ is what the next commit uses; world_env_used_ is what lights_ points to, kept
  // alive until the next build_lights so an uncommitted edit never leaves a dangling pointer.
  std::shared_ptr<const EnvMap> world_env_, world_env_used_;
  int world_light_ = -1;
  Camera camera_;
  Vec3 bmin_{kInf}, bmax_{-kInf};
  bool committed_ = false;
  bool dynamic_ = false;
  bool top_dirty_ = true, lights_dirty_ = true;
  bool light_tree_ = true;
  uint64_t geometry_version_ = 0;
};

std::string embree_error_string(RTCError e);

}  // namespace vxpg
