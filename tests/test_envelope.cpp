// Strength envelopes: the Mohr-Coulomb fit and its intervals against the textbook formulas of a
// straight line's least squares, the peak dilatancy angle of hand-made series, and envelope.csv
// written by `dem study collect` on hand-written results folders.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <fmt/format.h>

#include "envelope.hpp"
#include "study.hpp"
#include "study_runner.hpp"
#include "test_support.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;
using test::kSamples;
constexpr double kDeg = 180.0 / M_PI;

/// The straight line's least squares by the textbook formulas (no matrices): slope b = Sxy / Sxx,
/// intercept a = ybar - b xbar, s^2 = RSS / (n - 2), se(b) = s / sqrt(Sxx),
/// se(a) = s sqrt(1 / n + xbar^2 / Sxx), Cov(a, b) = -xbar s^2 / Sxx, R^2 = 1 - RSS / Syy.
struct HandLine {
  double a, b, se_a, se_b, cov, s, r2;
};
HandLine hand_line(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  double sx = 0, sy = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    sx += x[k];
    sy += y[k];
  }
  const double xb = sx / n, yb = sy / n;
  double sxx = 0, sxy = 0, syy = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    sxx += (x[k] - xb) * (x[k] - xb);
    sxy += (x[k] - xb) * (y[k] - yb);
    syy += (y[k] - yb) * (y[k] - yb);
  }
  HandLine h;
  h.b = sxy / sxx;
  h.a = yb - h.b * xb;
  double rss = 0;
  for (std::size_t k = 0; k < x.size(); ++k) rss += std::pow(y[k] - h.a - h.b * x[k], 2);
  h.s = std::sqrt(rss / (n - 2));
  h.se_b = h.s / std::sqrt(sxx);
  h.se_a = h.s * std::sqrt(1.0 / n + xb * xb / sxx);
  h.cov = -xb * h.s * h.s / sxx;
  h.r2 = 1.0 - rss / syy;
  return h;
}

TEST(Envelope, MohrCoulombFitMatchesTheTextbookFormulasAndTabulatedT) {
  // Six points at three normal stresses; t(0.975; 4) = 2.776445 (tables), so that the interval
  // does not rest on the program's own quantile.
  const std::vector<double> s = {50, 50, 100, 100, 200, 200}, t = {40, 44, 70, 74, 131, 129};
  const MohrCoulomb m = fit_mohr_coulomb(s, t);
  const HandLine h = hand_line(s, t);
  ASSERT_TRUE(m.fitted);
  EXPECT_EQ(m.n, 6u);
  EXPECT_EQ(m.normal_stresses, 3u);
  EXPECT_EQ(m.dof, 4);
  // The QR solution and the formulas differ only by rounding: 1e-12 relative.
  EXPECT_NEAR(m.tan_phi, h.b, 1e-12 * h.b);
  EXPECT_NEAR(m.c_kPa, h.a, 1e-10 * std::fabs(h.a));
  EXPECT_NEAR(m.tan_phi_se, h.se_b, 1e-10 * h.se_b);
  EXPECT_NEAR(m.c_se_kPa, h.se_a, 1e-10 * h.se_a);
  EXPECT_NEAR(m.cov_c_tan_phi_kPa, h.cov, 1e-10 * std::fabs(h.cov));
  EXPECT_NEAR(m.scatter_kPa, h.s, 1e-10 * h.s);
  EXPECT_NEAR(m.r2, h.r2, 1e-12);
  EXPECT_NEAR(m.t95, 2.776445, 1e-6);
  const double tq = 2.776445105;
  EXPECT_NEAR(m.c_low_kPa, h.a - tq * h.se_a, 1e-6);
  EXPECT_NEAR(m.c_high_kPa, h.a + tq * h.se_a, 1e-6);
  EXPECT_NEAR(m.phi_deg, kDeg * std::atan(h.b), 1e-10);
  EXPECT_NEAR(m.phi_low_deg, kDeg * std::atan(h.b - tq * h.se_b), 1e-6);
  EXPECT_NEAR(m.phi_high_deg, kDeg * std::atan(h.b + tq * h.se_b), 1e-6);
  EXPECT_NEAR(m.phi_se_deg, kDeg * h.se_b / (1 + h.b * h.b), 1e-10);
  // By hand from the sums: xbar = 350/3, ybar = 244/3, Sxx = 70000/3, Sxy = 41000/3, so
  // b = 41/70 = 0.585714 (phi = 30.358 deg) and a = 244/3 - (41/70)(350/3) = 13 kPa: a check on
  // the formulas themselves.
  EXPECT_NEAR(h.b, 41.0 / 70.0, 1e-14);
  EXPECT_NEAR(h.a, 13.0, 1e-12);
  EXPECT_NEAR(m.phi_deg, 30.358115, 1e-6);
}

