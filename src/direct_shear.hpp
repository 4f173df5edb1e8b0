#pragma once
// One direct shear case from an empty box to the final state (docs/physics.md: The protocol,
// Measurements), as three stages run by the stage runner (stage.hpp):
//   prepare      place the disks, expand their radii to the target porosity, equilibrate
//                (preparation friction, no rolling resistance; see specimen.hpp); walls fixed;
//   consolidate  the case's friction and the consolidation's rolling coefficient
//                (consolidation.rolling_friction, default 0); the platen servo-controlled to
//                sigma_n and, with consolidation.lateral "servo" (the default), both side groups
//                to the lateral stress (default sigma_n); ends when every stress error and the
//                unbalanced-force ratio are below their tolerances for `consecutive_checks`
//                checks in a row (after min_steps), or at max_steps (recorded as not converged);
//   shear        the case's rolling coefficient on every contact from the first step; the side
//                walls stop where they stand, the upper box moves at the shear speed while the
//                platen servo holds sigma_n; ends at the shear displacement.
// The box's length and height are measured from the walls (the length at the start of shear,
// L_c, is reported); stresses, porosity and field measurements use them.
// Shear stress convention: tau = -(horizontal force of the particles on the upper box) / L_c, the
// force the actuator must apply per unit area of the nominal plane; the area-corrected value
// tau L_c / (L_c - u) is reported too. Vertical displacement: platen height change since the
// start of shearing, dilation positive.
//
// Outputs in the case folder: timeseries.csv, consolidation.csv, summary.json, circles.csv,
// porosity_profile.csv, porosity_map.csv, snapshots consolidated/peak/final (.h5 + .xdmf),
// config.resolved.json, provenance.json, timing.json (wall clock: kept apart, as it differs from
// run to run). With a specimen cache, the end states of prepare and consolidate are shared by the
// cases whose inputs up to that stage are the same (the mu_r series of one sample and seed).
//
// Resume: checkpoint.h5 (see stage.hpp); running the case again in the same folder continues
// from it, and the outputs end bitwise identical to those of a run that never stopped. A finished
// case keeps a final checkpoint marked done, so running it again only rewrites the summary.
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "case_config.hpp"
#include "stage.hpp"

namespace gs {

struct CaseRunOptions {
  std::string out_dir;
  int threads = 0;
  bool progress = true;
  std::string command_line;
  /// Wall-clock time between checkpoints (<= 0: stage ends only) [s].
  double checkpoint_interval_s = kDefaultCheckpointInterval;
  std::string specimen_cache_dir;  ///< reuse/keep stage end states here ("" : no cache)
  bool handle_signals = false;     ///< SIGINT/SIGTERM: checkpoint, then throw Interrupted
  /// Called at every progress update (stage, fraction of the stage, detail text).
  std::function<void(const std::string&, double, const std::string&)> on_status;
  /// For tests: stop (after a checkpoint) in stage `stop_stage` after `stop_advances` of its
  /// checks or rows; run_direct_shear then returns null.
  int stop_stage = -1;
  std::int64_t stop_advances = 0;
};

/// One stage of the protocol, declared once (direct_shear.cpp's table): its name (checkpoints,
/// the stage cache, status.json), its share of a case's wall time and how its own fraction maps
/// onto it (progress and ETA), whether it makes the specimen that a mu_r series shares (a study
/// starts no second case of the same specimen while one is in such a stage), and how it is
/// made for a case.
struct StageInfo {
  std::string_view name;
  double time_share;     ///< of a case's wall time [-]; the table's shares add up to 1
  double progress_gain;  ///< the share is reached at 1 / progress_gain of the stage [-]
  bool forms_specimen;   ///< its end state is the shared (cached) specimen
  std::unique_ptr<Stage> (*make)(const CaseConfig&);
};

/// The columns of timeseries.csv and consolidation.csv, in order (docs/case-format.md).
std::vector<std::string> timeseries_column_names();
std::vector<std::string> consolidation_column_names();
/// The columns of a field-measurement file (circles.csv, porosity_profile.csv, porosity_map.csv;
/// empty for another name).
std::vector<std::string> field_column_names(const std::string& file);

/// The protocol's stages in order (prepare, consolidate, shear).
const std::vector<StageInfo>& direct_shear_stage_table();
/// The stage table's stages for a case.
StageList direct_shear_stages(const CaseConfig& c);
/// The stage names joined by commas, as recorded in checkpoints.
std::string direct_shear_protocol();
/// The stage names of case `c`'s protocol (with shear.protocol: its stages, "shear_1", ...,
/// "shear").
std::string direct_shear_protocol(const CaseConfig& c);
/// The table's entry of a stage name (null: not one of the protocol's stages).
const StageInfo* find_stage_info(std::string_view name);

/// The bounds of a case's own checks (docs/case-format.md, quality).
struct QualityBounds {
  double normal_stress_error = 0.01;  ///< |mean sigma_n / target - 1| over the shear [-]
  double inertial_number = 1e-3;      ///< the quasi-static bound of I (GDR MiDi 2004) [-]
  double drag_share = 0.05;           ///< (tau - the lower box's reaction), mean / peak tau [-]
  double peak_fraction = 0.95;   ///< the peak at or after this fraction of the displacement [-]
  double energy_balance = 0.01;  ///< |energy balance error| over the shear [-]
};
inline constexpr QualityBounds kQuality{};

/// Why a finished case is questionable (empty: it passed its checks), from its summary.json:
/// its consolidation did not converge, the servo missed its tolerance, the inertial number lies
/// above the quasi-static bound, the local damping's drag is a large share of the peak, the
/// peak lies in the last few percent of the displacement, or the energy balance does not close.
std::vector<std::string> quality_reasons(const CaseConfig& c, const nlohmann::json& summary);

/// Runs the case; returns the summary (also written to summary.json), or null when stopped on
/// request (CaseRunOptions::stop_stage).
nlohmann::json run_direct_shear(const CaseConfig& c, const CaseRunOptions& opt);

/// The prepare and consolidate stages in memory (no files), with an optional stage cache: the
/// consolidated specimen of a case, for benchmarks and tests.
std::unique_ptr<Simulation> consolidated_specimen(const CaseConfig& c, const std::string& cache_dir,
                                                  bool progress);

/// The same with the stages' records (summary.json's stages.prepare and stages.consolidate: the
/// porosity and coordination after confinement, ...), for `dem densities`.
struct ConfinedSpecimen {
  std::unique_ptr<Simulation> sim;
  nlohmann::json records;  ///< stage name -> record
};
ConfinedSpecimen confined_specimen(
    const CaseConfig& c, const std::string& cache_dir, bool progress,
    const std::function<void(const std::string&, double, const std::string&)>& on_status = {});

}  // namespace gs
