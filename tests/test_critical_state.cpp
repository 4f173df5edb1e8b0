// The shear to the critical state (shear.until "critical_state", docs/critical-state.md): the
// stage ends at the first row where the steady state holds (recomputed here from timeseries.csv
// with an independent least-squares fit), the residual is the mean tau over the last window, a
// shear whose criterion cannot hold runs to its cap and says so, and a run stopped mid-window
// resumes to the same bits.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "case_config.hpp"
#include "direct_shear.hpp"
#include "test_case_run.hpp"
#include "test_support.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;

/// studies/cases/small-coarse.json's specimen (mu_r 0.2, 0.03 m/s, mean-flow damping) sheared to
/// the critical state over windows of 0.5 mm (the default bounds), at most 3 mm.
constexpr double kRatioChange = 0.05, kVolumeChange = 0.01;
CaseConfig cs_case(double ratio_change = kRatioChange, const std::string& platen = "servo") {
  nlohmann::json patch = {
      {"box", {{"extension_length", 0.004}}},
      {"contact", {{"ball_ball", {{"rolling_friction", 0.2}}}}},
      {"shear",
       {{"speed", 0.03},
        {"displacement", 0.003},
        {"damping_reference", "mean_flow"},
        {"platen", platen},
        {"until", "critical_state"},
        {"steady_window", 0.0005},
        {"steady_ratio_change", ratio_change},
        {"steady_volume_change", kVolumeChange}}},
      {"preparation", {{"steps_per_increment", 2000}, {"max_equilibrium_steps", 20000}}},
      {"consolidation", {{"min_steps", 5000}, {"max_steps", 200000}}},
      {"output", {{"interval", 1e-5}, {"circle_rows", 2}, {"circle_cols", 4}}}};
  return parse_case(test::small_case_json(1, patch), "cs.json");
}

struct Rows {
  std::vector<double> u, tau, sn, dy;  ///< [mm], [kPa], [kPa], [mm]
};

fs::path fresh(const std::string& tag) {
  return test::fresh_dir("gs_test_cs_" + tag);
}

nlohmann::json run(const CaseConfig& c, const fs::path& dir, int stop_advances = -1) {
  return test::run_case(c, dir, stop_advances);
}

Rows read_rows(const fs::path& dir) {
  auto cols = test::csv_columns(dir / "timeseries.csv");
  return {cols["shear_disp_mm"], cols["shear_stress_kPa"], cols["normal_stress_kPa"],
          cols["vertical_disp_mm"]};
}

/// The least-squares slope of y against x over the rows [a, b].
double slope(const std::vector<double>& x, const std::vector<double>& y, std::size_t a,
             std::size_t b) {
  const double n = static_cast<double>(b - a + 1);
  double mx = 0, my = 0;
  for (std::size_t i = a; i <= b; ++i) mx += x[i] / n, my += y[i] / n;
  double sxx = 0, sxy = 0;
  for (std::size_t i = a; i <= b; ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
  }
  return sxy / sxx;
}

/// The criterion at row `i` from the CSV's rows: (the stress ratio's change over the window, the
/// dilation rate), or (-1, -1) before two windows. Rows after the first only, within the window.
std::pair<double, double> judged_at(const Rows& r, std::size_t i, double window_mm) {
  if (r.u[i] < 2.0 * window_mm - 1e-4) return {-1.0, -1.0};
  std::size_t a = i;
  while (a > 1 && r.u[a - 1] >= r.u[i] - window_mm - 1e-6) --a;
  std::vector<double> ratio(r.u.size());
  for (std::size_t k = 0; k < r.u.size(); ++k) ratio[k] = r.tau[k] / r.sn[k];
  return {std::fabs(slope(r.u, ratio, a, i)) * window_mm, std::fabs(slope(r.u, r.dy, a, i))};
}