TEST(Envelope, NoFitWithoutEnoughPointsOrStresses) {
  EXPECT_FALSE(fit_mohr_coulomb({100, 200}, {60, 110}).fitted);          // two points
  EXPECT_FALSE(fit_mohr_coulomb({100, 100, 100}, {60, 61, 62}).fitted);  // one stress
  EXPECT_TRUE(fit_mohr_coulomb({100, 100, 200}, {60, 61, 110}).fitted);
  // The envelopes ask for three normal stresses.
  const MohrCoulomb two = fit_mohr_coulomb({100, 100, 200}, {60, 61, 110}, 0.95, 3);
  EXPECT_FALSE(two.fitted);
  EXPECT_TRUE(std::isnan(two.phi_deg));
  EXPECT_EQ(two.n, 3u);
}

TEST(Envelope, WeightedLeastSquaresWithEqualWeightsIsOrdinaryWithKnownVariance) {
  Eigen::MatrixXd X(4, 2);
  X << 1, 0, 1, 1, 1, 2, 1, 3;
  Eigen::VectorXd y(4);
  y << 1.0, 2.9, 5.1, 7.0;
  const LeastSquares o = ordinary_least_squares(X, y);
  const LeastSquares w = weighted_least_squares(X, y, Eigen::VectorXd::Constant(4, 0.5));
  EXPECT_NEAR((o.beta - w.beta).norm(), 0.0, 1e-12);
  // Cov of the weighted fit: sd^2 (X^T X)^-1; of the ordinary one: s^2 (X^T X)^-1.
  const Eigen::MatrixXd xtx_inv = (X.transpose() * X).inverse();
  EXPECT_NEAR((w.covariance - 0.25 * xtx_inv).norm(), 0.0, 1e-12);
  EXPECT_NEAR((o.covariance - o.rss / 2 * xtx_inv).norm(), 0.0, 1e-12);
  EXPECT_NEAR(w.rss, o.rss / 0.25, 1e-12);
}

/// A series of 201 rows over 2 mm: contraction at slope -0.05 to 0.3 mm, then dilation at
/// `slope` to 1.2 mm, then a slope of 0.05.
void series(double slope, std::vector<double>& u, std::vector<double>& v) {
  u.clear();
  v.clear();
  for (int k = 0; k <= 200; ++k) {
    const double x = 0.01 * k;
    const double y =
        x < 0.3 ? -0.05 * x
                : (x < 1.2 ? -0.015 + slope * (x - 0.3) : -0.015 + slope * 0.9 + 0.05 * (x - 1.2));
    u.push_back(x);
    v.push_back(y);
  }
}

TEST(Envelope, PeakDilatancyIsTheSteepestWindowedSlope) {
  std::vector<double> u, v;
  series(0.25, u, v);
  const auto d = peak_dilatancy(u, v);
  ASSERT_TRUE(d.has_value());
  // The dilating part (0.9 mm) is wider than the window (10 % of 2 mm = 0.2 mm): the slope
  // there is exact, to rounding.
  EXPECT_NEAR(d->psi_deg, kDeg * std::atan(0.25), 1e-9);
  EXPECT_NEAR(d->window_mm, 0.2, 1e-12);
  EXPECT_GE(d->at_shear_disp_mm, 0.4 - 1e-9);
  EXPECT_LE(d->at_shear_disp_mm, 1.1 + 1e-9);
  // A contracting series: the largest slope is negative, psi < 0.
  for (std::size_t k = 0; k < u.size(); ++k) v[k] = -0.02 * u[k];
  EXPECT_NEAR(peak_dilatancy(u, v)->psi_deg, kDeg * std::atan(-0.02), 1e-9);
  // Too short for a window of three rows.
  EXPECT_FALSE(peak_dilatancy({0, 1}, {0, 0.1}).has_value());
}

// --- envelope.csv on hand-written results folders ------------------------------------------------

