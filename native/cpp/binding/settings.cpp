// The render settings dict -> RenderSettings, with unknown keys rejected by name.
#include "binding.h"

#include <initializer_list>
#include <stdexcept>
#include <string>

namespace vxpg::binding {

namespace {

// The render settings dict as parse_settings reads it: every key read is remembered, so that a
// key nobody reads (a misspelt or retired setting) is an error naming it instead of a silent
// default (pbrt-v4's ParameterDictionary::ReportUnused).
// With `defaults`, it also records every key's default (what an empty dict gives): the one place
// the defaults live, which the add-on's property defaults are tested against.
class SettingsReader {
 public:
  explicit SettingsReader(const nb::dict& d, nb::dict* defaults = nullptr) : d_(d), defaults_(defaults) {}
  bool has(const char* k) {
    read_.emplace_back(k);
    return d_.contains(k);
  }
  template <class T>
  T get(const char* k, T def) {
    if (defaults_) (*defaults_)[k] = def;
    return has(k) ? as<T>(d_[k], k,
                          std::is_same_v<T, bool>  ? "a bool"
                          : std::is_same_v<T, int> ? "an integer"
                                                   : "a number")
                  : def;
  }
  int i(const char* k, int def) { return get<int>(k, def); }
  float f(const char* k, float def) { return get<float>(k, def); }
  bool b(const char* k, bool def) { return get<bool>(k, def); }
  // An enum setting: one of `allowed`, `def` when absent.
  std::string e(const char* k, const char* def, std::initializer_list<const char*> allowed) {
    if (defaults_) (*defaults_)[k] = def;
    std::string v = has(k) ? as<std::string>(d_[k], k, "a string") : std::string(def);
    std::string names;
    for (const char* a : allowed) {
      if (v == a) return v;
      names += std::string(names.empty() ? "'" : ", '") + a + "'";
    }
    throw std::invalid_argument(std::string(k) + " must be one of " + names + ", not '" + v + "'");
  }
  // A two-valued enum setting: true for `yes`, false for `no`; `cur` is the default.
  bool choice(const char* k, bool cur, const char* yes, const char* no) {
    return e(k, cur ? yes : no, {no, yes}) == yes;
  }
  void reject_unread() const {
    for (auto item : d_) {
      std::string key = nb::cast<std::string>(nb::str(item.first));
      if (std::find(read_.begin(), read_.end(), key) == read_.end())
        throw std::invalid_argument("unknown render setting '" + key + "'");
    }
  }

 private:
  const nb::dict& d_;
  nb::dict* defaults_;
  std::vector<std::string> read_;
};

}  // namespace

RenderSettings parse_settings(const nb::dict& d, nb::dict* defaults) {
  SettingsReader r(d, defaults);
  RenderSettings s;
  s.max_bounces = r.i("max_bounces", s.max_bounces);
  s.diffuse_bounces = r.i("diffuse_bounces", s.diffuse_bounces);
  s.glossy_bounces = r.i("glossy_bounces", s.glossy_bounces);
  s.transmission_bounces = r.i("transmission_bounces", s.transmission_bounces);
  s.film_transparent = r.b("film_transparent", s.film_transparent);
  s.seed = uint64_t(r.i("seed", int(s.seed)));
  const bool random =
      r.choice("sampling_pattern", s.sampling_pattern == SamplingPattern::Random, "RANDOM", "SOBOL_BURLEY");
  s.sampling_pattern = random ? SamplingPattern::Random : SamplingPattern::SobolBurley;
  const bool throughput = r.choice("russian_roulette", s.roulette == RouletteRule::Throughput, "THROUGHPUT", "CYCLES");
  s.roulette = throughput ? RouletteRule::Throughput : RouletteRule::Cycles;
  s.roulette_depth = std::max(0, r.i("russian_roulette_depth", s.roulette_depth));
  s.filter_type = r.i("filter_type", s.filter_type);
  s.filter_width = r.f("filter_width", s.filter_width);
  GuideSettings& g = s.guide;
  g.enabled = r.b("guiding", g.enabled);
  g.resolution = r.i("guiding_resolution", g.resolution);
  g.fit_to_primary = r.b("guiding_fit_to_primary", g.fit_to_primary);
  g.fit_margin = r.f("guiding_fit_margin", g.fit_margin);
  g.superpixel_size = r.i("guiding_superpixel_size", g.superpixel_size);
  g.supervoxels = r.i("guiding_supervoxels", g.supervoxels);
  g.fuzzy = r.b("guiding_fuzzy", g.fuzzy);
  g.reference_mode = r.choice("guiding_mode", g.reference_mode, "REFERENCE", "PROGRESSIVE");
  g.second_bounce = r.b("guiding_second_bounce", g.second_bounce);
  g.balance_heuristic = r.choice("guiding_mis", g.balance_heuristic, "BALANCE", "POWER");
  g.global_only = r.b("guiding_global_only", g.global_only);
  const bool path = r.choice("guiding_estimator", g.estimator == GuideEstimator::Path, "PATH", "PAPER");
  g.estimator = path ? GuideEstimator::Path : GuideEstimator::Paper;
  g.region_size = r.i("guiding_region_size", g.region_size);
  g.bsdf_fraction = r.f("guiding_bsdf_fraction", g.bsdf_fraction);
  g.learn_bsdf_fraction = r.b("guiding_learn_bsdf_fraction", g.learn_bsdf_fraction);
  g.primary_superpixels = r.choice("guiding_primary_tables", g.primary_superpixels, "SUPERPIXEL", "REGION");
  g.adaptive = r.b("guiding_adaptive", g.adaptive);
  g.adaptive_warmup = std::max(1, r.i("guiding_adaptive_warmup", g.adaptive_warmup));
  g.adaptive_passes = std::max(2, r.i("guiding_adaptive_passes", g.adaptive_passes));
  g.adaptive_query_cost = r.f("guiding_adaptive_query_cost", g.adaptive_query_cost);
  g.adaptive_record_cost = r.f("guiding_adaptive_record_cost", g.adaptive_record_cost);
  AdaptiveSamplingSettings& a = s.adaptive;
  a.enabled = r.b("use_adaptive_sampling", a.enabled);
  a.threshold = std::max(0.0f, r.f("adaptive_threshold", a.threshold));
  a.min_samples = std::max(0, r.i("adaptive_min_samples", a.min_samples));
  r.reject_unread();
  return s;
}

}  // namespace vxpg::binding
