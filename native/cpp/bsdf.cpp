#include "bsdf.h"

namespace vxpg {
namespace {

inline bool same_hemisphere(const Vec3& a, const Vec3& b) { return a.z * b.z > 0; }

// Reflection-only lobes are two-sided: mirror both directions into the upper hemisphere.
inline void to_upper(Vec3* wo, Vec3* wi) {
  if (wo->z < 0) {
    wo->z = -wo->z;
    wi->z = -wi->z;
  }
}

Color microfacet_reflection_eval(const Lobe& l, Vec3 wo, Vec3 wi, float* pdf) {
  to_upper(&wo, &wi);
  *pdf = 0;
  if (wo.z <= 0 || wi.z <= 0) return Color(0);
  Vec3 wm = wo + wi;
  if (dot(wm, wm) == 0) return Color(0);
  wm = normalize(wm);
  GGX g(std::max(l.alpha, kSingularAlpha), std::max(l.ay(), kSingularAlpha));
  float D = g.D(wm), G = g.G(wo, wi), cos_om = dot(wo, wm);
  Color F;
  if (l.kind == LobeKind::Conductor) F = fresnel_schlick(l.color, cos_om);
  else if (l.kind == LobeKind::Glossy) F = l.color;
  else F = tinted_fresnel(l.color, cos_om, l.eta);
  *pdf = g.D_visible(wo, wm) / (4 * std::fabs(cos_om));
  return F * l.energy * (D * G / (4 * wo.z));
}

Color dielectric_eval(const Lobe& l, const Vec3& wo, const Vec3& wi, float* pdf) {
  *pdf = 0;
  float cos_o = wo.z, cos_i = wi.z;
  if (cos_o == 0 || cos_i == 0) return Color(0);
  bool reflect = cos_o * cos_i > 0;
  float etap = reflect ? 1.0f : (cos_o > 0 ? l.eta : 1 / l.eta);
  Vec3 wm = wi * etap + wo;
  if (dot(wm, wm) == 0) return Color(0);
  wm = normalize(wm);
  if (wm.z < 0) wm = -wm;
  if (dot(wm, wi) * cos_i < 0 || dot(wm, wo) * cos_o < 0) return Color(0);
  GGX g(l.alpha, l.ay());
  float F = fresnel_dielectric(dot(wo, wm), l.eta);
  float D = g.D(wm), G = g.G(wo, wi);
  if (reflect) {
    *pdf = g.D_visible(wo, wm) / (4 * std::fabs(dot(wo, wm))) * F;
    return l.color * l.energy * (D * G * F / (4 * std::fabs(cos_o)));
  }
  float denom = sqr(dot(wi, wm) + dot(wo, wm) / etap);
  float dwm_dwi = std::fabs(dot(wi, wm)) / denom;
  *pdf = g.D_visible(wo, wm) * dwm_dwi * (1 - F);
  // f * |cos_i| = T D G |wi.wm wo.wm| / (denom |cos_o|)
  return l.color * l.energy * ((1 - F) * D * G * std::fabs(dot(wi, wm) * dot(wo, wm)) / (denom * std::fabs(cos_o)));
}

}  // namespace

Color lobe_eval(const Lobe& l, const Vec3& wo_in, const Vec3& wi_in, float* pdf) {
  *pdf = 0;
  if (l.singular()) return Color(0);
  Vec3 wo = wo_in, wi = wi_in;
  switch (l.kind) {
    case LobeKind::Lambert:
    case LobeKind::CoatedDiffuse: {
      to_upper(&wo, &wi);
      if (wo.z <= 0 || wi.z <= 0) return Color(0);
      *pdf = cosine_hemisphere_pdf(wi.z);
      float t = l.kind == LobeKind::CoatedDiffuse ? 1 - fresnel_dielectric(wi.z, l.eta) : 1.0f;
      return l.color * (t * kInvPi * wi.z);
    }
    case LobeKind::Conductor:
    case LobeKind::Glossy:
    case LobeKind::CoatReflection: return microfacet_reflection_eval(l, wo, wi, pdf);
    case LobeKind::Dielectric: return dielectric_eval(l, wo, wi, pdf);
  }
  return Color(0);
}

bool lobe_sample(const Lobe& l, const Vec3& wo_in, float u_c, Vec2 u, Vec3* wi, Color* f_cos, float* pdf,
                 uint32_t* flags, float* eta_out) {
  *eta_out = 1;
  Vec3 wo = wo_in;
  if (wo.z == 0) return false;
  switch (l.kind) {
    case LobeKind::Lambert:
    case LobeKind::CoatedDiffuse: {
      Vec3 w = sample_cosine_hemisphere(u);
      if (wo.z < 0) w.z = -w.z;
      *wi = w;
      *flags = kLobeDiffuse;
      if (l.kind == LobeKind::Lambert) {  // lobe_eval's Lambert case, for the known hemisphere
        *pdf = cosine_hemisphere_pdf(std::fabs(w.z));
        *f_cos = l.color * *pdf;
        return *pdf > 0;
      }
      *f_cos = lobe_eval(l, wo, w, pdf);
      return *pdf > 0;
    }
    case LobeKind::Conductor:
    case LobeKind::Glossy:
    case LobeKind::CoatReflection: {
      float s = wo.z < 0 ? -1.0f : 1.0f;
      Vec3 wo_u(wo.x, wo.y, wo.z * s);
      *flags = kLobeGlossy;
      if (l.singular()) {
        Vec3 w(-wo_u.x, -wo_u.y, wo_u.z);
        Color F = l.kind == LobeKind::Conductor ? fresnel_schlick(l.color, wo_u.z)
                  : l.kind == LobeKind::Glossy  ? l.color
                                                : tinted_fresnel(l.color, wo_u.z, l.eta);
        *wi = Vec3(w.x, w.y, w.z * s);
        *f_cos = F * l.energy;
        *pdf = 1;
        *flags |= kLobeSingular;
        return true;
      }
      GGX g(l.alpha, l.ay());
      Vec3 wm = g.sample_wm(wo_u, u);
      Vec3 w = reflect(wo_u, wm);
      if (w.z <= 0) return false;
      *wi = Vec3(w.x, w.y, w.z * s);
      *f_cos = lobe_eval(l, wo, *wi, pdf);
      return *pdf > 0;
    }
    case LobeKind::Dielectric: {
      if (l.singular()) {
        float R = fresnel_dielectric(wo.z, l.eta), T = 1 - R;
        if (u_c < R) {
          *wi = Vec3(-wo.x, -wo.y, wo.z);
          *pdf = R;
          *f_cos = l.color * R;
          *flags = kLobeGlossy | kLobeSingular;
          return true;
        }
        float etap;
        Vec3 w;
        if (!refract(wo, Vec3(0, 0, 1), l.eta, &etap, &w)) return false;
        *wi = w;
        *pdf = T;
        *f_cos = l.color * T;
        *flags = kLobeTransmission | kLobeSingular;
        *eta_out = etap;
        return true;
      }
      GGX g(l.alpha, l.ay());
      Vec3 wm = g.sample_wm(wo, u);  // always in the upper hemisphere
      float R = fresnel_dielectric(dot(wo, wm), l.eta);
      Vec3 w;
      if (u_c < R) {
        w = reflect(wo, wm);
        if (!same_hemisphere(wo, w)) return false;
        *flags = kLobeGlossy;
      } else {
        float etap;
        if (!refract(wo, wm, l.eta, &etap, &w)) return false;
        if (same_hemisphere(wo, w) || w.z == 0) return false;
        *flags = kLobeTransmission;
        *eta_out = etap;
      }
      *wi = w;
      *f_cos = dielectric_eval(l, wo, w, pdf);
      return *pdf > 0;
    }
  }
  return false;
}

Color Bsdf::eval(const Vec3& wo_w, const Vec3& wi_w, float* pdf_out) const {
  if (n_lobes == 1 && lobes[0].kind == LobeKind::Lambert) {
    // The diffuse wall, the most common BSDF: lobe_eval's Lambert case from the two cosines
    // alone (no change of frame).
    const float co = dot(wo_w, frame.n), ci = dot(wi_w, frame.n);
    if (!(co * ci > 0)) {
      if (pdf_out) *pdf_out = 0;
      return Color(0);
    }
    const float p = cosine_hemisphere_pdf(std::fabs(ci));
    if (pdf_out) *pdf_out = p;
    return dot(wo_w, ng) * dot(wi_w, ng) > 0 ? lobes[0].color * p : Color(0);
  }
  Vec3 wo = frame.to_local(wo_w), wi = frame.to_local(wi_w);
  // Reject directions whose side w.r.t. the geometric normal disagrees with the shading frame
  // (shading-normal light leaks).
  bool geo_reflect = dot(wo_w, ng) * dot(wi_w, ng) > 0;
  bool sh_reflect = wo.z * wi.z > 0;
  Color f(0);
  float pdf = 0;
  for (int i = 0; i < n_lobes; ++i) {
    const Lobe& l = lobes[i];
    if (l.singular()) continue;
    float p;
    Color fl = lobe_eval(l, wo, wi, &p);
    pdf += l.sel * p;
    if (geo_reflect == sh_reflect) f += fl;
  }
  if (pdf_out) *pdf_out = pdf;
  return f;
}

float Bsdf::pdf(const Vec3& wo_w, const Vec3& wi_w) const {
  float p;
  eval(wo_w, wi_w, &p);
  return p;
}

bool Bsdf::sample(const Vec3& wo_w, float u_lobe, Vec2 u, BsdfSample* out) const {
  if (n_lobes == 0) return false;
  int k = 0;
  float cdf = 0;
  for (; k < n_lobes - 1; ++k) {
    if (u_lobe < cdf + lobes[k].sel) break;
    cdf += lobes[k].sel;
  }
  const Lobe& l = lobes[k];
  float u_c = clampf((u_lobe - cdf) / std::max(l.sel, 1e-12f), 0.0f, 0.99999994f);
  Vec3 wo = frame.to_local(wo_w), wi;
  Color f_cos;
  float pdf;
  uint32_t flags;
  float eta;
  if (!lobe_sample(l, wo, u_c, u, &wi, &f_cos, &pdf, &flags, &eta)) return false;
  Vec3 wi_w = frame.to_world(wi);
  bool geo_reflect = dot(wo_w, ng) * dot(wi_w, ng) > 0;
  if (geo_reflect != (wo.z * wi.z > 0)) return false;
  out->wi = wi_w;
  out->flags = flags;
  out->eta = eta;
  if (flags & kLobeSingular) {
    out->pdf = l.sel * pdf;
    out->weight = f_cos / (l.sel * pdf);
    return true;
  }
  if (n_lobes == 1) {  // the mixture is this lobe (sel = 1): no second evaluation
    out->pdf = pdf;
    out->weight = f_cos / pdf;
    return true;
  }
  float pdf_all;
  Color f_all = eval(wo_w, wi_w, &pdf_all);
  if (!(pdf_all > 0)) return false;
  out->pdf = pdf_all;
  out->weight = f_all / pdf_all;
  return true;
}

uint32_t Bsdf::label(const Vec3& wo_w, const Vec3& wi_w, float u) const {
  Vec3 wo = frame.to_local(wo_w), wi = frame.to_local(wi_w);
  if (n_lobes == 1 && !lobes[0].singular() && lobes[0].kind != LobeKind::Dielectric) {  // no choice to make
    if (wo.z * wi.z <= 0) return 0;
    return (lobes[0].kind == LobeKind::Lambert || lobes[0].kind == LobeKind::CoatedDiffuse) ? kLobeDiffuse
                                                                                            : kLobeGlossy;
  }
  float p[kMaxLobes], total = 0;
  for (int i = 0; i < n_lobes; ++i) {
    float pi = 0;
    if (!lobes[i].singular()) lobe_eval(lobes[i], wo, wi, &pi);
    p[i] = lobes[i].sel * pi;
    total += p[i];
  }
  if (!(total > 0)) return 0;
  float t = u * total, acc = 0;
  int k = n_lobes - 1;
  for (int i = 0; i < n_lobes; ++i) {
    acc += p[i];
    if (t < acc && p[i] > 0) {
      k = i;
      break;
    }
  }
  while (k > 0 && !(p[k] > 0)) --k;
  const Lobe& l = lobes[k];
  uint32_t f = (l.kind == LobeKind::Lambert || l.kind == LobeKind::CoatedDiffuse) ? kLobeDiffuse : kLobeGlossy;
  return wo.z * wi.z < 0 ? uint32_t(kLobeTransmission) : f;
}

Color Bsdf::albedo() const {
  Color a(0);
  for (int i = 0; i < n_lobes; ++i) a += lobes[i].color * lobes[i].energy;
  return vmin(a, Color(1));
}

}  // namespace vxpg
