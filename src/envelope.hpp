#pragma once
// Strength envelopes of a study: the Mohr-Coulomb fit tau = c + sigma_n tan(phi) over the
// replicates at several normal stresses, with its 95 % intervals, and the peak dilatancy angle
// of each case, for `dem study collect` (envelope.csv, envelope_points.csv) and `dem calibrate`.
//
// The fits are ordinary least squares over the points (sigma_n, tau) of every replicate, each
// point its own observation (replicates are not averaged first, so that the scatter between
// seeds is the error estimate): with X = [1 sigma_n], beta = (c, tan phi) solves X beta ~ tau by
// Householder QR (Eigen), s^2 = RSS / (n - 2), Cov(beta) = s^2 (X^T X)^-1. The 95 % intervals are
// beta_k +- t(0.975; n - 2) se_k (Student t, statistics.hpp); the interval of phi is that of
// tan(phi) mapped through atan (a monotone map, so its coverage is the same). sigma_n is the
// case's prescribed normal stress (the servo holds it within about 1 %, see
// normal_stress_mean_error in summary.json); tau is summary.json's peak and residual shear stress
// (nominal area).
//
// The peak dilatancy angle of a case is psi = atan(max du_v/du) over its shear: the slope of the
// vertical against the shear displacement (timeseries.csv), each slope a least-squares line over
// a window of 10 % of the case's shear displacement centred on a row (windows wholly inside the
// series, at least three rows), the largest of them. Dilation is positive, so psi > 0 dilates.
//
// Everything is computed in a fixed order from the inputs: the same results give the same bits.
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

// GCC 12 reports false maybe-uninitialized warnings inside Eigen's AVX-512 kernels.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <Eigen/Dense>
#pragma GCC diagnostic pop
#include <nlohmann/json.hpp>

#include "statistics.hpp"
#include "study.hpp"

