#pragma once
// `dem calibrate CAL.json --results DIR`: the rolling coefficient mu_r that makes the disks match
// a lab's friction angle (docs/calibration.md).
//
// The loop: run a first design of mu_r values (default 0, 0.25, 1) at the given normal stresses
// with replicates, through the study runner (a generated study, DIR/calibration-study.json, whose
// results folder is DIR/runs: the same resume, the same Slurm job arrays); measure at each mu_r
// the target angle with its standard error (the Mohr-Coulomb angle of the envelope over every
// replicate point, envelope.hpp; or the mean peak dilatancy angle and its standard error); fit a
// monotone curve angle(mu_r) near the target; invert it; add the answer as the next mu_r; stop
// when the answer's 95 % interval is narrower than asked, or when the budget of cases cannot pay
// for another round (and the check run), and say which.
//
// The curve, and why: the response of the angle to mu_r is monotone but not linear (it rises
// steeply at small mu_r and flattens as rolling stops), so no global law is assumed. The measured
// angles are first made monotone by weighted isotonic regression (pool adjacent violators, weights
// 1 / se^2), which brackets the target between two neighbouring mu_r values; the curve is then a
// weighted least-squares polynomial through the points of that bracket and one neighbour on each
// side (a quadratic with three or more points if it is monotone over them, else a line), weights
// 1 / se_i^2, Cov = (X^T W X)^-1, scaled by chi^2 / dof when that exceeds 1 (the scatter about the
// curve is then larger than the points' errors say). The band is f(mu) -+ t se_f(mu) with
// t = t(0.975; nu), nu the smallest degrees of freedom among the points' own estimates (their se
// come from a few replicates: a normal quantile would be too narrow).
//
// The answer: mu* with f(mu*) = target; its 95 % interval, the mu_r whose band contains the
// target (an inverse prediction interval, bounded by the window and marked open there); and the
// range of mu_r over which the fitted curve lies within the lab's interval (target -+ its
// uncertainty). A target beyond the isotonic curve's values at the first design's smallest and
// largest mu_r is reported as unreachable, with that range, and nothing is extrapolated.
//
// Everything is a function of the measured points in a fixed order: the same results give the
// same choices, so running the command again after an interruption continues the same sequence.
#include <cstddef>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "envelope.hpp"

