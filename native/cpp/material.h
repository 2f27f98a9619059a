// Materials as exported from Blender node trees: a weighted list of closures per side
// (front / back, for the Geometry->Backfacing mix idiom) plus emission. Any closure parameter,
// the emission, the shading normal and the transparency may instead refer to a node of the
// material's ShaderGraph (textures); constant materials never evaluate a graph.
#pragma once
#include <memory>
#include <vector>
#include "bsdf.h"
#include "microfacet_albedo.h"
#include "shader_graph.h"

#include <stdexcept>
#include <string>

namespace vxpg {

enum class ClosureKind : uint8_t { Principled, Diffuse, Glossy, Glass };

enum ClosureParam : int {
  kParamBase,
  kParamWeight,
  kParamRoughness,
  kParamMetallic,
  kParamIor,
  kParamTransmission,
  kParamSpecularTint,
  kParamCoatWeight,
  kParamCoatRoughness,
  kParamCoatIor,
  kParamCoatTint,
  kParamAnisotropic,
  kParamAnisoRotation,
  kParamTangent,
  kNumClosureParams
};

struct Closure {
  ClosureKind kind = ClosureKind::Diffuse;
  float weight = 1;
  Color base{0.8f};
  float metallic = 0, roughness = 0.5f, ior = 1.5f, transmission = 0;
  bool multiscatter = true;  // Cycles' Multiscatter GGX (the default) vs plain GGX
  // Principled: dielectric specular tint (scales F0), and the clear coat layer on top.
  Color specular_tint{1};
  float coat_weight = 0, coat_roughness = 0.03f, coat_ior = 1.5f;
  Color coat_tint{1};
  // Anisotropy (Principled, Glossy): along the tangent (ref[kParamTangent], or Blender's default
  // radial tangent around the object's Z), rotated by aniso_rotation turns.
  float anisotropic = 0, aniso_rotation = 0;
  int16_t ref[kNumClosureParams] = {-1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1};  // graph node or -1
};

struct MaterialSide {
  std::vector<Closure> closures;
  Color emission{0};      // radiance emitted from this side
  Color transparency{0};  // weight of Transparent BSDF closures (pass-through)
  int16_t emission_ref = -1, transparency_ref = -1, normal_ref = -1;
  // The lobes, built once, when they are the same at every shading point (constant closures whose
  // lobes do not depend on the viewing angle: Diffuse, Glossy without multiscatter); set by
  // Material::prepare(). Empty with fixed = false: built per hit.
  std::vector<Lobe> fixed_lobes;
  bool fixed = false;
};

enum EmissionSampling : int { kEmitNone = 0, kEmitFront = 1, kEmitBack = 2, kEmitBoth = 3 };

struct Material {
  MaterialSide front, back;  // identical unless the material depends on Backfacing
  int emission_sampling = kEmitBoth;
  std::shared_ptr<const ShaderGraph> graph;  // null for constant materials
  bool emissive() const {
    return !is_black(front.emission) || !is_black(back.emission) || front.emission_ref >= 0 || back.emission_ref >= 0;
  }
  bool textured_emission() const { return front.emission_ref >= 0 || back.emission_ref >= 0; }
  bool transparent() const {
    return !is_black(front.transparency) || !is_black(back.transparency) || front.transparency_ref >= 0 ||
           back.transparency_ref >= 0;
  }
  bool needs_graph() const { return graph && !graph->nodes.empty(); }
  // Pre-builds the lobes of sides that allow it (MaterialSide::fixed); the scene calls it for
  // every material it stores, so a change of closures is always seen.
  void prepare();
  // Throws std::invalid_argument when a parameter refers to a node the graph does not have
  // (shading reads the graph's values at these indices unchecked).
  void validate_refs() const {
    const int n = graph ? int(graph->nodes.size()) : 0;
    auto check = [n](int r, const char* what) {
      if (r < -1 || r >= n)
        throw std::invalid_argument(std::string("material: ") + what + " refers to node " + std::to_string(r) +
                                    " of a " + std::to_string(n) + "-node graph");
    };
    for (const MaterialSide* s : {&front, &back}) {
      for (const Closure& c : s->closures)
        for (int16_t r : c.ref) check(r, "a closure parameter");
      check(s->emission_ref, "emission");
      check(s->transparency_ref, "transparency");
      check(s->normal_ref, "normal");
    }
  }
};

// One side of a material evaluated at a shading point: constants only.
struct ShadedSide {
  // Uninitialised storage: shade_side writes the first n (Closure's defaults would clear ~1 KB
  // per shading point).
  union {
    Closure closures[kMaxLobes];
  };
  ShadedSide() {}
  int n = 0;
  Color emission{0}, transparency{0};
  bool has_normal = false;
  Vec3 normal;
};

// Resolves graph references with the node values of this shading point (vals may be null for
// constant materials).
inline void shade_side(const MaterialSide& side, const Rgba* vals, ShadedSide* out) {
  out->n = 0;
  for (const Closure& c0 : side.closures) {
    if (out->n >= kMaxLobes) break;
    Closure c = c0;
    if (vals) {
      auto fl = [&](int k, float* dst) {
        if (c.ref[k] >= 0) *dst = vals[c.ref[k]].rgb.x;
      };
      if (c.ref[kParamBase] >= 0) c.base = vmax(vals[c.ref[kParamBase]].rgb, Color(0));
      fl(kParamWeight, &c.weight);
      fl(kParamRoughness, &c.roughness);
      fl(kParamMetallic, &c.metallic);
      fl(kParamIor, &c.ior);
      fl(kParamTransmission, &c.transmission);
      fl(kParamCoatWeight, &c.coat_weight);
      fl(kParamCoatRoughness, &c.coat_roughness);
      fl(kParamCoatIor, &c.coat_ior);
      fl(kParamAnisotropic, &c.anisotropic);
      fl(kParamAnisoRotation, &c.aniso_rotation);
      if (c.ref[kParamSpecularTint] >= 0) c.specular_tint = vmax(vals[c.ref[kParamSpecularTint]].rgb, Color(0));
      if (c.ref[kParamCoatTint] >= 0) c.coat_tint = vmax(vals[c.ref[kParamCoatTint]].rgb, Color(0));
      c.roughness = clampf(c.roughness, 0, 1);
      if (!std::isfinite(c.weight)) c.weight = 0;
    }
    out->closures[out->n++] = c;
  }
  out->emission = side.emission;
  out->transparency = side.transparency;
  out->has_normal = false;
  if (vals) {
    if (side.emission_ref >= 0) out->emission = vmax(vals[side.emission_ref].rgb, Color(0));
    if (side.transparency_ref >= 0) out->transparency = vmin(vmax(vals[side.transparency_ref].rgb, Color(0)), Color(1));
    if (side.normal_ref >= 0) {
      out->normal = vals[side.normal_ref].rgb;
      out->has_normal = is_finite(out->normal) && dot(out->normal, out->normal) > 0.25f;
    }
  }
}

// Build the lobes for a list of closures; cos_o = |shading cos| of the outgoing direction (coat Fresnel).
// inside: wo is below the shading normal (inside a glass), for the glass compensation tables.
inline void build_bsdf(const Closure* closures, int n, float cos_o, Bsdf* b, bool inside = false) {
  b->n_lobes = 0;
  for (int ci = 0; ci < n; ++ci) {
    const Closure& c = closures[ci];
    if (!(c.weight > 0)) continue;
    float alpha = roughness_to_alpha(c.roughness), alpha_y = -1;
    if (c.anisotropic > 0 && (c.kind == ClosureKind::Principled || c.kind == ClosureKind::Glossy)) {
      // Cycles: aspect = sqrt(1 - 0.9 anisotropic), alpha_x = r^2 / aspect, alpha_y = r^2 aspect
      float aspect = std::sqrt(1 - 0.9f * clampf(c.anisotropic, 0, 1));
      alpha_y = alpha * aspect;
      alpha = alpha / aspect;
    }
    switch (c.kind) {
      case ClosureKind::Diffuse: {
        Lobe l{LobeKind::Lambert, c.base * c.weight, 1, 1};
        b->add(l, luminance(l.color) + 1e-4f);
        break;
      }
      case ClosureKind::Glossy: {
        Lobe l{LobeKind::Glossy, c.base * c.weight, alpha, 1};
        l.alpha_y = alpha_y;
        if (c.multiscatter) l.energy = multiscatter_factor(c.roughness, cos_o, Color(1));
        b->add(l, luminance(l.color) + 1e-4f);
        break;
      }
      case ClosureKind::Glass: {
        Lobe l{LobeKind::Dielectric, c.base * c.weight, alpha, std::max(c.ior, 1.0001f)};
        if (c.multiscatter) l.energy = Color(glass_multiscatter_factor(c.roughness, cos_o, l.eta, inside));
        b->add(l, luminance(l.color) + 1e-4f);
        break;
      }
      case ClosureKind::Principled: {
        float m = clampf(c.metallic, 0, 1), t = clampf(c.transmission, 0, 1);
        float eta = std::max(c.ior, 1.0001f);
        // Clear coat (Cycles' order: coat on top): a dielectric GGX layer whose albedo, and tint
        // absorption along the refracted path, attenuate everything below it.
        Color below(1);
        float cw = clampf(c.coat_weight, 0, 1);
        if (cw > 0) {
          float ce = std::max(c.coat_ior, 1.0001f), cr = clampf(c.coat_roughness, 0, 1);
          Lobe coat{LobeKind::CoatReflection, Color(1), roughness_to_alpha(cr), ce};
          coat.energy =
              Color(c.weight * cw) *
              (c.multiscatter ? multiscatter_factor(cr, cos_o, Color(dielectric_fresnel_average(ce))) : Color(1));
          b->add(coat, c.weight * cw * fresnel_dielectric(cos_o, ce) + 1e-4f);
          below = Color(1 - cw * dielectric_specular_albedo(cr, cos_o, ce, c.multiscatter));
          if (!(c.coat_tint.x == 1 && c.coat_tint.y == 1 && c.coat_tint.z == 1)) {
            float cos_t = safe_sqrt(1 - (1 - cos_o * cos_o) / (ce * ce));
            float depth = 1 / std::max(cos_t, 1e-4f);
            for (int k = 0; k < 3; ++k) below[k] *= 1 - cw + cw * std::pow(std::max(c.coat_tint[k], 0.0f), depth);
          }
        }
        if (m > 0) {
          // Schlick F0 = base colour; the closure weight scales the lobe through energy.
          Lobe l{LobeKind::Conductor, c.base, alpha, 1};
          l.alpha_y = alpha_y;
          Color F_avg = c.base + (Color(1) - c.base) * (1.0f / 21);
          l.energy =
              below * (c.weight * m) * (c.multiscatter ? multiscatter_factor(c.roughness, cos_o, F_avg) : Color(1));
          b->add(l, luminance(l.color * l.energy) + 1e-4f);
        }
        float wd = c.weight * (1 - m);
        if (wd * t > 0) {
          Lobe l{LobeKind::Dielectric, c.base * below * (wd * t), alpha, eta};
          if (c.multiscatter) l.energy = Color(glass_multiscatter_factor(c.roughness, cos_o, eta, inside));
          b->add(l, luminance(l.color) + 1e-4f);
        }
        float wop = wd * (1 - t);
        if (wop > 0) {
          // Cycles' Principled layering: a dielectric specular layer (F0 tinted by Specular Tint)
          // over a Lambert base attenuated by the layer's directional albedo.
          Color tint = vmax(c.specular_tint, Color(0));
          Lobe spec{LobeKind::CoatReflection, tint, alpha, eta};
          spec.alpha_y = alpha_y;
          spec.energy =
              below * wop *
              (c.multiscatter ? multiscatter_factor(c.roughness, cos_o, Color(dielectric_fresnel_average(eta)))
                              : Color(1));
          b->add(spec, wop * luminance(below) * max_comp(tinted_fresnel(tint, cos_o, eta)) + 1e-4f);
          Color E = tinted_specular_albedo(tint, c.roughness, cos_o, eta, c.multiscatter);
          Lobe diff{LobeKind::Lambert, c.base * below * (wop * (1 - max_comp(E))), 1, eta};
          b->add(diff, luminance(diff.color) + 1e-4f);
        }
        break;
      }
    }
  }
  b->finalize();
}

inline void build_bsdf(const MaterialSide& side, float cos_o, Bsdf* b, bool inside = false) {
  if (side.fixed) {  // the common diffuse wall: a copy, not a rebuild per hit
    b->n_lobes = int(side.fixed_lobes.size());
    for (int i = 0; i < b->n_lobes; ++i) b->lobes[i] = side.fixed_lobes[i];
    return;
  }
  build_bsdf(side.closures.data(), int(side.closures.size()), cos_o, b, inside);
}

inline void Material::prepare() {
  for (MaterialSide* s : {&front, &back}) {
    s->fixed = false;
    s->fixed_lobes.clear();
    if (needs_graph()) continue;  // the graph may supply closure parameters per hit
    bool fixed = true;
    for (const Closure& c : s->closures)
      fixed = fixed && (c.kind == ClosureKind::Diffuse || (c.kind == ClosureKind::Glossy && !c.multiscatter));
    if (!fixed) continue;
    Bsdf b;
    build_bsdf(s->closures.data(), int(s->closures.size()), 1.0f, &b);
    s->fixed_lobes.assign(b.lobes, b.lobes + b.n_lobes);
    s->fixed = true;
  }
}

}  // namespace vxpg