namespace gs {

/// A least-squares fit y ~ X beta with the covariance of beta.
struct LeastSquares {
  Eigen::VectorXd beta;
  Eigen::MatrixXd covariance;  ///< of beta
  std::size_t n = 0;           ///< observations
  int dof = 0;                 ///< n - parameters
  double rss = 0;              ///< residual sum of squares (weighted: chi^2)
};

/// Ordinary least squares: Cov = s^2 (X^T X)^-1 with s^2 = RSS / (n - p) (NaN for n = p).
/// X must have full column rank and at least as many rows as columns.
LeastSquares ordinary_least_squares(const Eigen::MatrixXd& X, const Eigen::VectorXd& y);
/// Weighted least squares with known standard deviations sd_i (weights 1 / sd_i^2):
/// Cov = (X^T W X)^-1, rss = chi^2 = sum ((y_i - x_i beta) / sd_i)^2.
LeastSquares weighted_least_squares(const Eigen::MatrixXd& X, const Eigen::VectorXd& y,
                                    const Eigen::VectorXd& sd);

/// tau = c + sigma_n tan(phi), fitted by ordinary least squares over points (sigma_n, tau).
struct MohrCoulomb {
  std::size_t n = 0;                                              ///< points
  std::size_t normal_stresses = 0;                                ///< distinct sigma_n among them
  int dof = 0;                                                    ///< n - 2
  double c_kPa = 0, c_se_kPa = 0, c_low_kPa = 0, c_high_kPa = 0;  ///< intercept, 95 % interval
  double tan_phi = 0, tan_phi_se = 0, cov_c_tan_phi_kPa = 0;      ///< slope and Cov(c, tan phi)
  double phi_deg = 0, phi_low_deg = 0, phi_high_deg = 0;          ///< atan of the slope, interval
  double phi_se_deg = 0;   ///< standard error of phi by the delta method: se(tan phi) / (1 + tan^2)
  double r2 = 0;           ///< 1 - RSS / TSS
  double scatter_kPa = 0;  ///< s: the standard deviation of the points about the line
  double t95 = 0;          ///< t(0.975; n - 2)
  bool fitted = false;     ///< false: every value above is NaN
};

/// The fit and its intervals (at `confidence`); not fitted (NaN values) for fewer than three
/// points or fewer than max(2, min_stresses) distinct normal stresses (the envelopes ask for 3).
MohrCoulomb fit_mohr_coulomb(const std::vector<double>& sigma_kPa,
                             const std::vector<double>& tau_kPa, double confidence = 0.95,
                             std::size_t min_stresses = 2);

/// The peak dilatancy angle of one case.
struct Dilatancy {
  double psi_deg = 0;           ///< atan of the largest windowed slope [deg]
  double at_shear_disp_mm = 0;  ///< centre of that window
  double window_mm = 0;         ///< the window's width
};

/// The fraction of a case's shear displacement over which slopes are fitted.
constexpr double kDilatancyWindowFraction = 0.1;

/// From the shear and vertical displacements of a series (mm, in row order); nullopt if no
/// window wholly inside the series holds three rows.
std::optional<Dilatancy> peak_dilatancy(const std::vector<double>& shear_mm,
                                        const std::vector<double>& vertical_mm,
                                        double window_fraction = kDilatancyWindowFraction);
/// From a case's timeseries.csv (columns shear_disp_mm and vertical_disp_mm); nullopt if the file
/// or a column is missing or the series too short.
std::optional<Dilatancy> peak_dilatancy_of_file(const std::filesystem::path& timeseries_csv);

/// One case of an envelope.
struct EnvelopePoint {
  std::string id;
  int replicate = 1;
  std::uint64_t seed = 0;
  double sigma_kPa = 0;
  double peak_kPa = NAN, residual_kPa = NAN;  ///< NaN if the summary lacks them
  double secant_peak_deg = NAN;               ///< atan(peak / sigma_n)
  std::optional<Dilatancy> dilatancy;
  /// Of a shear to the critical state (shear.until): whether the steady state held; none for a
  /// shear to a displacement.
  std::optional<bool> critical_state;
};

/// The envelope of one combination of the values of the study's other dimensions.
struct Envelope {
  std::string group;                  ///< the cell id without its normal stress part
  nlohmann::json params;              ///< dimension parameter -> value, normal stress left out
  std::vector<double> stresses_kPa;   ///< the study's normal stresses, ascending
  std::vector<EnvelopePoint> points;  ///< the cases with a summary, in case order
  std::size_t cases = 0;              ///< cases of the group in the study
  /// The residual fit: over every point, or, when the group's cases shear to the critical state,
  /// over those that reached it (phi_cs; docs/critical-state.md).
  MohrCoulomb peak, residual;
  std::size_t critical_state_cases = 0;            ///< points that sheared to the critical state
  std::size_t critical_state_reached = 0;          ///< of them, those where the steady state held
  std::vector<std::string> critical_state_missed;  ///< the ids of those that ran to the cap
  std::vector<MeanInterval> secant_peak;           ///< atan(peak / sigma_n) per normal stress [deg]
  std::vector<MeanInterval> psi;                   ///< peak dilatancy angle per normal stress [deg]
  MeanInterval psi_all;                            ///< over every case of the group [deg]
};

/// The index of the study's normal_stress dimension, or -1.
int normal_stress_dimension(const Study& s);
/// Why the study has no envelope, or "" if it has one (a normal_stress dimension with at least
/// three values).
std::string envelope_unavailable(const Study& s);

/// The summaries of the cases that are done (status.json "done" and a readable summary.json).
std::map<std::string, nlohmann::json> done_summaries(const Study& s,
                                                     const std::filesystem::path& dir);

/// The envelope of every combination of the other dimensions, in matrix order. `summaries`: the
/// done cases' summary.json by case id; the time series are read from dir/<case>/timeseries.csv.
/// `counted`: the summaries the critical-state counts are taken over (all done cases, the
/// questionable ones included, where `summaries` are those that make the fits); null: the same.
std::vector<Envelope> study_envelopes(
    const Study& s, const std::map<std::string, nlohmann::json>& summaries,
    const std::filesystem::path& dir,
    const std::map<std::string, nlohmann::json>* counted = nullptr);

/// envelope.csv (a row per group) and envelope_points.csv (a row per case), see
/// docs/study-format.md.
std::string envelope_csv(const Study& s, const std::vector<Envelope>& envelopes);
std::string envelope_points_csv(const Study& s, const std::vector<Envelope>& envelopes);

}  // namespace gs
