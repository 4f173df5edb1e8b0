#pragma once
// A direct shear case (`dem run CASE.json`): the specimen, the box, the contact parameters and the
// protocol, with the paper's values (Table 1, SPEC sections 5-6) as defaults. SI units in the file
// (m, Pa, m/s, kg/m^3); gradation diameters in mm. Strict parsing: unknown keys, wrong types and
// impossible values are errors naming the file and JSON path. See docs/case-format.md; the keys,
// their bounds and units are declared once in case_schema.hpp.
#include <string>

#include <nlohmann/json.hpp>

#include "shear_box.hpp"
#include "simulation.hpp"
#include "specimen.hpp"

namespace gs {

/// How the side walls behave while the specimen is consolidated (SPEC section 6).
enum class LateralMode {
  servo,  ///< both side groups servo-controlled to lateral_stress (the paper's protocol)
  fixed   ///< the side walls stay where the specimen was generated (the first protocol)
};

struct ConsolidationParams {
  LateralMode lateral = LateralMode::servo;
  double lateral_stress = -1.0;  ///< sigma_h target of the side walls [Pa]; < 0: normal_stress
  /// Ball-ball rolling coefficient while consolidating [-]; the case's own value from the first
  /// step of shear. Ignored when rolling_from_case.
  double rolling_friction = 0.0;
  bool rolling_from_case = false;  ///< "case": the case's ball-ball rolling coefficient
  /// Ball-ball friction while consolidating [-]; < 0: the case's (contact.ball_ball.friction).
  /// The control of the specimen's density (docs/densities.md): 0 packs densest.
  double friction = -1.0;
  double stress_tolerance = 0.01;      ///< |sigma / sigma_target - 1| to end the stage [-]
  double equilibrium_ratio = 1e-3;     ///< unbalanced-force ratio to end the stage [-]
  std::int64_t check_interval = 1000;  ///< steps between checks
  std::int64_t min_steps = 20000;      ///< never shorter
  std::int64_t max_steps = 3000000;    ///< give up (recorded) after this many steps
  int consecutive_checks = 3;          ///< checks in a row that must pass
};

/// What the local damping of the shear stage acts on (docs/physics.md, local damping).
enum class DampingReference {
  absolute,  ///< the disks' velocities (PFC's local damping; the paper's)
  mean_flow  ///< the velocities relative to the shear's mean flow (the measured velocity profile)
};

/// How the platen moves during the shear (docs/case-format.md, shear).
enum class PlatenControl {
  servo,  ///< servo-held at the normal stress: the drained (constant-load) test, the paper's
  fixed   ///< held at its height after consolidation: the constant-volume test (the normal
          ///< stress is the response, its change the equivalent pore pressure)
};

/// What ends the shear stage (docs/critical-state.md).
enum class ShearEnd {
  displacement,   ///< shear_displacement reached (the paper's test)
  critical_state  ///< the steady state of SteadyStateParams holds, or shear_displacement (the cap)
};

/// The steady-state criterion of a shear to the critical state (docs/critical-state.md): over the
/// rows of the last `window` of shear displacement, least-squares lines through tau / sigma_n and
/// through the volume's measure (the platen's height under the servo; sigma_n / sigma_n at the
/// first row under constant volume) against u.
struct SteadyStateParams {
  double window = 0.001;  ///< shear displacement the lines are fitted over [m]
  /// The most the stress ratio's line may change over the window: |slope| x window [-].
  double ratio_change = 0.05;
  /// The most the volume may change: under the servo |d(dy)/du| (the dilation rate, tan psi)
  /// [-]; under constant volume |slope of sigma_n / sigma_n0| x window [-].
  double volume_change = 0.01;
};

/// Cyclic direct shear (docs/cyclic.md): the upper box goes from its start to +amplitude, back
/// through the start to -amplitude and back to the start, `cycles` times, at the shear speed.
struct CyclicParams {
  double amplitude = 0.0;  ///< [m]; 0: a monotonic shear (the paper's)
  int cycles = 1;          ///< [-]
  /// Stress-controlled instead [Pa] (> 0; amplitude then 0): the box turns where tau reaches
  /// +-stress_amplitude, a cycle ends where tau crosses 0 upwards, and shear_displacement caps
  /// |u| (docs/cyclic.md).
  double stress_amplitude = 0.0;
  bool any() const { return amplitude > 0.0 || stress_amplitude > 0.0; }
};

/// The specimen's density after confinement as the target of its preparation (docs/densities.md):
/// the ball-ball friction during both the generation and the confinement (preparation.friction and
/// consolidation.friction) is searched per seed in [0, 1] until the porosity after confinement is
/// within `tolerance` of the target; the limits (sample.void_ratio_limits, from `dem densities`)
/// give a relative density its porosity and bound what a target may ask.
struct DensityTarget {
  double porosity = -1.0;          ///< after confinement [-]; < 0: none
  double relative_density = -1.0;  ///< Dr after confinement [-]; < 0: none
  double tolerance = 0.001;        ///< |porosity reached - the target's| [-]
  int max_confinements = 10;       ///< the search's most confinements per seed [-]
  double e_min = -1.0;             ///< the gradation's densest void ratio [-]; < 0: not known
  double e_max = -1.0;             ///< its loosest [-]
  bool any() const { return porosity >= 0.0 || relative_density >= 0.0; }
  bool has_limits() const { return e_min > 0.0 && e_max > e_min; }
};

/// The porosity a case with a target after confinement generates its specimens at unless its
/// sample gives one: looser than any packing, as `dem densities` (its ends are the limits).
inline constexpr double kTargetGenerationPorosity = 0.30;

/// Porosity n = e / (1 + e) of a void ratio e.
inline double porosity_of_void_ratio(double e) {
  return e / (1.0 + e);
}
/// The relative density Dr = (e_max - e) / (e_max - e_min) of a porosity n [-].
double relative_density_of(const DensityTarget& t, double porosity);
/// The porosity after confinement a target asks for [-] (a relative density through the limits).
double target_porosity(const DensityTarget& t);

struct OutputParams {
  double interval = 1e-5;  ///< shear displacement between time-series rows [m]
  /// Shear displacement between the snapshots of the series (snapshots/, snapshots.xdmf) [m];
  /// 0: no series.
  double snapshot_interval = 0.0;
  int circle_rows = 3, circle_cols = 9;  ///< measurement circle grid [-]
  int map_nx = 90, map_ny = 40;          ///< porosity map cells [-]
  int profile_bins = 40;                 ///< porosity profile strips [-]
  double shear_band_half_width = 0.002;  ///< half width of the band around the shear plane [m]
};

struct CaseConfig {
  std::string name = "case";      ///< case id (file name stem by default)
  std::string sample = "sample";  ///< sample name
  SpecimenParams specimen{};      ///< gradation, porosity, seed, preparation
  ShearBoxGeometry box{};
  EngineParams engine{};              ///< density, contact parameters, local damping, mass scale
  double normal_stress = 150e3;       ///< sigma_n [Pa]
  double shear_speed = 0.005;         ///< upper box speed [m/s]
  double shear_displacement = 0.002;  ///< end of the test [m]
  /// The shear stage's local damping coefficient alpha [-]; < 0: the case's local_damping (the
  /// preparation and the consolidation always use the case's).
  double shear_local_damping = -1.0;
  DampingReference shear_damping_reference = DampingReference::absolute;
  PlatenControl shear_platen = PlatenControl::servo;
  ShearEnd shear_end = ShearEnd::displacement;
  SteadyStateParams steady{};  ///< of ShearEnd::critical_state
  CyclicParams cyclic{};       ///< amplitude > 0: a cyclic shear instead of a monotonic one
  /// Multi-stage loading (docs/multi-stage.md): after shearing by shear_displacement at
  /// normal_stress, the box stops, the platen servo takes the next of these normal stresses
  /// (held as the consolidation holds its stress), and the box shears on by shear_displacement,
  /// once per value [Pa]. Empty: one stage (the paper's test).
  std::vector<double> reload_stresses;
  /// Multi-stage loading: a stage ends at the first row where its peak lies this far behind (in
  /// shear displacement), or at shear_displacement [m]; 0: every stage at shear_displacement.
  double stage_end_after_peak = 0.0;
  /// shear.protocol (docs/protocol.md): the shear stages after the confinement, each an object
  /// of shear keys given over the case's own (shear_stage_case), as checked by parse_case.
  /// Empty: one shear stage from the shear keys (the paper's protocol).
  std::vector<nlohmann::json> shear_protocol;
  /// Before the box moves, it rests while the platen's servo brings sigma_n to normal_stress by
  /// the consolidation's criterion (a stage of shear.protocol after one at constant volume:
  /// docs/protocol.md).
  bool shear_reconsolidate = false;
  ConsolidationParams consolidation{};
  DensityTarget target{};         ///< the density after confinement instead of preparation.friction
  double servo_gain = 0.8;        ///< alpha_s of the platen [-]
  double servo_max_speed = 0.05;  ///< platen speed cap [m/s]
  double lateral_gain = 0.8;      ///< alpha_s of the side walls (servo confinement) [-]
  double lateral_max_speed = 0.05;  ///< side wall speed cap [m/s]
  double timestep_safety = 0.45;    ///< dt = safety * critical step [-] (docs/timestep.md)
  double max_particle_speed = 1.0;  ///< any faster particle means an unphysical state [m/s]
  OutputParams output{};
};

/// The side walls' target stress of the confinement [Pa] (lateral_stress, else normal_stress).
double lateral_stress_target(const CaseConfig& c);
/// The ball-ball rolling coefficient while consolidating [-].
double consolidation_rolling(const CaseConfig& c);
/// The ball-ball friction coefficient while consolidating [-].
double consolidation_friction(const CaseConfig& c);

/// Stage `k` of shear.protocol: the case with the stage's shear keys over its own and no
/// protocol (the case itself, as one stage, without a protocol).
CaseConfig shear_stage_case(const CaseConfig& c, std::size_t k);

CaseConfig load_case(const std::string& path);
/// `doc` is the case object; `file` names it in messages and anchors relative paths.
CaseConfig parse_case(const nlohmann::json& doc, const std::string& file,
                      const std::string& path = "");
nlohmann::json case_to_json(const CaseConfig& c);
/// case_to_json with every key that case_to_json leaves out at its default (energy_balance,
/// density_scaling_diameter, shear.local_damping, shear.damping_reference) written too: the paths
/// a study's matrix may name.
nlohmann::json case_to_json_all_keys(const CaseConfig& c);
/// The shear stage's local damping coefficient [-].
double shear_local_damping(const CaseConfig& c);

/// The case's identity (checkpoints, a study's finished cases): case_to_json with the sanity bound
/// max_particle_speed at its default. The bound only stops a run and never changes the bits of one
/// that passes it, so a case stopped by it resumes under a raised bound, and a study keeps its
/// finished cases (which passed the lower one). At the default bound the identity is
/// case_to_json itself, so checkpoints of earlier versions stay resumable.
nlohmann::json case_identity_json(const CaseConfig& c);
/// The same of a resolved case as written (config.resolved.json).
nlohmann::json case_identity_json(nlohmann::json resolved);
/// Why a case that ran as `was` (its config.resolved.json) cannot go on as `c` although its
/// identity is the same: a lower max_particle_speed cannot apply to what already ran. Empty if
/// it can go on.
std::string lowered_bound_reason(const nlohmann::json& was, const CaseConfig& c);

/// Every bound of a parsed case (the disks, the steps of each stage, the rows and bytes of its
/// outputs; input_bounds.hpp); `file` and `path` are those given to parse_case (case_bounds.cpp).
void check_case_bounds(const CaseConfig& c, const std::string& file, const std::string& path);

/// Values of a valid case that are unusual for a direct shear test on sand, one line each
/// (empty: none): a normal or lateral stress far outside soil-testing stresses (the keys are in
/// Pa), a rolling coefficient above 1, an inertial number of the shear above the quasi-static
/// bound of 1e-3 (docs/quasistatic.md). They run; the commands print the lines (`note: ...`).
std::vector<std::string> unusual_case_values(const CaseConfig& c);

/// Time step a case will use: timestep_safety x the engine's critical step of its smallest disk
/// (Dmin of the gradation) with the box walls present [s].
double estimated_case_time_step(const CaseConfig& c);

}  // namespace gs