TEST(CriticalState, EndsAtTheFirstRowWhereTheSteadyStateHolds) {
  const CaseConfig c = cs_case();
  const fs::path dir = fresh("steady");
  const nlohmann::json s = run(c, dir);
  const Rows r = read_rows(dir);
  ASSERT_TRUE(s["critical_state_reached"].get<bool>()) << s["stages"]["shear"].dump();
  const double u_end = s["critical_state_disp_mm"].get<double>();
  // Before the cap, and the last row is where it held.
  EXPECT_LT(u_end, 3.0 - 0.01);
  EXPECT_NEAR(r.u.back(), u_end, 1e-5);
  // The criterion recomputed from the CSV (5 decimals): below its bounds at the last row, as the
  // summary says (within the CSV's rounding), and not below them at any earlier row from two
  // windows on (a 2 % margin for the rounding).
  const auto [ratio_change, dilation] = judged_at(r, r.u.size() - 1, 0.5);
  EXPECT_NEAR(ratio_change, s["critical_state_ratio_change"].get<double>(), 2e-4);
  EXPECT_NEAR(dilation, s["critical_state_volume_change"].get<double>(), 2e-4);
  EXPECT_LE(ratio_change, kRatioChange * 1.02);
  EXPECT_LE(dilation, kVolumeChange * 1.02);
  // No earlier row from two windows on passed (a 2 % margin for the rounding).
  int earlier = 0;
  for (std::size_t i = 1; i + 1 < r.u.size(); ++i) {
    const auto [rc, dr] = judged_at(r, i, 0.5);
    if (rc >= 0.0 && rc <= kRatioChange * 0.98 && dr <= kVolumeChange * 0.98) ++earlier;
  }
  EXPECT_EQ(earlier, 0);
  // The residual is the mean tau of the rows of the last window, the ratio their tau / sigma_n.
  double tau_sum = 0, ratio_sum = 0;
  int n = 0;
  for (std::size_t i = 1; i < r.u.size(); ++i)
    if (r.u[i] >= u_end - 0.5 - 1e-6) tau_sum += r.tau[i], ratio_sum += r.tau[i] / r.sn[i], ++n;
  ASSERT_GT(n, 40);
  EXPECT_NEAR(s["residual_shear_stress_kPa"].get<double>(), tau_sum / n, 1e-4);
  EXPECT_NEAR(s["critical_state_stress_ratio"].get<double>(), ratio_sum / n, 1e-5);
  EXPECT_TRUE(s["quality_reasons"].empty()) << s["quality_reasons"].dump();
  fs::remove_all(dir);
}

TEST(CriticalState, ACriterionThatCannotHoldRunsToTheCapAndSaysSo) {
  const fs::path dir = fresh("cap");
  const nlohmann::json s = run(cs_case(1e-9), dir);
  EXPECT_FALSE(s["critical_state_reached"].get<bool>());
  EXPECT_TRUE(s["critical_state_disp_mm"].is_null());
  const Rows r = read_rows(dir);
  EXPECT_NEAR(r.u.back(), 3.0, 0.01);
  bool said = false;
  for (const auto& reason : s["quality_reasons"])
    said |= reason.get<std::string>().find("no steady state by the cap") != std::string::npos;
  EXPECT_TRUE(said) << s["quality_reasons"].dump();
  fs::remove_all(dir);
}

TEST(CriticalState, ConstantVolumeJudgesTheNormalStress) {
  const fs::path dir = fresh("cv");
  const nlohmann::json s = run(cs_case(kRatioChange, "fixed"), dir);
  const Rows r = read_rows(dir);
  // The volume's measure is sigma_n / sigma_n0: its line's change over the window, recomputed.
  std::size_t a = r.u.size() - 1;
  while (a > 1 && r.u[a - 1] >= r.u.back() - 0.5 - 1e-6) --a;
  std::vector<double> rel(r.sn.size());
  for (std::size_t k = 0; k < r.sn.size(); ++k) rel[k] = r.sn[k] / r.sn[0];
  const double change = std::fabs(slope(r.u, rel, a, r.u.size() - 1)) * 0.5;
  EXPECT_NEAR(change, s["critical_state_volume_change"].get<double>(), 2e-4);
  if (s["critical_state_reached"].get<bool>()) {
    EXPECT_LE(change, kVolumeChange * 1.02);
  } else {
    EXPECT_GT(change, 0.0);
  }
  for (double dy : r.dy) EXPECT_EQ(dy, 0.0);
  fs::remove_all(dir);
}

TEST(CriticalState, StoppedMidWindowResumesToTheSameBits) {
  // Each advance of the shear is a row (1e-5 m): 130 rows is past two windows of 0.5 mm.
  test::expect_resumes_bitwise(cs_case(), "gs_test_cs", {30, 130},
                               {"summary.json", "timeseries.csv"});
}

}  // namespace
}  // namespace gs