fs::path temp_dir() {
  std::string t = (fs::temp_directory_path() / "gs-envelope-XXXXXX").string();
  if (!mkdtemp(t.data())) throw std::runtime_error("mkdtemp failed");
  return t;
}

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::map<std::string, std::string>> read_csv(const fs::path& p) {
  std::istringstream in(slurp(p));
  std::string line;
  const auto split = [](const std::string& l) {
    std::vector<std::string> out(1);
    for (char ch : l) {
      if (ch == ',')
        out.emplace_back();
      else
        out.back() += ch;
    }
    return out;
  };
  std::vector<std::map<std::string, std::string>> rows;
  std::getline(in, line);
  const auto header = split(line);
  while (std::getline(in, line)) {
    const auto v = split(line);
    std::map<std::string, std::string> row;
    for (std::size_t k = 0; k < header.size() && k < v.size(); ++k) row[header[k]] = v[k];
    row["#fields"] = std::to_string(v.size());
    row["#header"] = std::to_string(header.size());
    rows.push_back(row);
  }
  return rows;
}

double num(const std::string& text) {
  EXPECT_FALSE(text.empty());
  return text.empty() ? NAN : std::stod(text);
}

struct Folder {
  fs::path root, results, file;
};

/// A study of the coarse sand at the given rolling coefficients and normal stresses [Pa], 2
/// replicates, whose results folder is written by hand.
Folder folder(const std::vector<double>& mus, const std::vector<double>& stresses) {
  Folder f;
  f.root = temp_dir();
  f.results = f.root / "results";
  f.file = f.root / "env.json";
  const nlohmann::json j = {{"name", "env"},
                            {"samples", {{"coarse", {{"library", kSamples}, {"seed", 1}}}}},
                            {"replicates", 2},
                            {"matrix",
                             {{{"parameter", "rolling_friction"}, {"values", mus}},
                              {{"parameter", "normal_stress"}, {"values", stresses}}}}};
  write(f.file, j.dump(2));
  write(f.results / "study.json", R"({"name": "env"})");
  return f;
}

/// A done case: its peak and residual shear stress, and a series dilating at `slope`; `steady`:
/// sheared to the critical state, and whether it reached it.
void done_case(const Folder& f, const std::string& id, double peak, double residual, double slope,
               std::optional<bool> steady = std::nullopt) {
  nlohmann::json summary = {
      {"case", id}, {"peak_shear_stress_kPa", peak}, {"residual_shear_stress_kPa", residual}};
  if (steady) summary["critical_state_reached"] = *steady;
  write(f.results / id / "summary.json", summary.dump());
  write(f.results / id / "status.json", R"({"state": "done"})");
  std::vector<double> u, v;
  series(slope, u, v);
  std::string ts = "shear_disp_mm,shear_stress_kPa,vertical_disp_mm\n";
  for (std::size_t k = 0; k < u.size(); ++k) ts += fmt::format("{},{},{}\n", u[k], peak, v[k]);
  write(f.results / id / "timeseries.csv", ts);
}

int collect(const Folder& f, std::string* out) {
  StudyOptions o;
  o.study_file = f.file.string();
  o.results = f.results.string();
  testing::internal::CaptureStdout();
  const int rc = study_collect(o);
  *out = testing::internal::GetCapturedStdout();
  return rc;
}

