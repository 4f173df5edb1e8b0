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

double shear_local_damping(const CaseConfig& c) {
  return c.shear_local_damping >= 0.0 ? c.shear_local_damping : c.engine.local_damping;
}

}  // namespace gs
