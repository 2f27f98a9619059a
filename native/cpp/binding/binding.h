// The Python binding (nanobind), split by concern: parse.cpp and settings.cpp turn the add-on's
// dicts into core structs; scene.cpp, renderer.cpp and interactive.cpp bind the three classes;
// graph_modes.cpp reports the shader graph's mode table;
// hooks_*.cpp expose samplers to the tests; module.cpp puts them together. Arrays come in through
// the buffer protocol and dicts describe materials, lights and the camera, so the Python exporter
// stays free of native types.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <atomic>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "../cancel.h"
#include "../renderer.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace vxpg::binding {

template <typename T>
using Arr = nb::ndarray<const T, nb::c_contig, nb::device::cpu>;
// (n, C) float32 rows: nanobind checks the shape, so the hooks may index C per row.
template <int C>
using Rows = nb::ndarray<const float, nb::shape<-1, C>, nb::c_contig, nb::device::cpu>;

// nb::cast with the key in the error: a bare nb::cast_error reads "std::bad_cast" in Python.
template <typename T>
T as(nb::handle h, const char* key, const char* expected) {
  try {
    return nb::cast<T>(h);
  } catch (const nb::cast_error&) {
    throw std::invalid_argument(std::string("'") + key + "' must be " + expected + ", not " +
                                nb::cast<std::string>(nb::str(h.type().attr("__name__"))));
  }
}

inline float get_f(const nb::dict& d, const char* k, float def) {
  return d.contains(k) ? as<float>(d[k], k, "a number") : def;
}
inline int get_i(const nb::dict& d, const char* k, int def) {
  return d.contains(k) ? as<int>(d[k], k, "an integer") : def;
}
inline Vec3 get_v(const nb::dict& d, const char* k, Vec3 def) {
  if (!d.contains(k)) return def;
  nb::sequence s = as<nb::sequence>(d[k], k, "3 numbers");
  if (nb::len(s) < 3) throw std::invalid_argument(std::string("expected 3 values for '") + k + "'");
  return Vec3(as<float>(s[0], k, "3 numbers"), as<float>(s[1], k, "3 numbers"), as<float>(s[2], k, "3 numbers"));
}
inline void get_m4(const nb::dict& d, const char* k, float* out) {
  nb::sequence rows = as<nb::sequence>(d[k], k, "a 4x4 matrix");
  if (nb::len(rows) != 4) throw std::invalid_argument(std::string(k) + " must be 4x4");
  for (int r = 0; r < 4; ++r) {
    nb::sequence row = as<nb::sequence>(rows[r], k, "a 4x4 matrix");
    if (nb::len(row) != 4) throw std::invalid_argument(std::string(k) + " must be 4x4");
    for (int c = 0; c < 4; ++c) out[4 * r + c] = as<float>(row[c], k, "a 4x4 matrix");
  }
}

// A numpy array owning a copy of src.
template <typename T>
nb::ndarray<nb::numpy, T> make_array(std::vector<size_t> shape, const std::vector<T>& src) {
  size_t n = 1;
  for (size_t s : shape) n *= s;
  T* data = new T[n];
  std::memcpy(data, src.data(), n * sizeof(T));
  nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<T*>(p); });
  return nb::ndarray<nb::numpy, T>(data, shape.size(), shape.data(), owner);
}

// Set from any thread (Blender's Esc watcher) to stop Scene.commit and Renderer(...) set-up.
struct CancelFlag {
  std::atomic<bool> flag{false};
};

// parse.cpp
MaterialSide parse_side(const nb::dict& d);
std::shared_ptr<const ShaderGraph> parse_graph(const nb::dict& d);
Material parse_material(const nb::dict& d);
Light parse_light(const nb::dict& d);
// A render region (x, y, width, height; pixels from the bottom left) applied to cam, checked
// to lie inside its frame.
void apply_window(nb::handle window, const char* key, Camera* cam);
Camera parse_camera(const nb::dict& d);

// settings.cpp. With `defaults`, also records every key's default (what an empty dict gives).
RenderSettings parse_settings(const nb::dict& d, nb::dict* defaults = nullptr);

// One per file: the classes and the test hooks they carry.
nb::class_<Scene> bind_scene(nb::module_& m);
void bind_scene_hooks(nb::class_<Scene>& scene);
nb::class_<Renderer> bind_renderer(nb::module_& m);
void bind_guide_hooks(nb::module_& m, nb::class_<Renderer>& renderer);
void bind_interactive(nb::module_& m);
void bind_sampling_hooks(nb::module_& m);
void bind_graph_modes(nb::module_& m);

}  // namespace vxpg::binding
