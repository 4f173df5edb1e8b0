#pragma once
// One direct shear case from an empty box to the final state (SPEC sections 5-7):
//   prepare      place the disks, expand their radii to the target porosity, equilibrate
//                (preparation friction, no rolling resistance; see specimen.hpp);
//   consolidate  the case's contact parameters; the platen servo brings the normal stress to
//                sigma_n; ends when the stress error and the unbalanced-force ratio are below their
//                tolerances for `consecutive_checks` checks in a row (after min_steps), or at
//                max_steps (recorded as not converged);
//   shear        the upper box moves at the shear speed while the servo holds sigma_n; ends at
//                the shear displacement.
// Shear stress convention: tau = -(horizontal force of the particles on the upper box) / L, the
// force the actuator must apply per unit area of the nominal plane; the area-corrected value
// tau L / (L - u) is reported too. Vertical displacement: platen height change since the start
// of shearing, dilation positive.
//
// Outputs in the case folder: timeseries.csv, summary.json, circles.csv, porosity_profile.csv,
// porosity_map.csv, snapshots consolidated/peak/final (.h5 + .xdmf), config.resolved.json,
// provenance.json.
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "case_config.hpp"

namespace gs {

/// The state became unphysical (NaN, runaway speeds, particles out of the box).
class UnphysicalState : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct CaseRunOptions {
  std::string out_dir;
  int threads = 0;
  bool progress = true;
  std::string command_line;
};

/// Runs the case; returns the summary (also written to summary.json).
nlohmann::json run_direct_shear(const CaseConfig& c, const CaseRunOptions& opt);

}  // namespace gs
