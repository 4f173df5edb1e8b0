// Multi-stage loading (shear.reload_stresses, docs/multi-stage.md): one specimen sheared by
// shear.displacement at each normal stress in turn, the box at rest while the platen's servo takes
// the next stress; the stages' rows and their Mohr-Coulomb line against the time series and a
// least-squares line computed here; a run stopped mid-reload or mid-stage resumes to the same
// bits; impossible combinations are refused with their JSON path.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <sstream>

#include "case_config.hpp"
#include "direct_shear.hpp"
#include "test_case_run.hpp"
#include "test_support.hpp"

namespace gs {
namespace {

/// studies/cases/small-coarse.json's specimen (mu_r 0.2, 0.03 m/s, mean-flow damping) sheared by
/// 0.4 mm at 100, 200 and 300 kPa.
nlohmann::json ms_json() {
  return test::small_case_json(
      1, {{"box", {{"extension_length", 0.0015}}},
          {"normal_stress", 100000},
          {"contact", {{"ball_ball", {{"rolling_friction", 0.2}}}}},
          {"shear",
           {{"speed", 0.03},
            {"displacement", 0.0004},
            {"damping_reference", "mean_flow"},
            {"reload_stresses", {200000, 300000}}}},
          {"preparation", {{"steps_per_increment", 2000}, {"max_equilibrium_steps", 20000}}},
          {"consolidation", {{"min_steps", 5000}, {"max_steps", 200000}}},
          {"output", {{"interval", 1e-5}, {"circle_rows", 2}, {"circle_cols", 4}}}});
}

struct Series {
  std::vector<double> u, tau, sn;  ///< [mm], [kPa], [kPa]
};

Series read_series(const std::filesystem::path& dir) {
  auto cols = test::csv_columns(dir / "timeseries.csv");
  return {cols["shear_disp_mm"], cols["shear_stress_kPa"], cols["normal_stress_kPa"]};
}

TEST(MultiStage, EachStageShearsAtItsStressAndTheLineGoesThroughTheStagePeaks) {
  const CaseConfig c = parse_case(ms_json(), "ms.json");
  const auto dir = test::fresh_dir("gs_test_ms");
  const nlohmann::json s = test::run_case(c, dir);
  const Series ts = read_series(dir);
  const nlohmann::json& st = s["multi_stage"];
  ASSERT_EQ(st.size(), 3u);
  const double targets[] = {100.0, 200.0, 300.0};
  // The box rests while the platen reloads: each reload's row has the stage end's u.
  std::vector<std::size_t> starts = {1};
  for (std::size_t i = 1; i < ts.u.size(); ++i)
    if (ts.u[i] == ts.u[i - 1]) starts.push_back(i);
  ASSERT_EQ(starts.size(), 3u);
  std::vector<double> x, y;
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE(k + 1);
    const nlohmann::json& r = st[k];
    EXPECT_EQ(r["normal_stress_kPa"].get<double>(), targets[k]);
    EXPECT_TRUE(r["reload_converged"].get<bool>());
    // The stage's rows: from its first (after the first row, the confined state; after a
    // reload, the reloaded state: the row at the previous row's u) to the next reload's. Their
    // largest tau is its peak (to the CSV's 5 decimals); the first is within the
    // consolidation's 1 % of the stage's stress, and the servo holds it within 3 % over them.
    const std::size_t from = starts[k], to = k < 2 ? starts[k + 1] : ts.u.size();
    double peak = -1e300, peak_u = 0.0;
    int rows = 0;
    EXPECT_NEAR(ts.sn[from], targets[k], 0.01 * targets[k]);
    for (std::size_t i = from; i < to; ++i) {
      EXPECT_NEAR(ts.sn[i], targets[k], 0.03 * targets[k]) << "u = " << ts.u[i];
      EXPECT_GE(ts.u[i], 0.4 * k - 1e-6);
      EXPECT_LE(ts.u[i], 0.4 * (k + 1) + 1e-3);
      if (ts.tau[i] > peak) peak = ts.tau[i], peak_u = ts.u[i];
      ++rows;
    }
    EXPECT_GT(rows, 30);
    EXPECT_NEAR(r["peak_shear_stress_kPa"].get<double>(), peak, 1e-4);
    EXPECT_NEAR(r["shear_disp_at_peak_mm"].get<double>(), peak_u, 1e-5);
    x.push_back(targets[k]);
    y.push_back(peak);
  }
  // The peaks climb with the stress, and the summary's line is their least-squares line.
  EXPECT_LT(y[0], y[1]);
  EXPECT_LT(y[1], y[2]);
  const double mx = (x[0] + x[1] + x[2]) / 3, my = (y[0] + y[1] + y[2]) / 3;
  double sxx = 0, sxy = 0;
  for (int k = 0; k < 3; ++k) sxx += (x[k] - mx) * (x[k] - mx), sxy += (x[k] - mx) * (y[k] - my);
  EXPECT_NEAR(s["multi_stage_phi_deg"].get<double>(),
              std::atan(sxy / sxx) * 180.0 / std::numbers::pi, 1e-4);
  EXPECT_NEAR(s["multi_stage_c_kPa"].get<double>(), my - sxy / sxx * mx, 1e-3);
  EXPECT_NEAR(ts.u.back(), 1.2, 1e-3);
  std::filesystem::remove_all(dir);
}

TEST(MultiStage, StoppedMidReloadOrMidStageResumesToTheSameBits) {
  // The first stage has 41 advances (40 rows and its end); the reload's checks come next.
  test::expect_resumes_bitwise(parse_case(ms_json(), "ms.json"), "gs_test_ms", {43, 60},
                               {"summary.json", "timeseries.csv"});
}

// shear.stage_end_after_peak: a stage ends at the first row whose u lies that far past the
// stage's peak so far (or at its cap), the next stage starts there, and the summary's stage rows
// give each stage's start and end; stopped in the second stage, it resumes to the same bits.
TEST(MultiStage, StagesEndOnceTheirPeakLiesBehind) {
  nlohmann::json j = ms_json();
  j["shear"]["stage_end_after_peak"] = 0.0001;
  const CaseConfig c = parse_case(j, "ms-peak.json");
  const auto dir = test::fresh_dir("gs_test_ms_peak");
  const nlohmann::json s = test::run_case(c, dir);
  const Series ts = read_series(dir);
  const nlohmann::json& st = s["multi_stage"];
  ASSERT_EQ(st.size(), 3u);
  std::size_t i = 1;  // the first row after the confined state
  int early = 0;
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE(k + 1);
    const nlohmann::json& r = st[k];
    const double u0 = r["shear_disp_start_mm"].get<double>(),
                 u1 = r["shear_disp_end_mm"].get<double>();
    EXPECT_NEAR(ts.u[i - 1], u0, 1e-5);  // a stage starts where the last one (or the test) did
    // Walk the stage's rows: the peak so far, and where u first lies 0.1 mm past it.
    double peak = -1e300, peak_u = 0.0, end = u0;
    for (; i < ts.u.size(); ++i) {
      if (ts.tau[i] > peak) peak = ts.tau[i], peak_u = ts.u[i];
      end = ts.u[i];
      if (ts.u[i] - peak_u >= 0.1 - 1e-9 || ts.u[i] - u0 >= 0.4 - 1e-5) break;
    }
    EXPECT_NEAR(u1, end, 1e-5);
    EXPECT_NEAR(r["peak_shear_stress_kPa"].get<double>(), peak, 1e-4);
    EXPECT_NEAR(r["shear_disp_at_peak_mm"].get<double>(), peak_u, 1e-5);
    const bool after = r["ended_after_peak"].get<bool>();
    EXPECT_EQ(after, u1 - peak_u >= 0.1 - 1e-9);
    if (after) {
      EXPECT_LT(u1 - u0, 0.4 - 1e-5);  // before the cap
    }
    early += after ? 1 : 0;
    i += 2;  // past the stage's last row and the reloaded state's
  }
  EXPECT_GE(early, 1);  // the later stages peak early: their specimen has been sheared before
  EXPECT_NEAR(ts.u.back(), st[2]["shear_disp_end_mm"].get<double>(), 1e-5);
  EXPECT_LT(ts.u.back(), 1.2 - 1e-3);
  std::filesystem::remove_all(dir);
  test::expect_resumes_bitwise(c, "gs_test_ms_peak", {30}, {"summary.json", "timeseries.csv"});
}

