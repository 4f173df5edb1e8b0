#pragma once
// A specimen prepared to a target state after confinement (docs/densities.md): the porosity after
// the servo confinement, or the relative density Dr = (e_max - e) / (e_max - e_min) through the
// gradation's limits. The control is the ball-ball friction during both the generation and the
// confinement (preparation.friction = consolidation.friction = f, the practice of `dem densities`:
// f = 0 packs densest, f = 1 loosest). The porosity after confinement grows with f, steeply near 0
// and slowly near 1, close to linearly in sqrt(f): the search brackets the target between f = 0
// and f = 1 and closes in by the Illinois variant of regula falsi on x = sqrt(f), one confinement
// an evaluation, until the porosity is within the tolerance or the confinements run out (then the
// closest is kept and the case says it missed).
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "case_config.hpp"

namespace gs {

struct TargetEvaluation {
  double friction = 0.0;  ///< preparation.friction = consolidation.friction [-]
  double porosity = 0.0;  ///< after confinement [-]
};

struct TargetSearch {
  double porosity_target = 0.0;  ///< [-]
  double friction = 0.0;         ///< the friction kept [-]
  double porosity = 0.0;         ///< its porosity after confinement [-]
  bool reached = false;          ///< |porosity - porosity_target| <= tolerance
  /// The seed's reach: the porosity after confinement at friction 0 and at friction 1 [-].
  double reach_low = 0.0, reach_high = 0.0;
  std::vector<TargetEvaluation> evaluations;  ///< in the order made
};

/// The search of a target (t.any()): `confine(f)` confines the case's specimen at friction f and
/// returns its porosity after confinement.
TargetSearch search_target_friction(const DensityTarget& t,
                                    const std::function<double(double)>& confine);

/// The case with its preparation and consolidation at friction f (the target's control), without
/// the target (the limits stay).
CaseConfig with_target_friction(const CaseConfig& c, double friction);

/// summary.json's `preparation_target` record of a search.
nlohmann::json target_record(const DensityTarget& t, const TargetSearch& s);

/// target_search.csv: a row per confinement of the search.
std::string target_search_csv(const DensityTarget& t, const TargetSearch& s);

/// The line `dem run` prints.
std::string target_text(const DensityTarget& t, const TargetSearch& s);

}  // namespace gs
