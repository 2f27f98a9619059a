// Directional albedo of our GGX lobes, tabulated by integrating the same distribution the BSDFs
// sample (once, offline: microfacet_albedo_data.inc). Cycles uses such tables for two things we match:
//  - multiple-scattering energy compensation of GGX (Turquin 2019, Cycles' Multiscatter GGX):
//    f_ms = f_ss * (1 + F_ms (1 - E(mu_o)) / E(mu_o)), F_ms = F_ss E_avg / (1 - F_ss (1 - E_avg));
//  - Principled BSDF layering: the diffuse base is attenuated by 1 - (albedo of the specular layer).
#pragma once
#include <string>
#include <utility>
#include <vector>
#include "math.h"

namespace vxpg {

float ggx_albedo(float roughness, float mu);  // E(mu), F = 1, single scattering
float ggx_average_albedo(float roughness);    // E_avg = 2 int E(mu) mu dmu
float dielectric_fresnel_average(float eta);  // 2 int F(mu) mu dmu
// Albedo of a dielectric-Fresnel GGX reflection layer (with multiscatter compensation if ms).
float dielectric_specular_albedo(float roughness, float mu, float eta, bool ms);
// Albedo of the Principled specular layer with F0 tinted (tinted_fresnel), per channel:
// E_t = F0t E1 + (1 - F0t) (E_d - F0 E1) / (1 - F0), E1 = albedo with F = 1, E_d = dielectric albedo.
Color tinted_specular_albedo(const Color& tint, float roughness, float mu, float eta, bool ms);
// Rough glass (Cycles' Multiscatter GGX glass): 1 / albedo of the reflection + refraction lobe
// seen from outside (eta) or inside (the lobe's 1 / eta).
float glass_multiscatter_factor(float roughness, float mu, float eta, bool inside);
// The compensation factor applied to a single-scattering lobe (1 when roughness is 0).
Color multiscatter_factor(float roughness, float mu, const Color& F_avg);
// The named tables (E, E_avg, D_ss, F_avg, G_out, G_in): those in use, or (integrate) freshly
// integrated, ~0.3 s: for tools/gen_albedo_tables.py and the test that they agree.
std::vector<std::pair<std::string, std::vector<float>>> microfacet_albedo_tables(bool integrate);

}  // namespace vxpg