TEST(MultiStage, ImpossibleCombinationsAreRefusedWithTheirPath) {
  const auto error = [](const nlohmann::json& j) {
    return test::input_error_of([&] { parse_case(j, "bad.json"); });
  };
  nlohmann::json j = ms_json();
  j["box"]["extension_length"] = 0.001;  // three stages of 0.4 mm shear the box by 1.2 mm
  EXPECT_NE(error(j).find("3 stages of 0.0004 m shear the box by 0.0012"), std::string::npos)
      << error(j);
  j = ms_json();
  j["shear"]["platen"] = "fixed";
  EXPECT_NE(error(j).find("bad.json: /shear/platen"), std::string::npos) << error(j);
  j = ms_json();
  j["shear"]["until"] = "critical_state";
  EXPECT_NE(error(j).find("bad.json: /shear/until"), std::string::npos) << error(j);
  j = ms_json();
  j["shear"]["reload_stresses"] = {200000, -5};
  EXPECT_NE(error(j).find("/shear/reload_stresses/1: must be > 0"), std::string::npos) << error(j);
  j = ms_json();
  j["shear"]["reload_stresses"] = nlohmann::json::array();
  EXPECT_NE(error(j).find("/shear/reload_stresses"), std::string::npos) << error(j);
  j = ms_json();
  j["shear"]["damping_reference"] = "absolute";
  j["shear"]["cyclic_amplitude"] = 0.0002;
  EXPECT_NE(error(j).find("/shear/reload_stresses"), std::string::npos) << error(j);
  j = ms_json();
  j["shear"]["stage_end_after_peak"] = 0.0004;  // not below the stages' cap
  EXPECT_NE(error(j).find("/shear/stage_end_after_peak: must be below shear.displacement"),
            std::string::npos)
      << error(j);
  j = ms_json();
  j["shear"].erase("reload_stresses");
  j["shear"]["stage_end_after_peak"] = 0.0001;
  EXPECT_NE(error(j).find("/shear/stage_end_after_peak: ends the stages of a multi-stage test"),
            std::string::npos)
      << error(j);
}

}  // namespace
}  // namespace gs
