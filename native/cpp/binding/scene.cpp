// Scene: meshes and instances from numpy arrays, images, materials, lights, world, camera, commit.
#include "binding.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "../image_io.h"

namespace vxpg::binding {

namespace {

void mesh_texture_inputs(Mesh& mesh, const nb::object& uv_layers, const nb::object& tangents,
                         const nb::object& texspace) {
  auto layers = [](const nb::object& o, std::vector<std::pair<int, std::vector<float>>>* out) {
    if (o.is_none()) return;
    for (nb::handle h : nb::cast<nb::list>(o)) {
      nb::tuple t = nb::cast<nb::tuple>(h);
      auto a = nb::cast<Arr<float>>(t[1]);
      out->emplace_back(nb::cast<int>(t[0]), std::vector<float>(a.data(), a.data() + a.size()));
    }
  };
  layers(uv_layers, &mesh.uv_layers);
  layers(tangents, &mesh.tangents);
  if (!texspace.is_none()) {
    std::vector<float> ts = nb::cast<std::vector<float>>(texspace);
    if (ts.size() != 6) throw std::invalid_argument("texspace must be (loc x, y, z, size x, y, z)");
    mesh.texspace_loc = Vec3(ts[0], ts[1], ts[2]);
    mesh.texspace_size = Vec3(ts[3], ts[4], ts[5]);
  }
}

Mesh mesh_from_arrays(const Arr<float>& P, const Arr<uint32_t>& tri, const nb::object& N, const nb::object& Nc,
                      const nb::object& uv, const nb::object& slot) {
  if (P.ndim() != 2 || P.shape(1) != 3) throw std::invalid_argument("positions must be (n, 3) float32");
  if (tri.ndim() != 2 || tri.shape(1) != 3) throw std::invalid_argument("triangles must be (m, 3) uint32");
  Mesh mesh;
  mesh.P.assign(P.data(), P.data() + P.size());
  mesh.tri.assign(tri.data(), tri.data() + tri.size());
  if (!N.is_none()) {
    auto a = nb::cast<Arr<float>>(N);
    mesh.N.assign(a.data(), a.data() + a.size());
  }
  if (!Nc.is_none()) {
    auto a = nb::cast<Arr<float>>(Nc);
    mesh.Nc.assign(a.data(), a.data() + a.size());
  }
  if (!uv.is_none()) {
    auto a = nb::cast<Arr<float>>(uv);
    mesh.uv.assign(a.data(), a.data() + a.size());
  }
  if (!slot.is_none()) {
    auto a = nb::cast<Arr<int32_t>>(slot);
    mesh.slot.assign(a.data(), a.data() + a.size());
  }
  return mesh;
}

std::unique_ptr<ImageTexture> image_from_array(const nb::ndarray<nb::c_contig, nb::device::cpu>& px,
                                               const std::vector<float>& lut, bool quantize, bool srgb_encoded) {
  // uint8 texels, or float32 (kept float; quantize=True: float values k/255 of a byte
  // image read through Image.pixels, stored as 8-bit without a numpy round trip).
  if (px.ndim() != 3 || px.shape(2) != 4) throw std::invalid_argument("image pixels must be (h, w, 4)");
  auto img = std::make_unique<ImageTexture>();
  img->srgb_encoded = srgb_encoded;
  img->height = int(px.shape(0));
  img->width = int(px.shape(1));
  size_t n = size_t(img->width) * img->height * 4;
  bool is_u8 = px.dtype() == nb::dtype<uint8_t>(), is_f32 = px.dtype() == nb::dtype<float>();
  if (!is_u8 && !is_f32) throw std::invalid_argument("image pixels must be uint8 or float32");
  if (is_u8 || quantize) {
    if (lut.size() != 256) throw std::invalid_argument("8-bit images need a 256-entry decode table");
    for (int i = 0; i < 256; ++i) img->lut[i] = lut[i];
    img->u8.resize(n);
    if (is_u8) {
      const uint8_t* p = static_cast<const uint8_t*>(px.data());
      std::copy(p, p + n, img->u8.begin());
    } else {
      const float* p = static_cast<const float*>(px.data());
      nb::gil_scoped_release nogil;
      for (size_t i = 0; i < n; ++i) {
        float v = p[i];
        v = v > 0 ? (v < 1 ? v : 1) : 0;  // also maps NaN to 0
        img->u8[i] = uint8_t(v * 255.0f + 0.5f);
      }
    }
  } else {
    const float* p = static_cast<const float*>(px.data());
    img->is_float = true;
    img->f32.assign(p, p + n);
    for (float& v : img->f32)
      if (!std::isfinite(v)) v = 0;  // a NaN texel must not poison the film
  }
  return img;
}

}  // namespace

nb::class_<Scene> bind_scene(nb::module_& m) {
  return nb::class_<Scene>(m, "Scene")
      .def(nb::init<>())
      .def("set_dynamic", &Scene::set_dynamic,
           "Mark the scene as edited between renders (viewport, persistent data): meshes, instances and lights may "
           "then be replaced and commit() rebuilds only what changed. Set before adding geometry.")
      .def_prop_rw("use_light_tree", &Scene::light_tree, &Scene::set_light_tree,
                   "Pick finite lights by the light tree (True) or by power alone; set before commit()")
      .def_prop_ro(
          "light_tree_depth", [](const Scene& s) { return s.light_sampler().tree().depth(); },
          "Depth of the light tree built by commit() (0 without finite lights).")
      .def_prop_ro(
          "light_tree_nodes", [](const Scene& s) { return s.light_sampler().tree().size(); },
          "Nodes of the light tree built by commit().")
      .def_prop_ro("dynamic", &Scene::dynamic, "Whether set_dynamic(True) was called.")
      .def(
          "add_mesh",
          [](Scene& s, Arr<float> P, Arr<uint32_t> tri, nb::object N, nb::object Nc, nb::object uv, nb::object slot,
             nb::object uv_layers, nb::object tangents, nb::object texspace) {
            Mesh mesh = mesh_from_arrays(P, tri, N, Nc, uv, slot);
            mesh_texture_inputs(mesh, uv_layers, tangents, texspace);
            nb::gil_scoped_release nogil;
            return s.add_mesh(std::move(mesh));
          },
          "positions"_a, "triangles"_a, "normals"_a = nb::none(), "corner_normals"_a = nb::none(), "uvs"_a = nb::none(),
          "material_slots"_a = nb::none(), "uv_layers"_a = nb::none(), "tangents"_a = nb::none(),
          "texspace"_a = nb::none(),
          "Add a triangle mesh in object space; returns its id. positions (n, 3) float32, triangles (m, 3) uint32; "
          "optional per-vertex normals, per-corner normals and uvs (float32, three corners per triangle), per-triangle "
          "material slots (int32), named UV layers, tangents and the texture-space box. Bad vertices and triangles "
          "(non-finite, out-of-range indices) are dropped and counted.")
      .def(
          "replace_mesh",
          [](Scene& s, int id, Arr<float> P, Arr<uint32_t> tri, nb::object N, nb::object Nc, nb::object uv,
             nb::object slot, nb::object uv_layers, nb::object tangents, nb::object texspace) {
            Mesh mesh = mesh_from_arrays(P, tri, N, Nc, uv, slot);
            mesh_texture_inputs(mesh, uv_layers, tangents, texspace);
            nb::gil_scoped_release nogil;
            s.replace_mesh(id, std::move(mesh));
          },
          "mesh"_a, "positions"_a, "triangles"_a, "normals"_a = nb::none(), "corner_normals"_a = nb::none(),
          "uvs"_a = nb::none(), "material_slots"_a = nb::none(), "uv_layers"_a = nb::none(), "tangents"_a = nb::none(),
          "texspace"_a = nb::none(),
          "Dynamic scenes: replace mesh `mesh`'s data (its instances keep referring to it); arguments as add_mesh.")
      .def(
          "add_image",
          [](Scene& s, nb::ndarray<nb::c_contig, nb::device::cpu> px, std::vector<float> lut, bool quantize,
             bool srgb_encoded) {
            // uint8 texels, or float32 (kept float; quantize=True: float values k/255 of a byte
            // image read through Image.pixels, stored as 8-bit without a numpy round trip).
            // srgb_encoded: lut maps to sRGB codes, decoded after interpolation (texture.h).
            return s.add_image(image_from_array(px, lut, quantize, srgb_encoded));
          },
          "pixels"_a, "lut"_a = std::vector<float>(), "quantize"_a = false, "srgb_encoded"_a = false,
          "Add a texture from a (h, w, 4) uint8 or float32 array, rows bottom-up; returns its id.")
      .def(
          "set_image",
          [](Scene& s, int id, nb::ndarray<nb::c_contig, nb::device::cpu> px, std::vector<float> lut, bool quantize,
             bool srgb_encoded) { s.replace_image(id, image_from_array(px, lut, quantize, srgb_encoded)); },
          "id"_a, "pixels"_a, "lut"_a = std::vector<float>(), "quantize"_a = false, "srgb_encoded"_a = false,
          "Replace texture `id` (same arguments as add_image).")
      .def(
          "load_images",
          [](Scene& s, std::vector<int> ids, nb::list sources, std::vector<std::vector<float>> luts,
             std::vector<bool> opaque, std::vector<bool> srgb_encoded, int threads, double max_texel_bytes,
             double max_in_flight_bytes) {
            size_t n = ids.size();
            if (nb::len(sources) != n || luts.size() != n || opaque.size() != n || srgb_encoded.size() != n)
              throw std::invalid_argument("load_images: one source, table and flags per id");
            for (int id : ids)
              if (id < 0 || size_t(id) >= s.images().size())
                throw std::invalid_argument("load_images: image id " + std::to_string(id) + " out of range");
            DecodeLimits limits;
            if (max_texel_bytes >= 0) limits.texel_bytes = size_t(std::min(max_texel_bytes, 1e18));
            if (max_in_flight_bytes > 0) limits.in_flight_bytes = size_t(std::min(max_in_flight_bytes, 1e18));
            std::vector<ImageSource> src(n);
            for (size_t i = 0; i < n; ++i) {
              nb::handle h = sources[i];
              if (nb::isinstance<nb::bytes>(h)) {
                nb::bytes b = nb::borrow<nb::bytes>(h);
                const uint8_t* p = reinterpret_cast<const uint8_t*>(b.c_str());
                src[i].data.assign(p, p + b.size());
              } else {
                src[i].path = nb::cast<std::string>(h);
              }
              if (luts[i].size() != 256) throw std::invalid_argument("load_images: 256-entry tables");
              std::copy(luts[i].begin(), luts[i].end(), src[i].lut);
              src[i].opaque = opaque[i];
              src[i].srgb_encoded = srgb_encoded[i];
            }
            std::vector<DecodedImage> dec;
            {
              nb::gil_scoped_release nogil;
              dec = decode_images(src, threads, limits);
            }
            nb::list result;
            for (size_t i = 0; i < n; ++i) {
              if (dec[i].image) {
                s.replace_image(ids[i], std::move(dec[i].image));
                result.append(nb::none());
              } else {
                result.append(nb::make_tuple(dec[i].error.empty() ? "decode failed" : dec[i].error, dec[i].refused));
              }
            }
            return result;
          },
          "ids"_a, "sources"_a, "luts"_a, "opaque"_a, "srgb_encoded"_a, "threads"_a = 0, "max_texel_bytes"_a = -1.0,
          "max_in_flight_bytes"_a = 0.0,
          "Decode image files (str) or file bytes (bytes) in parallel into the given image slots. Returns,\n"
          "per entry, None (loaded) or (error, refused): refused = over max_texel_bytes (all images of this\n"
          "call together, < 0 = no limit) or the largest size, so not to be retried through Blender.\n"
          "max_in_flight_bytes (0 = a quarter of available_memory()) bounds the decodes run at once.")
      .def_prop_ro(
          "num_images", [](const Scene& s) { return s.images().size(); }, "Number of texture slots.")
      .def(
          "image_texels",
          [](const Scene& s, int id) {
            if (id < 0 || size_t(id) >= s.images().size() || s.images()[id]->is_float)
              throw std::invalid_argument("image_texels: not an 8-bit image");
            const ImageTexture& im = *s.images()[id];
            return make_array<uint8_t>({size_t(im.height), size_t(im.width), 4}, im.u8);
          },
          "Test hook: an 8-bit texture's texels, (h, w, 4) uint8.")
      .def_prop_ro(
          "image_bytes",
          [](const Scene& s) {
            size_t b = 0;
            for (const auto& im : s.images()) b += im->u8.size() + sizeof(float) * im->f32.size();
            return b;
          },
          "Bytes the textures' texels hold.")
      .def("remove_mesh", &Scene::remove_mesh, "Dynamic scenes: free mesh `id` (its instances must be cleared first).")
      .def("clear_instances", &Scene::clear_instances, "Dynamic scenes: drop every instance before re-adding them.")
      .def("clear_lights", &Scene::clear_lights, "Dynamic scenes: drop every user light before re-adding them.")
      .def(
          "set_material", [](Scene& s, int id, nb::dict d) { s.set_material(id, parse_material(d)); }, "id"_a,
          "material"_a, "Replace material `id` with a material dict (as add_material).")
      .def_prop_ro("geometry_version", &Scene::geometry_version,
                   "Bumped whenever geometry or transforms change (guide caches key on it).")
      .def_prop_ro("num_meshes", &Scene::num_meshes, "Number of meshes.")
      .def_prop_ro(
          "num_instances", [](const Scene& s) { return s.instances().size(); }, "Number of instances.")
      .def(
          "add_instance",
          [](Scene& s, int mesh, Arr<float> xf, std::vector<int32_t> mats, int object_index) {
            if (xf.size() != 16) throw std::invalid_argument("transform must be 4x4 float32");
            return s.add_instance(mesh, xf.data(), std::move(mats), object_index);
          },
          "mesh"_a, "transform"_a, "materials"_a, "object_index"_a = 0,
          "Place mesh `mesh` with a 4x4 row-major object-to-world transform and its material ids per slot; returns the "
          "instance id. A non-finite transform is refused.")
      .def(
          "add_instances",
          [](Scene& s, int mesh, Arr<float> xfs, std::vector<int32_t> mats, Arr<int32_t> object_index,
             nb::object motion) {
            if (xfs.ndim() != 3 || xfs.shape(1) != 4 || xfs.shape(2) != 4)
              throw std::invalid_argument("transforms must be (k, 4, 4)");
            size_t k = xfs.shape(0);
            if (object_index.size() != k) throw std::invalid_argument("object_index must have one entry per transform");
            const float* mo = nullptr;
            int steps = 0;
            Arr<float> ma;
            if (!motion.is_none()) {  // (k, steps, 4, 4) transforms over the shutter
              ma = nb::cast<Arr<float>>(motion);
              if (ma.ndim() != 4 || ma.shape(0) != k || ma.shape(2) != 4 || ma.shape(3) != 4)
                throw std::invalid_argument("motion must be (k, steps, 4, 4)");
              mo = ma.data();
              steps = int(ma.shape(1));
            }
            for (size_t i = 0; i < k; ++i)
              s.add_instance(mesh, xfs.data() + 16 * i, mats, object_index.data()[i],
                             mo ? mo + 16 * steps * i : nullptr, steps);
          },
          "mesh"_a, "transforms"_a, "materials"_a, "object_index"_a, "motion"_a = nb::none(),
          "Place mesh `mesh` k times: transforms (k, 4, 4), one object index per transform, optional motion (k, steps, "
          "4, 4) over the shutter.")
      .def_prop_ro("has_motion", &Scene::has_motion, "Whether any instance moves over the shutter.")
      .def(
          "add_material", [](Scene& s, nb::dict d) { return s.add_material(parse_material(d)); },
          "Add a material dict (front/back closures, optional shader graph); returns its id.")
      .def(
          "add_light", [](Scene& s, nb::dict d) { s.add_light(parse_light(d)); },
          "Add a light dict (type, transform, colour, strength and the type's size keys).")
      .def(
          "set_world",
          [](Scene& s, std::vector<float> c) {
            if (c.size() != 3) throw std::invalid_argument("world colour must have 3 values");
            Vec3 L(c[0], c[1], c[2]);
            s.set_world(is_finite(L) ? vmax(L, Vec3(0)) : Vec3(0));
          },
          "Constant world colour (linear RGB); replaces a world texture.")
      // HDRI world: pixels (h, w, 3|4) float32, rows bottom-up (Blender's Image.pixels layout),
      // linear; rotation: 3x3 world->map (orthogonal); strength multiplies the texels.
      .def(
          "set_world_texture",
          [](Scene& s, Arr<float> px, std::vector<std::vector<float>> rot, float strength, const std::string& interp,
             bool srgb_encoded) {
            if (px.ndim() != 3 || (px.shape(2) != 3 && px.shape(2) != 4))
              throw std::invalid_argument("world texture pixels must be (h, w, 3 or 4) float32");
            float R[9];
            if (rot.size() != 3) throw std::invalid_argument("world texture rotation must be 3x3");
            for (int r = 0; r < 3; ++r) {
              if (rot[r].size() != 3) throw std::invalid_argument("world texture rotation must be 3x3");
              for (int c = 0; c < 3; ++c) R[3 * r + c] = rot[r][c];
            }
            for (int a = 0; a < 3; ++a)  // R R^T = I (sampling relies on a measure-preserving map)
              for (int b = 0; b < 3; ++b) {
                float d = R[3 * a] * R[3 * b] + R[3 * a + 1] * R[3 * b + 1] + R[3 * a + 2] * R[3 * b + 2];
                if (!(std::fabs(d - (a == b ? 1.0f : 0.0f)) < 1e-3f))
                  throw std::invalid_argument("world texture rotation must be orthogonal");
              }
            EnvMap::Interp ip;
            if (interp == "Linear") ip = EnvMap::Interp::Linear;
            else if (interp == "Closest") ip = EnvMap::Interp::Closest;
            else
              throw std::invalid_argument("world texture interpolation must be 'Linear' or 'Closest', not '" + interp +
                                          "'");
            if (!std::isfinite(strength) || strength < 0) strength = 0;
            int h = int(px.shape(0)), w = int(px.shape(1)), ch = int(px.shape(2));
            std::shared_ptr<const EnvMap> env;
            {
              nb::gil_scoped_release nogil;  // building the distribution of a large map takes a while
              env = std::make_shared<EnvMap>(px.data(), w, h, ch, R, ip, srgb_encoded);
            }
            s.set_world_texture(std::move(env), Color(strength));
          },
          "pixels"_a, "rotation"_a, "strength"_a, "interpolation"_a = "Linear", "srgb_encoded"_a = false,
          "HDRI world: pixels (h, w, 3|4) float32, rows bottom-up, linear; rotation 3x3 world-to-map (orthogonal); "
          "strength multiplies the texels. Replaces the constant colour.")
      .def_prop_ro(
          "has_world_texture", [](const Scene& s) { return s.world_texture() != nullptr; },
          "Whether the world is an environment map.")
      .def(
          "set_camera", [](Scene& s, nb::dict d) { s.set_camera(parse_camera(d)); },
          "The render camera: a camera dict (resolution, matrices, projection, lens, shutter).")
      .def(
          "commit",
          [](Scene& s, CancelFlag* cancel) {
            nb::gil_scoped_release nogil;
            s.commit(cancel ? &cancel->flag : nullptr);
          },
          "cancel"_a = nb::none(),
          "Build what changed (BVHs, lights). cancel: a CancelFlag; once set, the build stops and "
          "Cancelled is raised (the scene is then uncommitted).")
      .def_prop_ro("embree_bytes", &Scene::embree_bytes, "Bytes Embree holds for the BVHs.")
      .def_prop_ro("memory_bytes", &Scene::memory_bytes,
                   "Bytes of the scene: meshes, instances, textures, lights and Embree's BVHs.")
      .def_prop_ro("num_triangles", &Scene::num_triangles, "Triangles over all meshes (not instanced copies).")
      .def_prop_ro(
          "num_lights", [](const Scene& s) { return s.lights().size(); },
          "Lights after commit(), emissive triangles included.")
      .def_prop_ro("bad_vertices", &Scene::bad_vertices, "Vertices dropped as non-finite.")
      .def_prop_ro("bad_triangles", &Scene::bad_triangles,
                   "Triangles dropped: out-of-range or bad-vertex indices, or degenerate.")
      .def_ro("build_seconds", &Scene::build_seconds, "Seconds the last commit() took.")
      .def_prop_ro(
          "bounds",
          [](const Scene& s) {
            Vec3 a = s.bounds_min(), b = s.bounds_max();
            return std::vector<float>{a.x, a.y, a.z, b.x, b.y, b.z};
          },
          "World bounds after commit(): [xmin, ymin, zmin, xmax, ymax, zmax].");
}

}  // namespace vxpg::binding
