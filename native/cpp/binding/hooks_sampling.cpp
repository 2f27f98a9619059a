// Test hooks of the samplers the integrator uses: light selection and sampling with the pdf MIS
// reads, BSDF sampling and evaluation in a local frame, the sample pattern, MIS weights, and the
// worker-exception and decode-memory probes.
#include "binding.h"

#include <atomic>
#include <stdexcept>
#include <string>

#include "../image_io.h"
#include "../microfacet_albedo.h"
#include "../parallel.h"

namespace vxpg::binding {

namespace {

// Receiver normal of the light-sampling test hooks: empty means none (no receiver cosine).
Vec3 hook_normal(const std::vector<float>& n) {
  if (n.empty()) return Vec3(0);
  if (n.size() != 3) throw std::invalid_argument("n must be empty or 3 numbers");
  return Vec3(n[0], n[1], n[2]);
}

Bsdf test_bsdf(const nb::dict& side, const Vec3& wo) {
  Bsdf b;
  b.frame = Frame(Vec3(0, 0, 1));
  b.ng = Vec3(0, 0, 1);
  build_bsdf(parse_side(side), std::fabs(wo.z), &b, wo.z < 0);
  return b;
}

}  // namespace

void bind_scene_hooks(nb::class_<Scene>& scene) {
  scene
      // Test hooks: light sampling as the integrator does it (selection pmf included).
      .def(
          "sample_lights",
          [](const Scene& s, std::array<float, 3> p, Rows<3> u, std::vector<float> nrm) {
            size_t n = u.shape(0);
            std::vector<float> wi(3 * n), pdf(n), Le(3 * n), dist(n);
            std::vector<int32_t> delta(n), light(n);
            Vec3 P(p[0], p[1], p[2]);
            const Vec3 N = hook_normal(nrm);
            for (size_t i = 0; i < n; ++i) {
              const float* uu = u.data() + 3 * i;
              float pmf = 0;
              int li = s.light_sampler().sample(uu[0], P, N, &pmf);
              LightSample ls;
              light[i] = li;
              if (li < 0 || !sample_light(s.lights()[li], P, Vec2{uu[1], uu[2]}, &ls)) continue;
              for (int k = 0; k < 3; ++k) {
                wi[3 * i + k] = ls.wi[k];
                Le[3 * i + k] = ls.Le[k];
              }
              pdf[i] = pmf * ls.pdf;
              dist[i] = ls.dist;
              delta[i] = ls.delta;
            }
            nb::dict d;
            d["wi"] = make_array<float>({n, 3}, wi);
            d["pdf"] = make_array<float>({n}, pdf);
            d["Le"] = make_array<float>({n, 3}, Le);
            d["dist"] = make_array<float>({n}, dist);
            d["delta"] = make_array<int32_t>({n}, delta);
            d["light"] = make_array<int32_t>({n}, light);
            return d;
          },
          "p"_a, "u"_a, "n"_a = std::vector<float>(),
          "Test hook: NEE light samples from point p for uniforms u (n, 3): dict of wi, pdf (selection pmf included), "
          "Le, dist, delta and the light picked; n: receiver normal (empty: none).")
      // Selection probability of every light from (p, n) (n empty: no receiver cosine).
      .def(
          "light_selection_pmf",
          [](const Scene& s, std::array<float, 3> p, std::vector<float> nrm) {
            const Vec3 P(p[0], p[1], p[2]);
            const Vec3 N = hook_normal(nrm);
            std::vector<float> out(s.lights().size());
            for (size_t i = 0; i < out.size(); ++i) out[i] = s.light_sampler().pmf(P, N, int(i));
            return make_array<float>({out.size()}, out);
          },
          "p"_a, "n"_a = std::vector<float>(),
          "Test hook: selection probability of every light from p (n: receiver normal, empty: none).")
      // pdf with which NEE from p would have produced direction wi: the value MIS uses.
      .def(
          "light_pdf",
          [](const Scene& s, std::array<float, 3> p, Rows<3> wi, std::vector<float> nrm) {
            size_t n = wi.shape(0);
            std::vector<float> out(n, 0.0f);
            Vec3 P(p[0], p[1], p[2]);
            const Vec3 N = hook_normal(nrm);
            const auto& L = s.lights();
            for (size_t i = 0; i < n; ++i) {
              Vec3 d(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
              Hit h;
              bool hit = s.intersect(Ray{P, d}, &h);
              float tg = hit ? h.t : kInf;
              float acc = 0;
              for (int li : s.analytic_lights()) {
                float t = intersect_light(L[li], P, d);
                if (t < tg) acc += s.light_sampler().pmf(P, N, li) * light_pdf(L[li], P, d, t);
              }
              if (hit) {
                SurfacePoint sp = s.surface(h, d);
                if (sp.light >= 0) acc += s.light_sampler().pmf(P, N, sp.light) * light_pdf(L[sp.light], P, d, h.t);
              } else {
                for (int li : s.infinite_lights())
                  acc += s.light_sampler().pmf(P, N, li) * light_pdf(L[li], P, d, kInf);
              }
              out[i] = acc;
            }
            return make_array<float>({n}, out);
          },
          "p"_a, "wi"_a, "n"_a = std::vector<float>(),
          "Test hook: pdf with which NEE from p produces each direction wi (n, 3): the value MIS uses.")
      // Radiance an escaped ray in direction wi (unit) sees: every infinite light, the world texture.
      .def(
          "world_emitted",
          [](const Scene& s, Rows<3> wi) {
            size_t n = wi.shape(0);
            std::vector<float> out(3 * n, 0.0f);
            for (size_t i = 0; i < n; ++i) {
              Vec3 d(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
              Color c(0);
              for (int li : s.infinite_lights()) c += infinite_emitted(s.lights()[li], d);
              for (int k = 0; k < 3; ++k) out[3 * i + k] = c[k];
            }
            return make_array<float>({n, 3}, out);
          },
          "Test hook: radiance an escaped ray in each unit direction wi (n, 3) sees.")
      // Light selection probability of the world light (-1 without one: a black world).
      .def_prop_ro(
          "world_light_pmf",
          [](const Scene& s) {
            return s.world_light() >= 0 ? s.light_sampler().pmf(Vec3(0), Vec3(0), s.world_light()) : -1.0f;
          },
          "Test hook: selection probability of the world light (-1 without one).");
}

void bind_sampling_hooks(nb::module_& m) {
  // Test hook: a worker of parallel_for throws at item `fail_at`; the caller must get the error.
  m.def("_last_decode_peak_bytes", &last_decode_peak_bytes,
        "Test hook: the most bytes stb_image held at once during the last load_images call.");
  m.def("_parallel_for_raises", [](int threads, int fail_at) {
    nb::gil_scoped_release nogil;
    std::atomic<int> ran{0};
    parallel_for(threads, 1000, [&](size_t i) {
      if (int(i) == fail_at) throw std::runtime_error("worker failed at item " + std::to_string(i));
      ++ran;
    });
    return ran.load();
  });

  m.def(
      "_albedo_tables",
      [](bool integrate) {
        nb::gil_scoped_release nogil;
        return microfacet_albedo_tables(integrate);
      },
      "integrate"_a,
      "Test hook: the GGX albedo tables as (name, values) pairs: those compiled in, or (integrate) "
      "freshly integrated.");
  m.def(
      "mis_weight", [](float a, float b, bool balance) { return mis_weight(a, b, balance); }, "a"_a, "b"_a, "balance"_a,
      "Test hook: the MIS weight of a technique with pdf a against b (power or balance heuristic).");
  // Test hook: the first `dims` numbers of samples 0..n-1 of a pixel, as a path draws them.
  m.def(
      "path_samples",
      [](uint64_t seed, uint64_t pixel, uint32_t n, uint32_t dims, std::string pattern) {
        if (pattern != "SOBOL_BURLEY" && pattern != "RANDOM")
          throw std::invalid_argument("pattern must be 'SOBOL_BURLEY' or 'RANDOM'");
        std::vector<float> out(size_t(n) * dims);
        for (uint32_t i = 0; i < n; ++i) {
          Rng r = pattern == "RANDOM" ? Rng(seed, pixel, i) : Rng::sobol(seed, pixel, i);
          for (uint32_t d = 0; d < dims; ++d) out[size_t(i) * dims + d] = r.uniform();
        }
        return make_array<float>({size_t(n), size_t(dims)}, out);
      },
      "seed"_a, "pixel"_a, "n"_a, "dims"_a, "pattern"_a = "SOBOL_BURLEY",
      "Test hook: the first `dims` numbers of samples 0..n-1 of a pixel, as a path draws them.");

  // Sampler test hooks (local frame, z = normal).
  m.def(
      "bsdf_sample",
      [](nb::dict side, std::array<float, 3> wo_v, Rows<3> u) {
        Vec3 wo = normalize(Vec3(wo_v[0], wo_v[1], wo_v[2]));
        Bsdf b = test_bsdf(side, wo);
        size_t n = u.shape(0);
        std::vector<float> wi(3 * n), weight(3 * n), pdf(n);
        std::vector<int32_t> flags(n), ok(n);
        for (size_t i = 0; i < n; ++i) {
          const float* uu = u.data() + 3 * i;
          BsdfSample bs;
          if (!b.sample(wo, uu[0], Vec2{uu[1], uu[2]}, &bs)) continue;
          ok[i] = 1;
          for (int k = 0; k < 3; ++k) {
            wi[3 * i + k] = bs.wi[k];
            weight[3 * i + k] = bs.weight[k];
          }
          pdf[i] = bs.pdf;
          flags[i] = int32_t(bs.flags);
        }
        nb::dict d;
        d["wi"] = make_array<float>({n, 3}, wi);
        d["weight"] = make_array<float>({n, 3}, weight);
        d["pdf"] = make_array<float>({n}, pdf);
        d["flags"] = make_array<int32_t>({n}, flags);
        d["ok"] = make_array<int32_t>({n}, ok);
        return d;
      },
      "side"_a, "wo"_a, "u"_a,
      "Test hook: samples of a material side's BSDF (local frame, z = normal) for uniforms u (n, 3): wi, weight (f cos "
      "/ pdf), pdf, lobe flags, ok.");
  m.def(
      "bsdf_eval",
      [](nb::dict side, std::array<float, 3> wo_v, Rows<3> wi) {
        Vec3 wo = normalize(Vec3(wo_v[0], wo_v[1], wo_v[2]));
        Bsdf b = test_bsdf(side, wo);
        size_t n = wi.shape(0);
        std::vector<float> f(3 * n), pdf(n);
        for (size_t i = 0; i < n; ++i) {
          Vec3 w(wi.data()[3 * i], wi.data()[3 * i + 1], wi.data()[3 * i + 2]);
          float p;
          Color c = b.eval(wo, w, &p);
          for (int k = 0; k < 3; ++k) f[3 * i + k] = c[k];
          pdf[i] = p;
        }
        nb::dict d;
        d["f"] = make_array<float>({n, 3}, f);
        d["pdf"] = make_array<float>({n}, pdf);
        return d;
      },
      "side"_a, "wo"_a, "wi"_a, "Test hook: f cos and pdf of a material side's BSDF for each wi (local frame).");
}

}  // namespace vxpg::binding