TEST(EnvelopeCollect, EnvelopeCsvHoldsTheFitsOfEachGroupComputedByHand) {
  const Folder f = folder({0.0, 0.3}, {50000, 100000, 200000});
  // mu_r = 0: the points of the first test; mu_r = 0.3: steeper, one case still running.
  const std::vector<double> s = {50, 50, 100, 100, 200, 200}, peak = {40, 44, 70, 74, 131, 129},
                            res = {30, 31, 55, 57, 101, 104};
  const std::vector<std::string> ids = {"coarse-mur0-sn50000",  "coarse-mur0-sn50000-rep2",
                                        "coarse-mur0-sn100000", "coarse-mur0-sn100000-rep2",
                                        "coarse-mur0-sn200000", "coarse-mur0-sn200000-rep2"};
  const std::vector<double> slopes = {0.20, 0.22, 0.16, 0.18, 0.12, 0.15};
  for (std::size_t k = 0; k < ids.size(); ++k) done_case(f, ids[k], peak[k], res[k], slopes[k]);
  done_case(f, "coarse-mur0.3-sn50000", 50, 35, 0.3);
  done_case(f, "coarse-mur0.3-sn50000-rep2", 52, 36, 0.3);
  done_case(f, "coarse-mur0.3-sn100000", 90, 70, 0.3);
  done_case(f, "coarse-mur0.3-sn200000", 170, 130, 0.3);
  done_case(f, "coarse-mur0.3-sn200000-rep2", 166, 128, 0.3);
  write(f.results / "coarse-mur0.3-sn100000-rep2" / "status.json", R"({"state": "running"})");
  std::string out;
  ASSERT_EQ(collect(f, &out), 0);
  EXPECT_NE(out.find("envelope.csv (2 envelopes)"), std::string::npos) << out;

  const auto rows = read_csv(f.results / "envelope.csv");
  ASSERT_EQ(rows.size(), 2u);
  auto a = rows[0], b = rows[1];
  EXPECT_EQ(a["#fields"], a["#header"]);
  EXPECT_EQ(a["group"], "coarse-mur0");
  EXPECT_EQ(a["rolling_friction"], "0");
  EXPECT_EQ(a.count("normal_stress"), 0u);  // the fit's own dimension is not a column
  EXPECT_EQ(a["normal_stresses_kPa"], "50;100;200");
  EXPECT_EQ(a["cases"], "6");
  EXPECT_EQ(a["cases_done"], "6");
  EXPECT_EQ(b["cases_done"], "5");
  // Peak and residual envelopes against the formulas (the CSV holds shortest round-trip
  // decimals: the tolerance is the computation's rounding). t(0.975; 4) = 2.776445105.
  const double tq = 2.776445105;
  for (const auto& [q, tau] : {std::pair{"peak", peak}, std::pair{"residual", res}}) {
    const HandLine h = hand_line(s, tau);
    const std::string p = q;
    EXPECT_NEAR(num(a[p + "_phi_deg"]), kDeg * std::atan(h.b), 1e-9) << p;
    EXPECT_NEAR(num(a[p + "_phi_deg_ci95_low"]), kDeg * std::atan(h.b - tq * h.se_b), 1e-6) << p;
    EXPECT_NEAR(num(a[p + "_phi_deg_ci95_high"]), kDeg * std::atan(h.b + tq * h.se_b), 1e-6) << p;
    EXPECT_NEAR(num(a[p + "_c_kPa"]), h.a, 1e-9) << p;
    EXPECT_NEAR(num(a[p + "_c_kPa_ci95_low"]), h.a - tq * h.se_a, 1e-6) << p;
    EXPECT_NEAR(num(a[p + "_c_kPa_ci95_high"]), h.a + tq * h.se_a, 1e-6) << p;
    EXPECT_NEAR(num(a[p + "_c_kPa_se"]), h.se_a, 1e-9) << p;
    EXPECT_NEAR(num(a[p + "_tan_phi_se"]), h.se_b, 1e-12) << p;
    EXPECT_NEAR(num(a[p + "_cov_c_tan_phi_kPa"]), h.cov, 1e-10) << p;
    EXPECT_NEAR(num(a[p + "_r2"]), h.r2, 1e-12) << p;
    EXPECT_EQ(a[p + "_n"], "6");
    EXPECT_EQ(a[p + "_dof"], "4");
  }
  // mu_r = 0.3: five points (the running case left out), dof 3, t(0.975; 3) = 3.182446305.
  const HandLine hb = hand_line({50, 50, 100, 200, 200}, {50, 52, 90, 170, 166});
  EXPECT_EQ(b["peak_n"], "5");
  EXPECT_NEAR(num(b["peak_phi_deg"]), kDeg * std::atan(hb.b), 1e-9);
  EXPECT_NEAR(num(b["peak_phi_deg_ci95_high"]), kDeg * std::atan(hb.b + 3.182446305 * hb.se_b),
              1e-6);
  // The secant peak angle at each normal stress: the mean of atan(tau / sigma) over the
  // replicates, with its Student t interval (n = 2: t(0.975; 1) = 12.7062047).
  const double s1 = kDeg * std::atan(40.0 / 50), s2 = kDeg * std::atan(44.0 / 50);
  const double m = 0.5 * (s1 + s2), sd = std::fabs(s1 - s2) / std::sqrt(2.0);
  EXPECT_NEAR(num(a["phi_secant_peak_deg_sn50kPa_mean"]), m, 1e-10);
  EXPECT_NEAR(num(a["phi_secant_peak_deg_sn50kPa_sd"]), sd, 1e-10);
  EXPECT_EQ(a["phi_secant_peak_deg_sn50kPa_n"], "2");
  EXPECT_NEAR(num(a["phi_secant_peak_deg_sn50kPa_ci95_high"]), m + 12.7062047 * sd / std::sqrt(2.0),
              1e-6);
  EXPECT_EQ(b["phi_secant_peak_deg_sn100kPa_n"], "1");
  EXPECT_EQ(b["phi_secant_peak_deg_sn100kPa_ci95_low"], "");
  // The dilatancy angle: atan of each case's slope, per normal stress and over the group.
  double psum = 0;
  for (double sl : slopes) psum += kDeg * std::atan(sl);
  EXPECT_NEAR(num(a["psi_peak_deg_mean"]), psum / 6, 1e-9);
  EXPECT_EQ(a["psi_peak_deg_n"], "6");
  EXPECT_NEAR(num(a["psi_peak_deg_sn200kPa_mean"]),
              0.5 * kDeg * (std::atan(0.12) + std::atan(0.15)), 1e-9);
  EXPECT_NEAR(num(b["psi_peak_deg_mean"]), kDeg * std::atan(0.3), 1e-9);
  EXPECT_EQ(b["psi_peak_deg_sd"], "0");

  // envelope_points.csv: a row per done case with its values.
  auto pts = read_csv(f.results / "envelope_points.csv");
  ASSERT_EQ(pts.size(), 11u);
  EXPECT_EQ(pts[1]["case"], "coarse-mur0-sn50000-rep2");
  EXPECT_EQ(pts[1]["group"], "coarse-mur0");
  EXPECT_EQ(pts[1]["replicate"], "2");
  EXPECT_EQ(pts[1]["seed"], "2");
  EXPECT_EQ(pts[1]["normal_stress_kPa"], "50");
  EXPECT_EQ(pts[1]["peak_shear_stress_kPa"], "44");
  EXPECT_NEAR(num(pts[1]["psi_peak_deg"]), kDeg * std::atan(0.22), 1e-9);
  EXPECT_EQ(pts[1]["critical_state_reached"], "");  // sheared to a displacement
  EXPECT_EQ(a["critical_state_cases"], "0");
  EXPECT_FALSE(fs::exists(f.results / "multi_stage_envelope.csv"));  // no multi-stage test
  fs::remove_all(f.root);
}

