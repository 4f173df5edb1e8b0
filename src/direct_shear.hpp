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
// provenance.json, timing.json (wall clock: kept apart, as it differs from run to run).
//
// Resume: checkpoint.h5 (written atomically at each stage end and every checkpoint_interval_s)
// holds the engine state and the run's own state; running the case again in the same folder
// continues from it (the CSV files are cut back to their length at the checkpoint), and the
// outputs end bitwise identical to those of a run that never stopped. A finished case keeps a
// final checkpoint marked done, so running it again only rewrites the summary.
#include <functional>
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
  double checkpoint_interval_s =
      300;                         ///< wall-clock time between checkpoints (<= 0: stage ends only)
  std::string specimen_cache_dir;  ///< reuse/keep specimens here ("" : no cache)
  /// Called at every progress update (stage, fraction of the stage, detail text).
  std::function<void(const std::string&, double, const std::string&)> on_status;
};

/// Runs the case; returns the summary (also written to summary.json).
nlohmann::json run_direct_shear(const CaseConfig& c, const CaseRunOptions& opt);

}  // namespace gs
