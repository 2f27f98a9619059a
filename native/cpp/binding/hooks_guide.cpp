// Test hooks of the guide: the paper estimator's sampler at a fixed point, the PATH estimator's
// region guide and its BSDF mixture at a fixed vertex, and the box sampler. Tests compare what
// these draw against the pdfs they report (chi-square) and against the integrator's use of them.
#include "binding.h"

#include <algorithm>
#include <stdexcept>

#include "../guiding/box_sampler.h"

namespace vxpg::binding {

namespace {

// The guide of a test hook, with superpixel s (-1 = the global tables) checked.
const Guide* hook_guide(const Renderer& r, int s) {
  const Guide* g = r.guide();
  if (!g) throw std::runtime_error("guiding is off");
  if (s < -1 || s >= g->num_superpixels())
    throw std::invalid_argument("superpixel " + std::to_string(s) + " out of range");
  return g;
}

// The PATH test hooks' fixed vertex: x with facing normal n, its voxel, region table and the
// BSDF probability c of the mixture (0 when the guide alone is tested).
struct PathHookVertex {
  const Guide* guide;
  Vec3 x, n;
  int64_t own;
  int table;
  float c;
  int sp = -1;  // superpixel (primary vertex with SUPERPIXEL tables) instead of the region table
};

PathHookVertex path_hook_vertex(const Renderer& r, const std::array<float, 3>& xv, const std::array<float, 3>& nv,
                                bool mixture, int superpixel) {
  const Guide* g = r.guide();
  if (!g || !g->path_mode()) throw std::runtime_error("the PATH estimator is off");
  const RegionGuide& R = g->regions();
  PathHookVertex v{g, Vec3(xv[0], xv[1], xv[2]), normalize(Vec3(nv[0], nv[1], nv[2])), 0, -1, 0};
  v.own = g->voxel(v.x);
  if (superpixel >= 0) {  // the primary vertex with guiding_primary_tables = SUPERPIXEL
    if (!g->primary_superpixels() || !g->superpixels_ready() || superpixel >= g->num_superpixels())
      throw std::runtime_error("no superpixel tables (guiding_primary_tables = SUPERPIXEL, after a rebuild)");
    v.sp = superpixel;
    v.c = mixture ? g->settings().bsdf_fraction : 0.0f;
    return v;
  }
  v.table = R.table(R.region_key(v.x, v.n));
  v.c = !mixture ? 0.0f : v.table >= 0 ? R.bsdf_fraction(v.table) : 1.0f;
  return v;
}

}  // namespace

void bind_guide_hooks(nb::module_& m, nb::class_<Renderer>& renderer) {
  renderer
      // Test hooks for the guided sampler at a fixed shading point x (superpixel s).
      .def(
          "guide_sample",
          [](const Renderer& r, int s, std::array<float, 3> xv, Rows<5> u) {
            const Guide* g = hook_guide(r, s);
            Vec3 x(xv[0], xv[1], xv[2]);
            int64_t own = g->voxel(x);
            size_t n = u.shape(0);
            std::vector<float> wi(3 * n), pdf(n);
            std::vector<int32_t> ok(n), accepted(n);
            const Scene& sc = *r.scene_ptr();
            for (size_t i = 0; i < n; ++i) {
              const float* uu = u.data() + 5 * i;
              Vec3 w;
              int64_t target;
              float p;
              bool good = s >= 0 ? g->sample(s, x, own, uu[0], uu[1], uu[2], Vec2{uu[3], uu[4]}, &w, &target, &p)
                                 : g->sample_global(x, own, uu[1], uu[2], Vec2{uu[3], uu[4]}, &w, &target, &p);
              if (!good) continue;
              ok[i] = 1;
              for (int k = 0; k < 3; ++k) wi[3 * i + k] = w[k];
              pdf[i] = p;
              Hit h;
              if (sc.intersect(Ray{x, w, 1e-4f}, &h) && g->voxel(sc.surface(h, w).p) == target) accepted[i] = 1;
            }
            nb::dict d;
            d["wi"] = make_array<float>({n, 3}, wi);
            d["pdf"] = make_array<float>({n}, pdf);
            d["ok"] = make_array<int32_t>({n}, ok);
            d["accepted"] = make_array<int32_t>({n}, accepted);
            return d;
          },
          "superpixel"_a, "x"_a, "u"_a,
          "Test hook (paper estimator): directions from point x drawn by superpixel s's distribution (-1: the global "
          "tables) for uniforms u (n, 5): wi, pdf, ok, and whether the hit lies in the voxel aimed at.")
      .def(
          "guide_pdf",
          [](const Renderer& r, int s, std::array<float, 3> xv, Rows<3> wi) {
            const Guide* g = hook_guide(r, s);
            Vec3 x(xv[0], xv[1], xv[2]);
            int64_t own = g->voxel(x);
            size_t n = wi.shape(0);
            std::vector<float> out(n, 0.0f);
            const Scene& sc = *r.scene_ptr();
            for (size_t i = 0; i < n; ++i) {
              Vec3 w(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
              Hit h;
              if (!sc.intersect(Ray{x, w, 1e-4f}, &h)) continue;
              Vec3 y = sc.surface(h, w).p;
              out[i] = s >= 0 ? g->pdf(s, x, own, w, y) : g->pdf_global(x, own, w, y);
            }
            return make_array<float>({n}, out);
          },
          "superpixel"_a, "x"_a, "wi"_a, "Test hook (paper estimator): the guide pdf of each direction wi from x.")
      // PATH estimator test hooks at a fixed vertex x with facing normal n: the region guide alone
      // (path_guide_sample / path_guide_pdf) and its mixture with a white Lambert BSDF
      // (mixture=True: BSDF with the region's probability c, as the integrator uses it).
      .def(
          "path_guide_sample",
          [](const Renderer& r, std::array<float, 3> xv, std::array<float, 3> nv, Rows<6> u, bool mixture,
             int superpixel) {
            const PathHookVertex v = path_hook_vertex(r, xv, nv, mixture, superpixel);
            const Guide* g = v.guide;
            const RegionGuide& R = g->regions();
            const Vec3 x = v.x, n = v.n;
            const int64_t own = v.own;
            const int table = v.table;
            const float c = v.c;
            size_t m = u.shape(0);
            std::vector<float> wi(3 * m), pdf(m);
            std::vector<int32_t> ok(m), accepted(m);
            const Scene& sc = *r.scene_ptr();
            Frame fr(n);
            for (size_t i = 0; i < m; ++i) {
              const float* uu = u.data() + 6 * i;
              Vec3 w;
              int64_t target = -1;
              float p = 0;
              bool from_bsdf = uu[5] < c;
              if (from_bsdf) w = fr.to_world(sample_cosine_hemisphere(Vec2{uu[3], uu[4]}));
              else if (v.sp >= 0 ? !g->sample(v.sp, x, own, uu[0], uu[1], uu[2], Vec2{uu[3], uu[4]}, &w, &target, &p)
                                 : !R.sample(table, x, own, uu[1], uu[2], Vec2{uu[3], uu[4]}, &w, &target, &p))
                continue;
              ok[i] = 1;
              for (int k = 0; k < 3; ++k) wi[3 * i + k] = w[k];
              pdf[i] = p;
              Hit h;
              if (!sc.intersect(Ray{x, w, 1e-4f}, &h)) {
                accepted[i] = from_bsdf;
                continue;
              }
              SurfacePoint y = sc.surface(h, w);
              bool opaque = !sc.material(y.material).transparent();
              accepted[i] = from_bsdf || (opaque && g->voxel(y.p) == target);
            }
            nb::dict d;
            d["wi"] = make_array<float>({m, 3}, wi);
            d["pdf"] = make_array<float>({m}, pdf);
            d["ok"] = make_array<int32_t>({m}, ok);
            d["accepted"] = make_array<int32_t>({m}, accepted);
            d["table"] = v.sp >= 0 ? v.sp : table;
            d["c"] = c;
            return d;
          },
          "x"_a, "n"_a, "u"_a, "mixture"_a = false, "superpixel"_a = -1,
          "Test hook (PATH estimator): directions from vertex (x, n) drawn by its region table (mixture: or a white "
          "Lambert BSDF with the region's probability c) for uniforms u (n, 6).")
      .def(
          "path_guide_pdf",
          [](const Renderer& r, std::array<float, 3> xv, std::array<float, 3> nv, Rows<3> wi, bool mixture,
             int superpixel) {
            const PathHookVertex v = path_hook_vertex(r, xv, nv, mixture, superpixel);
            const Guide* g = v.guide;
            const RegionGuide& R = g->regions();
            const Vec3 x = v.x, n = v.n;
            const int64_t own = v.own;
            const int table = v.table;
            const float c = v.c;
            size_t m = wi.shape(0);
            std::vector<float> out(m, 0.0f);
            const Scene& sc = *r.scene_ptr();
            for (size_t i = 0; i < m; ++i) {
              Vec3 w(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
              float pb = std::max(0.0f, dot(w, n)) / kPi;
              float pg = 0;
              Hit h;
              if ((table >= 0 || v.sp >= 0) && sc.intersect(Ray{x, w, 1e-4f}, &h)) {
                SurfacePoint y = sc.surface(h, w);
                int64_t cell = g->voxel(y.p);
                if (!sc.material(y.material).transparent())
                  pg = v.sp >= 0 ? g->pdf_cell(v.sp, x, own, w, cell) : R.pdf(table, x, own, w, cell);
              }
              out[i] = c * pb + (1 - c) * pg;
            }
            return make_array<float>({m}, out);
          },
          "x"_a, "n"_a, "wi"_a, "mixture"_a = false, "superpixel"_a = -1,
          "Test hook (PATH estimator): the pdf path_guide_sample draws each direction wi with.")
      .def(
          "guide_superpixel",
          [](const Renderer& r, size_t pixel, float u) {
            const Camera& c = r.camera();
            if (pixel >= size_t(c.width) * size_t(c.height)) throw std::invalid_argument("pixel out of range");
            return r.guide() ? r.guide()->choose_superpixel(pixel, u) : -1;
          },
          "pixel"_a, "u"_a, "Test hook: the superpixel a path sample of `pixel` uses for uniform u.");

  m.def(
      "box_solid_angle",
      [](std::array<float, 3> lo, std::array<float, 3> hi, std::array<float, 3> x) {
        Box b{Vec3(lo[0], lo[1], lo[2]), Vec3(hi[0], hi[1], hi[2])};
        BoxFaces f = box_faces(b, Vec3(x[0], x[1], x[2]));
        return std::make_pair(f.omega, f.count);
      },
      "lo"_a, "hi"_a, "x"_a, "Test hook: solid angle of box (lo, hi) seen from x and the number of faces facing x.");
  m.def(
      "box_sample",
      [](std::array<float, 3> lo, std::array<float, 3> hi, std::array<float, 3> xv, Rows<3> u) {
        Box b{Vec3(lo[0], lo[1], lo[2]), Vec3(hi[0], hi[1], hi[2])};
        Vec3 x(xv[0], xv[1], xv[2]);
        BoxFaces f = box_faces(b, x);
        size_t n = u.shape(0);
        std::vector<float> wi(3 * n);
        std::vector<int32_t> ok(n);
        for (size_t i = 0; i < n; ++i) {
          const float* uu = u.data() + 3 * i;
          Vec3 w;
          if (!sample_box_direction(f, x, uu[0], Vec2{uu[1], uu[2]}, &w)) continue;
          ok[i] = 1;
          for (int k = 0; k < 3; ++k) wi[3 * i + k] = w[k];
        }
        nb::dict d;
        d["wi"] = make_array<float>({n, 3}, wi);
        d["ok"] = make_array<int32_t>({n}, ok);
        d["omega"] = f.omega;
        return d;
      },
      "lo"_a, "hi"_a, "x"_a, "u"_a,
      "Test hook: directions from x uniform in the box's solid angle for uniforms u (n, 3).");
  m.def(
      "box_pdf",
      [](std::array<float, 3> lo, std::array<float, 3> hi, std::array<float, 3> xv, Rows<3> wi) {
        Box b{Vec3(lo[0], lo[1], lo[2]), Vec3(hi[0], hi[1], hi[2])};
        Vec3 x(xv[0], xv[1], xv[2]);
        BoxFaces f = box_faces(b, x);
        size_t n = wi.shape(0);
        std::vector<float> out(n, 0.0f);
        for (size_t i = 0; i < n; ++i) {
          Vec3 w(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
          if (f.count > 0 && ray_hits_box(b, x, w)) out[i] = 1 / f.omega;
        }
        return make_array<float>({n}, out);
      },
      "lo"_a, "hi"_a, "x"_a, "wi"_a, "Test hook: the pdf box_sample draws each direction wi with.");
}

}  // namespace vxpg::binding