namespace gs {

/// The quantities that can be calibrated (keys of "targets").
inline const std::vector<std::string> kCalibrationQuantities = {"phi_peak_deg", "phi_residual_deg",
                                                                "psi_peak_deg"};

struct CalibrationTarget {
  std::string quantity;    ///< one of kCalibrationQuantities
  double value = 0;        ///< the lab's angle [deg]
  double uncertainty = 0;  ///< the half-width of the lab's interval [deg]
};

struct CalibrationSpec {
  std::string file;  ///< CAL.json (absolute)
  std::string name;
  nlohmann::json study;  ///< the generated study without its matrix (base, samples, options)
  std::vector<double> normal_stresses_Pa;
  int replicates = 2;
  std::vector<CalibrationTarget> targets;  ///< the first drives the refinement (phi_peak_deg)
  std::size_t budget_cases = 0;
  std::vector<double> initial;   ///< the first design's mu_r values
  double interval_width = 0.05;  ///< the widest 95 % interval of mu_r accepted
  bool check = true;             ///< run the answer's mu_r once more and compare
  std::size_t cases_per_value() const {
    return normal_stresses_Pa.size() * static_cast<std::size_t>(replicates);
  }
};

/// Reads and validates CAL.json (InputError naming file and JSON path). Relative sample library
/// paths are made absolute (the generated study lives elsewhere).
CalibrationSpec load_calibration(const std::string& path);
CalibrationSpec parse_calibration(const nlohmann::json& doc, const std::string& file);
/// The generated study file for these mu_r values (matrix rolling_friction x normal_stress).
nlohmann::json calibration_study(const CalibrationSpec& c, const std::vector<double>& mus);

/// One measured value of a quantity at one mu_r.
struct MeasuredPoint {
  double mu = 0;
  double value = NAN;  ///< [deg]
  double se = NAN;     ///< its standard error [deg]
  int dof = 0;         ///< the degrees of freedom of se
  std::size_t n = 0;   ///< the points it is made of (cases; for a fit, replicate points)
};

/// The quantity measured from the cases of one mu_r (NaN value if it cannot be: too few cases).
MeasuredPoint measure_quantity(const std::string& quantity, double mu,
                               const std::vector<EnvelopePoint>& cases);

/// A monotone curve near the target, its band, and its inversion.
struct CalibrationCurve {
  std::string model;                     ///< "quadratic" or "line"
  double lo = 0, hi = 0;                 ///< the window of mu_r it was fitted over
  double centre = 0;                     ///< mu_r about which the polynomial is written
  std::vector<double> beta;              ///< coefficients of 1, (mu - centre), (mu - centre)^2
  std::vector<std::vector<double>> cov;  ///< their covariance
  std::size_t points = 0;
  int dof = 0;       ///< points - coefficients
  double chi2 = 0;   ///< of the weighted fit
  double scale = 1;  ///< max(1, chi2 / dof): the covariance's scaling
  double t95 = 0;    ///< the band's quantile
  int t_dof = 0;     ///< its degrees of freedom
  double value(double mu) const;
  double se(double mu) const;
};

struct Inversion {
  /// found | unreachable_below | unreachable_above | unresolved (no monotone crossing found)
  std::string status;
  double target = 0, uncertainty = 0;
  double reach_low = NAN, reach_high = NAN;  ///< the isotonic values at the smallest, largest mu_r
  int direction = 1;                         ///< +1: the angle rises with mu_r, -1: falls
  std::optional<CalibrationCurve> curve;
  double mu = NAN, low = NAN, high = NAN;    ///< the answer and its 95 % interval
  bool low_open = false, high_open = false;  ///< a bound is the window's end, not the band's
  double range_low = NAN, range_high = NAN;  ///< mu_r where the curve is within target -+ u
  bool range_low_open = false, range_high_open = false;
  double width() const { return high - low; }
};

/// The inversion of one quantity's points (any order; points with a NaN value are left out).
Inversion invert_calibration(std::vector<MeasuredPoint> points, double target, double uncertainty);

/// The measurements of a runner: the cases of each mu_r asked for (every mu_r so far).
/// nullopt: the runner stopped (a failure, an interruption or a submission); `stop` says why.
struct RunnerResult {
  std::map<double, std::vector<EnvelopePoint>> cases;
  int exit_code = 0;    ///< the runner's exit code when it stopped
  std::string stopped;  ///< "" if the cases are there
};
using CalibrationRunner = std::function<RunnerResult(const std::vector<double>& mus)>;

struct CalibrationRound {
  std::vector<double> mus;  ///< the mu_r values measured so far
  std::size_t cases = 0;
  Inversion primary;
};

struct CalibrationResult {
  /// converged | budget | unreachable | unresolved | stalled | stopped
  std::string status;
  std::string message;  ///< one sentence on why it ended
  std::vector<CalibrationRound> rounds;
  std::vector<double> mus;                                   ///< every mu_r measured, in order
  std::map<std::string, std::vector<MeasuredPoint>> points;  ///< quantity -> by mu (in `mus` order)
  std::map<std::string, Inversion> answers;                  ///< quantity -> its final inversion
  std::size_t cases_used = 0;
  std::optional<double> check_mu;              ///< the check run's mu_r
  std::map<std::string, MeasuredPoint> check;  ///< quantity -> the check's measurement
  bool check_ran = false;  ///< the check's cases were run for it (else measured in a round)
  int exit_code = 0;
};

/// The calibration loop with any runner (the study runner, or a stand-in in tests).
CalibrationResult run_calibration(const CalibrationSpec& c, const CalibrationRunner& runner);

/// calibration.json, calibration_points.csv, calibration_curve.csv and CALIBRATION.md.
nlohmann::json calibration_json(const CalibrationSpec& c, const CalibrationResult& r);
std::string calibration_points_csv(const CalibrationSpec& c, const CalibrationResult& r);
std::string calibration_curve_csv(const CalibrationSpec& c, const CalibrationResult& r);
std::string calibration_report(const CalibrationSpec& c, const CalibrationResult& r);

struct CalibrateOptions {
  std::string file;
  std::string results;  ///< "" : results/<name>
  int jobs = 0, threads = 0;
  bool quiet = false;
  bool slurm = false;  ///< submit each round as a Slurm job array instead of running it
  std::string slurm_partition, slurm_time = "24:00:00";
  std::string exe, command_line;
  double max_particles = 0, max_steps = 0;
};

/// `dem calibrate`: validates, runs the loop through the study runner, writes the outputs.
int calibrate_command(const CalibrateOptions& o);

}  // namespace gs