TEST(EnvelopeCollect, TheCriticalStateEnvelopeFitsTheCasesThatReachedIt) {
  const Folder f = folder({0.0}, {50000, 100000, 200000});
  // Six shears to the critical state; the second at 100 kPa did not reach it (its residual, 90,
  // would pull the line up).
  done_case(f, "coarse-mur0-sn50000", 40, 30, 0.2, true);
  done_case(f, "coarse-mur0-sn50000-rep2", 41, 31, 0.2, true);
  done_case(f, "coarse-mur0-sn100000", 70, 55, 0.2, true);
  done_case(f, "coarse-mur0-sn100000-rep2", 72, 90, 0.2, false);
  done_case(f, "coarse-mur0-sn200000", 130, 101, 0.2, true);
  done_case(f, "coarse-mur0-sn200000-rep2", 128, 104, 0.2, true);
  std::string out;
  ASSERT_EQ(collect(f, &out), 0);
  auto rows = read_csv(f.results / "envelope.csv");
  ASSERT_EQ(rows.size(), 1u);
  auto a = rows[0];
  EXPECT_EQ(a["#fields"], a["#header"]);
  EXPECT_EQ(a["critical_state_cases"], "6");
  EXPECT_EQ(a["critical_state_reached"], "5");
  EXPECT_EQ(a["critical_state_missed"], "coarse-mur0-sn100000-rep2");
  const HandLine h = hand_line({50, 50, 100, 200, 200}, {30, 31, 55, 101, 104});
  EXPECT_EQ(a["residual_n"], "5");
  EXPECT_NEAR(num(a["residual_phi_deg"]), kDeg * std::atan(h.b), 1e-9);
  EXPECT_EQ(a["peak_n"], "6");  // the peak takes every case
  auto pts = read_csv(f.results / "envelope_points.csv");
  ASSERT_EQ(pts.size(), 6u);
  EXPECT_EQ(pts[3]["critical_state_reached"], "false");
  EXPECT_EQ(pts[0]["critical_state_reached"], "true");
  fs::remove_all(f.root);
}

