// BSDF = a small set of weighted lobes built per shading point from a material.
// Conventions (pbrt-v4): wo, wi point away from the surface; eval returns f * |cos(wi)|;
// sample returns the Monte-Carlo weight f * |cos| / pdf. Singular (delta) lobes are only
// reachable through sample(), never through eval()/pdf().
#pragma once
#include "math.h"
#include "microfacet.h"

namespace vxpg {

enum LobeFlags : uint32_t {
  kLobeDiffuse = 1,
  kLobeGlossy = 2,
  kLobeTransmission = 4,
  kLobeSingular = 8,
};

enum class LobeKind : uint8_t {
  Lambert,         // color / pi
  CoatedDiffuse,   // Lambert under a dielectric coat: color/pi * (1 - F(cos_i)); (1 - F(cos_o)) is in color
  Conductor,       // GGX, Schlick Fresnel with F0 = color
  Glossy,          // GGX without Fresnel (Blender's Glossy BSDF), tinted by color
  CoatReflection,  // GGX with dielectric Fresnel (the specular layer of a dielectric-coated base)
  Dielectric,      // rough or smooth glass: reflection + refraction with dielectric Fresnel
};

struct Lobe {
  LobeKind kind = LobeKind::Lambert;
  Color color{1};
  float alpha = 1;
  float eta = 1.5f;
  float sel = 0;       // selection probability (normalised by Bsdf::finalize)
  Color energy{1};     // microfacet reflection: multiple-scattering compensation (microfacet_albedo.h)
  float alpha_y = -1;  // anisotropic roughness along the frame's t (-1: isotropic, = alpha)
  float ay() const { return alpha_y < 0 ? alpha : alpha_y; }
  bool singular() const {
    return kind != LobeKind::Lambert && kind != LobeKind::CoatedDiffuse && std::max(alpha, ay()) < kSingularAlpha;
  }
};

struct BsdfSample {
  Vec3 wi;          // world space
  Color weight{0};  // f * |cos| / pdf
  float pdf = 0;    // solid-angle pdf of the non-singular mixture; selection prob. for singular lobes
  uint32_t flags = 0;
  float eta = 1;  // relative IOR crossed (1 unless refracted)
};

constexpr int kMaxLobes = 8;

class Bsdf {
 public:
  Frame frame;  // shading frame; n oriented to the geometric outside
  Vec3 ng;      // geometric normal, same side as frame.n
  int n_lobes = 0;
  // Uninitialised storage, of which add() writes the first n_lobes: Lobe's defaults on all eight
  // slots cost ~4 % of a path (one Bsdf per hit; bench/results/profile.md).
  union {
    Lobe lobes[kMaxLobes];
  };
  Bsdf() {}

  void add(const Lobe& l, float sel_weight) {
    if (n_lobes >= kMaxLobes || !(sel_weight > 0) || is_black(l.color)) return;
    lobes[n_lobes] = l;
    lobes[n_lobes].sel = sel_weight;
    ++n_lobes;
  }
  void finalize() {
    float s = 0;
    for (int i = 0; i < n_lobes; ++i) s += lobes[i].sel;
    for (int i = 0; i < n_lobes; ++i) lobes[i].sel = s > 0 ? lobes[i].sel / s : 0;
  }
  bool has_non_singular() const {
    for (int i = 0; i < n_lobes; ++i)
      if (!lobes[i].singular()) return true;
    return false;
  }
  bool empty() const { return n_lobes == 0; }
  bool has_transmission() const {  // a glass lobe: guiding skips such vertices
    for (int i = 0; i < n_lobes; ++i)
      if (lobes[i].kind == LobeKind::Dielectric) return true;
    return false;
  }

  // f * |cos(wi)| and the mixture pdf of non-singular lobes (world-space directions).
  Color eval(const Vec3& wo_w, const Vec3& wi_w, float* pdf) const;
  float pdf(const Vec3& wo_w, const Vec3& wi_w) const;
  bool sample(const Vec3& wo_w, float u_lobe, Vec2 u, BsdfSample* out) const;
  // Lobe flags of a direction drawn by another technique (path guiding): lobe k with probability
  // sel_k p_k(wi) / pdf(wi), the same conditional law by which sample() labels its own draws, so
  // per-type bounce limits keep their meaning. 0 if no non-singular lobe has density at wi.
  uint32_t label(const Vec3& wo_w, const Vec3& wi_w, float u) const;
  // Sum of lobe colours: the "albedo" used for the denoising albedo pass.
  Color albedo() const;
};

// Per-lobe functions in the local frame (exposed for the sampler tests).
Color lobe_eval(const Lobe& l, const Vec3& wo, const Vec3& wi, float* pdf);
bool lobe_sample(const Lobe& l, const Vec3& wo, float u_c, Vec2 u, Vec3* wi, Color* f_cos, float* pdf, uint32_t* flags,
                 float* eta);

}  // namespace vxpg
