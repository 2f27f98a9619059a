#include "microfacet_albedo.h"

#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include "microfacet.h"

namespace vxpg {
namespace {

constexpr int kN = 32;        // roughness x mu for E(mu)
constexpr int kD = 16;        // roughness x mu x eta for the dielectric layer
constexpr int kSamples = 16;  // per axis (stratified VNDF samples: 256 per cell)

struct Tables {
  std::vector<float> E, E_avg, D_ss, F_avg;  // F_avg over z in [0, 0.9] (kF entries)
  std::vector<float> G_out, G_in;            // rough glass albedo (reflection + refraction), from outside / inside
};
constexpr int kF = 64;

inline float mu_at(int j, int n) { return std::max(1e-3f, float(j) / (n - 1)); }
inline float eta_at(int k) {  // Cycles' parametrisation z = sqrt(|eta - 1| / (eta + 1)), z in [0, 0.9]
  float z = 0.9f * float(k) / (kD - 1), z2 = z * z;
  return (1 + z2) / (1 - z2);
}

// Cycles' table coordinate for the IOR, scaled to [0, 1] over our z range [0, 0.9].
inline float eta_coordinate(float eta) { return std::sqrt(std::fabs(eta - 1) / (eta + 1)) / 0.9f; }

// Mean over stratified visible-normal samples of weight(g, wo, wm): the albedo estimators below.
template <class Weight>
float vndf_mean(float alpha, float mu, Weight weight) {
  GGX g(alpha);
  Vec3 wo(safe_sqrt(1 - mu * mu), 0, mu);
  double sum = 0;
  for (int a = 0; a < kSamples; ++a)
    for (int b = 0; b < kSamples; ++b) {
      Vec2 u{(a + 0.5f) / kSamples, (b + 0.5f) / kSamples};
      sum += weight(g, wo, g.sample_wm(wo, u));
    }
  return float(sum / (kSamples * kSamples));
}

// 2 int f(mu) mu dmu by midpoint quadrature with m points (cosine-weighted hemispherical average).
template <class F>
float cosine_average(int m, F f) {
  double sum = 0;
  for (int j = 0; j < m; ++j) {
    float mu = (j + 0.5f) / m;
    sum += 2 * f(mu) * mu / m;
  }
  return float(sum);
}

// Single-scattering albedo of GGX reflection, with dielectric Fresnel F(cos wo.wm) or F = 1.
float albedo(float rough, float mu, float eta, bool fresnel) {
  float alpha = roughness_to_alpha(rough);
  if (alpha < kSingularAlpha) return fresnel ? fresnel_dielectric(mu, eta) : 1.0f;
  return vndf_mean(alpha, mu, [&](const GGX& g, const Vec3& wo, const Vec3& wm) {
    Vec3 wi = reflect(wo, wm);
    if (wi.z <= 0) return 0.0f;
    float w = g.G(wo, wi) / g.G1(wo);  // f cos / pdf of VNDF sampling, F = 1
    return fresnel ? w * fresnel_dielectric(dot(wo, wm), eta) : w;
  });
}

// Single-scattering albedo of the rough dielectric lobe (reflection and refraction, as
// bsdf.cpp evaluates them) for relative IOR eta (< 1: seen from inside).
float glass_albedo(float rough, float mu, float eta) {
  float alpha = roughness_to_alpha(rough);
  if (alpha < kSingularAlpha) return 1.0f;
  return vndf_mean(alpha, mu, [&](const GGX& g, const Vec3& wo, const Vec3& wm) {
    float F = fresnel_dielectric(dot(wo, wm), eta), w = 0;
    Vec3 wr = reflect(wo, wm), wt;
    if (wr.z > 0) w += F * g.G(wo, wr) / g.G1(wo);
    if (F < 1 && refract(wo, wm, eta, nullptr, &wt) && wt.z < 0) w += (1 - F) * g.G(wo, wt) / g.G1(wo);
    return w;
  });
}

Tables build_tables() {
  Tables t;
  {
    t.E.resize(kN * kN);
    t.E_avg.resize(kN);
    for (int i = 0; i < kN; ++i) {
      float r = float(i) / (kN - 1);
      for (int j = 0; j < kN; ++j) t.E[i * kN + j] = albedo(r, mu_at(j, kN), 1, false);
      t.E_avg[i] = cosine_average(64, [&](float mu) { return albedo(r, mu, 1, false); });
    }
    t.F_avg.resize(kF);
    for (int k = 0; k < kF; ++k) {
      float z = 0.9f * float(k) / (kF - 1), z2 = z * z, eta = (1 + z2) / (1 - z2);
      t.F_avg[k] = cosine_average(128, [&](float mu) { return fresnel_dielectric(mu, eta); });
    }
    t.D_ss.resize(kD * kD * kD);
    for (int i = 0; i < kD; ++i)
      for (int j = 0; j < kD; ++j)
        for (int k = 0; k < kD; ++k)
          t.D_ss[(i * kD + j) * kD + k] = albedo(float(i) / (kD - 1), mu_at(j, kD), eta_at(k), true);
    t.G_out.resize(kD * kD * kD);
    t.G_in.resize(kD * kD * kD);
    for (int i = 0; i < kD; ++i)
      for (int j = 0; j < kD; ++j)
        for (int k = 0; k < kD; ++k) {
          t.G_out[(i * kD + j) * kD + k] = glass_albedo(float(i) / (kD - 1), mu_at(j, kD), eta_at(k));
          t.G_in[(i * kD + j) * kD + k] = glass_albedo(float(i) / (kD - 1), mu_at(j, kD), 1 / eta_at(k));
        }
  }
  return t;
}

// The tables in use: integrated by build_tables() when the core was last regenerated
// (tools/gen_albedo_tables.py writes microfacet_albedo_data.inc; tests/test_samplers.py checks that
// it matches a fresh integration). Integrating them here cost ~0.3 s of the first render of
// every process that shades a Principled, Glossy or Glass surface.
#include "microfacet_albedo_data.inc"

template <size_t N>
std::vector<float> table(const float (&a)[N]) {
  return std::vector<float>(a, a + N);
}
static_assert(std::size(kAlbedoE) == kN * kN && std::size(kAlbedoEAvg) == kN && std::size(kAlbedoFAvg) == kF &&
                  std::size(kAlbedoDss) == kD * kD * kD && std::size(kAlbedoGOut) == kD * kD * kD &&
                  std::size(kAlbedoGIn) == kD * kD * kD,
              "microfacet_albedo_data.inc does not match the table sizes: regenerate it");

// A function-local static: thread-safe one-time copy, then a plain guarded load per call
// (std::call_once would call pthread_once on every BSDF build).
const Tables& tables() {
  static const Tables t{table(kAlbedoE),    table(kAlbedoEAvg), table(kAlbedoDss),
                        table(kAlbedoFAvg), table(kAlbedoGOut), table(kAlbedoGIn)};
  return t;
}

inline float lerp1(const std::vector<float>& v, int n, float x) {
  float fx = clampf(x, 0, 1) * (n - 1);
  int i = std::min(n - 2, int(fx));
  float a = fx - i;
  return v[i] * (1 - a) + v[i + 1] * a;
}

// Trilinear lookup in a kD^3 (roughness, mu, IOR coordinate) table.
inline float lerp3(const std::vector<float>& v, float x, float y, float z) {
  float fx = clampf(x, 0, 1) * (kD - 1), fy = clampf(y, 0, 1) * (kD - 1), fz = clampf(z, 0, 1) * (kD - 1);
  int i = std::min(kD - 2, int(fx)), j = std::min(kD - 2, int(fy)), k = std::min(kD - 2, int(fz));
  float a = fx - i, b = fy - j, c = fz - k, out = 0;
  for (int di = 0; di < 2; ++di)
    for (int dj = 0; dj < 2; ++dj)
      for (int dk = 0; dk < 2; ++dk)
        out += v[((i + di) * kD + j + dj) * kD + k + dk] * (di ? a : 1 - a) * (dj ? b : 1 - b) * (dk ? c : 1 - c);
  return out;
}

inline float lerp2(const std::vector<float>& v, int n, float x, float y) {
  float fx = clampf(x, 0, 1) * (n - 1), fy = clampf(y, 0, 1) * (n - 1);
  int i = std::min(n - 2, int(fx)), j = std::min(n - 2, int(fy));
  float a = fx - i, b = fy - j;
  auto at = [&](int ii, int jj) { return v[ii * n + jj]; };
  return (at(i, j) * (1 - b) + at(i, j + 1) * b) * (1 - a) + (at(i + 1, j) * (1 - b) + at(i + 1, j + 1) * b) * a;
}

}  // namespace

std::vector<std::pair<std::string, std::vector<float>>> microfacet_albedo_tables(bool integrate) {
  const Tables t = integrate ? build_tables() : tables();
  return {{"E", t.E}, {"E_avg", t.E_avg}, {"D_ss", t.D_ss}, {"F_avg", t.F_avg}, {"G_out", t.G_out}, {"G_in", t.G_in}};
}

float ggx_albedo(float roughness, float mu) { return lerp2(tables().E, kN, roughness, mu); }
float ggx_average_albedo(float roughness) { return lerp1(tables().E_avg, kN, roughness); }

float dielectric_fresnel_average(float eta) { return lerp1(tables().F_avg, kF, eta_coordinate(eta)); }

Color multiscatter_factor(float roughness, float mu, const Color& F_avg) {
  float E = std::max(1e-4f, ggx_albedo(roughness, mu)), E_avg = ggx_average_albedo(roughness);
  float missing = (1 - E) / E;
  Color out;
  for (int c = 0; c < 3; ++c) {
    float Fss = F_avg[c];
    float Fms = Fss * E_avg / std::max(1e-6f, 1 - Fss * (1 - E_avg));
    out[c] = 1 + Fms * missing;
  }
  return out;
}

float dielectric_specular_albedo(float roughness, float mu, float eta, bool ms) {
  float v = lerp3(tables().D_ss, roughness, mu, eta_coordinate(eta));
  if (ms) v *= multiscatter_factor(roughness, mu, Color(dielectric_fresnel_average(eta))).x;
  return clampf(v, 0, 1);
}

float glass_multiscatter_factor(float roughness, float mu, float eta, bool inside) {
  const Tables& t = tables();
  float E = lerp3(inside ? t.G_in : t.G_out, roughness, mu, eta_coordinate(eta));
  return 1 / std::max(E, 0.05f);
}

Color tinted_specular_albedo(const Color& tint, float roughness, float mu, float eta, bool ms) {
  float Ed = dielectric_specular_albedo(roughness, mu, eta, ms);
  if (tint.x == 1 && tint.y == 1 && tint.z == 1) return Color(Ed);
  float E1 = ggx_albedo(roughness, mu);
  if (ms) E1 = 1;  // full compensation with F = 1 restores all energy
  float F0 = sqr((eta - 1) / (eta + 1));
  Color out;
  for (int k = 0; k < 3; ++k) {
    float F0t = tint[k] * F0;
    out[k] = clampf(F0t * E1 + (1 - F0t) * (Ed - F0 * E1) / std::max(1e-6f, 1 - F0), 0, 1);
  }
  return out;
}

}  // namespace vxpg
