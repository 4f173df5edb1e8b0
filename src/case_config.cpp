#include "case_config.hpp"

namespace gs {

double lateral_stress_target(const CaseConfig& c) {
  return c.consolidation.lateral_stress > 0.0 ? c.consolidation.lateral_stress : c.normal_stress;
}

double consolidation_rolling(const CaseConfig& c) {
  return c.consolidation.rolling_from_case ? c.engine.contact.ball_ball.rolling_friction
                                           : c.consolidation.rolling_friction;
}

double consolidation_friction(const CaseConfig& c) {
  return c.consolidation.friction >= 0.0 ? c.consolidation.friction
                                         : c.engine.contact.ball_ball.friction;
}

double relative_density_of(const DensityTarget& t, double porosity) {
  const double e = porosity / (1.0 - porosity);
  return (t.e_max - e) / (t.e_max - t.e_min);
}

double target_porosity(const DensityTarget& t) {
  if (t.porosity >= 0.0) return t.porosity;
  return porosity_of_void_ratio(t.e_max - t.relative_density * (t.e_max - t.e_min));
}

double shear_local_damping(const CaseConfig& c) {
  return c.shear_local_damping >= 0.0 ? c.shear_local_damping : c.engine.local_damping;
}

}  // namespace gs
