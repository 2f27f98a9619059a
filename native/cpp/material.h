// Materials as exported from Blender node trees: a weighted list of closures per side
// (front / back, for the Geometry->Backfacing mix idiom) plus emission.
#pragma once
#include <vector>
#include "bsdf.h"

namespace vxpg {

enum class ClosureKind : uint8_t { Principled, Diffuse, Glossy, Glass };

struct Closure {
  ClosureKind kind = ClosureKind::Diffuse;
  float weight = 1;
  Color base{0.8f};
  float metallic = 0, roughness = 0.5f, ior = 1.5f, transmission = 0;
};

struct MaterialSide {
  std::vector<Closure> closures;
  Color emission{0};  // radiance emitted from this side
};

enum EmissionSampling : int { kEmitNone = 0, kEmitFront = 1, kEmitBack = 2, kEmitBoth = 3 };

struct Material {
  MaterialSide front, back;  // identical unless the material depends on Backfacing
  int emission_sampling = kEmitBoth;
  bool emissive() const { return !is_black(front.emission) || !is_black(back.emission); }
};

// Build the lobes for one side; cos_o = |shading cos| of the outgoing direction (coat Fresnel).
inline void build_bsdf(const MaterialSide& side, float cos_o, Bsdf* b) {
  b->n_lobes = 0;
  for (const Closure& c : side.closures) {
    if (!(c.weight > 0)) continue;
    float alpha = roughness_to_alpha(c.roughness);
    switch (c.kind) {
      case ClosureKind::Diffuse: {
        Lobe l{LobeKind::Lambert, c.base * c.weight, 1, 1};
        b->add(l, luminance(l.color) + 1e-4f);
        break;
      }
      case ClosureKind::Glossy: {
        Lobe l{LobeKind::Glossy, c.base * c.weight, alpha, 1};
        b->add(l, luminance(l.color) + 1e-4f);
        break;
      }
      case ClosureKind::Glass: {
        Lobe l{LobeKind::Dielectric, c.base * c.weight, alpha, std::max(c.ior, 1.0001f)};
        b->add(l, luminance(l.color) + 1e-4f);
        break;
      }
      case ClosureKind::Principled: {
        float m = clampf(c.metallic, 0, 1), t = clampf(c.transmission, 0, 1);
        float eta = std::max(c.ior, 1.0001f);
        if (m > 0) {
          Lobe l{LobeKind::Conductor, c.base * (c.weight * m), alpha, 1};
          b->add(l, luminance(l.color) + 1e-4f);
        }
        float wd = c.weight * (1 - m);
        if (wd * t > 0) {
          Lobe l{LobeKind::Dielectric, c.base * (wd * t), alpha, eta};
          b->add(l, luminance(l.color) + 1e-4f);
        }
        float wop = wd * (1 - t);
        if (wop > 0) {
          float F = fresnel_dielectric(cos_o, eta);
          Lobe spec{LobeKind::CoatReflection, Color(wop), alpha, eta};
          b->add(spec, wop * F + 1e-4f);
          Lobe diff{LobeKind::CoatedDiffuse, c.base * (wop * (1 - F)), 1, eta};
          b->add(diff, luminance(diff.color) + 1e-4f);
        }
        break;
      }
    }
  }
  b->finalize();
}

}  // namespace vxpg