TEST(EnvelopeCollect, MultiStageEnvelopeFitsTheStagePeaksOfACellsReplicates) {
  // A study of multi-stage tests (no normal_stress dimension): two replicates of mu_r 0, their
  // stages at 50, 100 and 200 kPa.
  Folder f;
  f.root = temp_dir();
  f.results = f.root / "results";
  f.file = f.root / "ms.json";
  write(f.file,
        nlohmann::json({{"name", "ms"},
                        {"samples", {{"coarse", {{"library", kSamples}, {"seed", 1}}}}},
                        {"replicates", 2},
                        {"base", {{"normal_stress", 50000}}},
                        {"matrix", {{{"parameter", "rolling_friction"}, {"values", {0.0}}}}}})
            .dump());
  write(f.results / "study.json", R"({"name": "ms"})");
  const std::vector<double> s = {50, 100, 200, 50, 100, 200}, peak = {40, 70, 131, 44, 74, 129};
  for (int r = 0; r < 2; ++r) {
    nlohmann::json stages = nlohmann::json::array();
    for (int k = 0; k < 3; ++k)
      stages.push_back({{"stage", k + 1},
                        {"normal_stress_kPa", s[3 * r + k]},
                        {"peak_shear_stress_kPa", peak[3 * r + k]}});
    const std::string id = r == 0 ? "coarse-mur0" : "coarse-mur0-rep2";
    write(f.results / id / "summary.json",
          nlohmann::json(
              {{"case", id}, {"peak_shear_stress_kPa", peak[3 * r + 2]}, {"multi_stage", stages}})
              .dump());
    write(f.results / id / "status.json", R"({"state": "done"})");
  }
  std::string out;
  ASSERT_EQ(collect(f, &out), 0);
  EXPECT_NE(out.find("multi_stage_envelope.csv (1 cells"), std::string::npos) << out;
  auto rows = read_csv(f.results / "multi_stage_envelope.csv");
  ASSERT_EQ(rows.size(), 1u);
  auto a = rows[0];
  EXPECT_EQ(a["#fields"], a["#header"]);
  EXPECT_EQ(a["cell"], "coarse-mur0");
  EXPECT_EQ(a["cases"], "2");
  EXPECT_EQ(a["points"], "6");
  const HandLine h = hand_line(s, peak);
  const double tq = 2.776445105;  // t(0.975; 4)
  EXPECT_NEAR(num(a["phi_deg"]), kDeg * std::atan(h.b), 1e-9);
  EXPECT_NEAR(num(a["phi_deg_ci95_high"]), kDeg * std::atan(h.b + tq * h.se_b), 1e-6);
  EXPECT_NEAR(num(a["c_kPa"]), h.a, 1e-9);
  fs::remove_all(f.root);
}

TEST(EnvelopeCollect, AGroupWithTwoNormalStressesDoneHasNoFit) {
  const Folder f = folder({0.0}, {50000, 100000, 200000});
  done_case(f, "coarse-mur0-sn50000", 40, 30, 0.2);
  done_case(f, "coarse-mur0-sn50000-rep2", 41, 30, 0.2);
  done_case(f, "coarse-mur0-sn100000", 70, 55, 0.2);
  std::string out;
  ASSERT_EQ(collect(f, &out), 0);
  EXPECT_NE(out.find("envelope coarse-mur0: fewer than three normal stresses"), std::string::npos)
      << out;
  auto rows = read_csv(f.results / "envelope.csv");
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0]["peak_phi_deg"], "");
  EXPECT_EQ(rows[0]["peak_n"], "3");
  EXPECT_EQ(rows[0]["peak_dof"], "");
  EXPECT_EQ(rows[0]["cases_done"], "3");
  fs::remove_all(f.root);
}

TEST(EnvelopeCollect, FewerThanThreeNormalStressesGiveNoEnvelopeAndSayWhy) {
  const Folder f = folder({0.0}, {100000, 200000});
  done_case(f, "coarse-mur0-sn100000", 70, 55, 0.2);
  done_case(f, "coarse-mur0-sn200000", 130, 100, 0.2);
  write(f.results / "envelope.csv", "stale\n");  // from an earlier matrix
  std::string out;
  ASSERT_EQ(collect(f, &out), 0);
  EXPECT_NE(out.find("no envelope.csv: the normal_stress dimension has 2 values (100000, 200000); "
                     "a Mohr-Coulomb envelope with an interval needs at least three normal "
                     "stresses"),
            std::string::npos)
      << out;
  EXPECT_FALSE(fs::exists(f.results / "envelope.csv"));
  EXPECT_TRUE(fs::exists(f.results / "cells.csv"));
  fs::remove_all(f.root);
}

}  // namespace
}  // namespace gs
