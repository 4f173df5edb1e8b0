// The search of a target state after confinement (density_target.hpp, docs/densities.md).
#include "density_target.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "results_files.hpp"

namespace gs {

namespace {

/// The search's variable: x = sqrt(f), on which the porosity after confinement is close to linear.
double friction_of(double x) {
  return x * x;
}

}  // namespace

TargetSearch search_target_friction(const DensityTarget& t,
                                    const std::function<double(double)>& confine) {
  TargetSearch s;
  s.porosity_target = target_porosity(t);
  const int budget = std::max(2, t.max_confinements);
  // g(x) = porosity(f(x)) - target: < 0 too dense, > 0 too loose.
  auto evaluate = [&](double x) {
    const double f = friction_of(x);
    const double n = confine(f);
    s.evaluations.push_back({f, n});
    return n - s.porosity_target;
  };
  auto within = [&](double g) { return std::abs(g) <= t.tolerance; };
  // Both ends first: the seed's reach (a target beyond it keeps the nearer end).
  double a = 0.0, ga = evaluate(a);
  double b = 1.0, gb = evaluate(b);
  s.reach_low = s.evaluations[0].porosity;
  s.reach_high = s.evaluations[1].porosity;
  int side = 0;  // the end kept twice in a row (Illinois: the other end's value is halved)
  const bool bracket = ga < 0.0 && gb > 0.0 && !within(ga) && !within(gb);
  while (bracket && static_cast<int>(s.evaluations.size()) < budget) {
    // The secant through the bracket's ends, kept a little inside it.
    const double w = b - a;
    const double x = std::clamp((a * gb - b * ga) / (gb - ga), a + 0.02 * w, b - 0.02 * w);
    const double g = evaluate(x);
    if (within(g)) break;
    if (g < 0.0) {
      a = x, ga = g;
      if (side < 0) gb *= 0.5;
      side = -1;
    } else {
      b = x, gb = g;
      if (side > 0) ga *= 0.5;
      side = 1;
    }
  }
  // The closest of the evaluations (the first of equals: the order is deterministic).
  const TargetEvaluation* best = &s.evaluations.front();
  for (const TargetEvaluation& e : s.evaluations)
    if (std::abs(e.porosity - s.porosity_target) < std::abs(best->porosity - s.porosity_target))
      best = &e;
  s.friction = best->friction;
  s.porosity = best->porosity;
  s.reached = std::abs(s.porosity - s.porosity_target) <= t.tolerance;
  return s;
}

CaseConfig with_target_friction(const CaseConfig& c, double friction) {
  CaseConfig r = c;
  // A case of its own, without the target: its frictions are written to its stage cache keys
  // (a target case leaves preparation.friction out).
  r.target.porosity = r.target.relative_density = -1.0;
  r.specimen.preparation_friction = friction;
  r.consolidation.friction = friction;
  return r;
}

nlohmann::json target_record(const DensityTarget& t, const TargetSearch& s) {
  const bool by_dr = t.relative_density >= 0.0;
  nlohmann::json search = nlohmann::json::array();
  for (const TargetEvaluation& e : s.evaluations) search.push_back({e.friction, e.porosity});
  nlohmann::json r = {{"kind", by_dr ? "relative_density" : "porosity"},
                      {"value", by_dr ? t.relative_density : t.porosity},
                      {"porosity_target", s.porosity_target},
                      {"tolerance", t.tolerance},
                      {"friction", s.friction},
                      {"porosity_reached", s.porosity},
                      {"reached", s.reached},
                      {"confinements", s.evaluations.size()},
                      {"reach", {s.reach_low, s.reach_high}},
                      {"search", search}};
  if (t.has_limits()) r["relative_density_reached"] = relative_density_of(t, s.porosity);
  return r;
}

std::string target_search_csv(const DensityTarget& t, const TargetSearch& s) {
  std::string csv = "confinement,friction,porosity,void_ratio,relative_density,kept\n";
  for (std::size_t k = 0; k < s.evaluations.size(); ++k) {
    const TargetEvaluation& e = s.evaluations[k];
    csv += fmt::format("{},{},{},{},{},{}\n", k + 1, csv_number(e.friction), csv_number(e.porosity),
                       csv_number(e.porosity / (1.0 - e.porosity)),
                       t.has_limits() ? csv_number(relative_density_of(t, e.porosity)) : "",
                       e.friction == s.friction && e.porosity == s.porosity ? "true" : "false");
  }
  return csv;
}

std::string target_text(const DensityTarget& t, const TargetSearch& s) {
  std::string what = t.relative_density >= 0.0
                         ? fmt::format("relative density {:.3f} (porosity {:.4f})",
                                       t.relative_density, s.porosity_target)
                         : fmt::format("porosity {:.4f}", s.porosity_target);
  std::string got = fmt::format("porosity {:.4f}", s.porosity);
  if (t.has_limits()) got += fmt::format(", Dr {:.3f}", relative_density_of(t, s.porosity));
  return fmt::format("target {} after confinement {}: friction {:.4g}, {} ({} confinements{})",
                     what, s.reached ? "reached" : "MISSED", s.friction, got, s.evaluations.size(),
                     s.reached ? ""
                               : fmt::format("; this seed reaches {:.4f} to {:.4f}, tolerance {}",
                                             s.reach_low, s.reach_high, t.tolerance));
}

}  // namespace gs
