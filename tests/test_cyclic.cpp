// Cyclic direct shear (shear.cyclic_amplitude, docs/cyclic.md): the upper box goes to +A, back
// through the start to -A and back, each cycle; the energy balance closes over every cycle and
// the cycles' work adds up to the shear's; a small-amplitude cycle returns near its start; a run
// stopped mid-cycle resumes to the same bits; impossible combinations are refused.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "case_config.hpp"
#include "direct_shear.hpp"
#include "json_input.hpp"
#include "test_case_run.hpp"
#include "test_support.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;

/// studies/cases/small-coarse.json's specimen (mu_r 0.2) sheared in `cycles` cycles of
/// +-amplitude at 0.03 m/s (the paper's damping: the mean-flow reference follows one direction).
nlohmann::json cyclic_json(double amplitude, int cycles) {
  return test::small_case_json(
      1, {{"box", {{"extension_length", 0.001}}},
          {"contact", {{"ball_ball", {{"rolling_friction", 0.2}}}}},
          {"shear", {{"speed", 0.03}, {"cyclic_amplitude", amplitude}, {"cycles", cycles}}},
          {"preparation", {{"steps_per_increment", 2000}, {"max_equilibrium_steps", 20000}}},
          {"consolidation", {{"min_steps", 5000}, {"max_steps", 200000}}},
          {"output", {{"interval", 1e-5}, {"circle_rows", 2}, {"circle_cols", 4}}}});
}

fs::path fresh(const std::string& tag) {
  return test::fresh_dir("gs_test_cyclic_" + tag);
}

nlohmann::json run(const CaseConfig& c, const fs::path& dir, int stop_advances = -1) {
  return test::run_case(c, dir, stop_advances);
}

TEST(Cyclic, TheBoxGoesToPlusAndMinusTheAmplitudeAndEveryCycleBalancesItsEnergy) {
  const CaseConfig c = parse_case(cyclic_json(0.0002, 3), "cyclic.json");
  const fs::path dir = fresh("three");
  const nlohmann::json s = run(c, dir);
  auto ts = test::csv_columns(dir / "timeseries.csv");
  const std::vector<double>& u = ts["shear_disp_mm"];
  ASSERT_GT(u.size(), 100u);
  // Within +-A (rows fall on the turns only where a row's spacing divides a leg: within a row),
  // and reaching both ends; the last row is back at the start.
  const double a = 0.2, row = 0.01;
  const auto [lo, hi] = std::minmax_element(u.begin(), u.end());
  EXPECT_LE(*hi, a + 1e-6);
  EXPECT_GE(*lo, -a - 1e-6);
  EXPECT_GT(*hi, a - row);
  EXPECT_LT(*lo, -a + row);
  EXPECT_NEAR(u.back(), 0.0, 1e-9);
  // cycles.csv: three rows, each balancing its energy to the bound of the shear's balance
  // (docs/case-format.md, Quality: 1 %), and the cycles' work adds up to the shear's.
  auto cy = test::csv_columns(dir / "cycles.csv");
  ASSERT_EQ(cy["cycle"].size(), 3u);
  double work = 0.0;
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(cy["cycle"][k], static_cast<double>(k + 1));
    const double w = cy["work_J_per_m"][k], d = cy["dissipated_J_per_m"][k],
                 e = cy["stored_energy_change_J_per_m"][k];
    EXPECT_GT(d, 0.0);
    EXPECT_NEAR((w - e - d) / d, cy["energy_balance_error"][k], 1e-6);
    EXPECT_LT(std::fabs(cy["energy_balance_error"][k]), 0.01) << "cycle " << k + 1;
    EXPECT_GT(cy["shear_stress_max_kPa"][k], 0.0);
    EXPECT_LT(cy["shear_stress_min_kPa"][k], 0.0);  // the box pushed back the other way
    work += w;
  }
  ASSERT_TRUE(s["cycles"].is_array());
  EXPECT_EQ(s["cycles"].size(), 3u);
  EXPECT_TRUE(s["residual_shear_stress_kPa"].is_null());
  EXPECT_LT(s["cycle_energy_balance_error_max"].get<double>(), 0.01);
  // The cycles run from the first row to the last: their work adds up to the change of the
  // time series' cumulative work between them (to its 7 significant digits).
  const std::vector<double>& w = ts["work_J_per_m"];
  EXPECT_NEAR(work, w.back() - w.front(), 1e-6 * std::fabs(w.back()) + 1e-12);
  fs::remove_all(dir);
}

TEST(Cyclic, ASmallCycleReturnsNearItsStart) {
  // 0.005 mm, a fortieth of the other test's amplitude: far less dissipation a cycle than the
  // large cycle's (per unit amplitude), and the platen back within a tenth of the large cycle's
  // excursion.
  const fs::path small_dir = fresh("small"), large_dir = fresh("large");
  run(parse_case(cyclic_json(0.000005, 1), "small.json"), small_dir);
  run(parse_case(cyclic_json(0.0002, 1), "large.json"), large_dir);
  auto small = test::csv_columns(small_dir / "cycles.csv");
  auto large = test::csv_columns(large_dir / "cycles.csv");
  auto large_ts = test::csv_columns(large_dir / "timeseries.csv");
  ASSERT_EQ(small["cycle"].size(), 1u);
  ASSERT_EQ(large["cycle"].size(), 1u);
  double excursion = 0.0;
  for (double dy : large_ts["vertical_disp_mm"]) excursion = std::max(excursion, std::fabs(dy));
  ASSERT_GT(excursion, 0.0);
  EXPECT_LT(std::fabs(small["vertical_disp_end_mm"][0]), 0.1 * excursion);
  EXPECT_LT(small["dissipated_J_per_m"][0] / 0.000005,
            0.5 * large["dissipated_J_per_m"][0] / 0.0002);
  fs::remove_all(small_dir);
  fs::remove_all(large_dir);
}

TEST(Cyclic, StoppedMidCycleResumesToTheSameBits) {
  // An advance ends at a row or a turn: 15 is on the first leg back, 50 in the second cycle.
  test::expect_resumes_bitwise(parse_case(cyclic_json(0.0002, 2), "cyclic.json"), "gs_test_cyclic",
                               {15, 50}, {"summary.json", "timeseries.csv", "cycles.csv"});
}

// Cyclic shear at constant volume (shear.platen "fixed"): the platen stays at its height at every
// row (to 1e-5 of the specimen's height, as the monotonic constant-volume test), sigma_n is the
// response and cycles.csv records it at each cycle's end, every cycle balances its energy, and a
// run stopped in its second cycle resumes to the same bits.
TEST(Cyclic, AtConstantVolumeTheHeightStaysAndTheNormalStressIsTheResponse) {
  nlohmann::json j = cyclic_json(0.0002, 2);
  j["shear"]["platen"] = "fixed";
  const CaseConfig c = parse_case(j, "cv-cyclic.json");
  const fs::path dir = fresh("cv");
  const nlohmann::json s = run(c, dir);
  ASSERT_FALSE(s.is_null());
  auto ts = test::csv_columns(dir / "timeseries.csv");
  const double h_mm = s["height_consolidated_mm"].get<double>();
  ASSERT_GT(ts["vertical_disp_mm"].size(), 100u);
  for (double dy : ts["vertical_disp_mm"]) EXPECT_LE(std::fabs(dy), 1e-5 * h_mm);
  const std::vector<double>& sn = ts["normal_stress_kPa"];
  const auto [lo, hi] = std::minmax_element(sn.begin(), sn.end());
  EXPECT_GT(*hi - *lo, 5.0);  // the response moves
  auto cy = test::csv_columns(dir / "cycles.csv");
  ASSERT_EQ(cy["cycle"].size(), 2u);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_LE(std::fabs(cy["vertical_disp_end_mm"][k]), 1e-5 * h_mm);
    EXPECT_LT(std::fabs(cy["energy_balance_error"][k]), 0.01) << "cycle " << k + 1;
  }
  // The last cycle ends at the last row: its sigma_n is the series' (to the CSV's decimals).
  EXPECT_NEAR(cy["normal_stress_end_kPa"][1], sn.back(), 1e-4);
  fs::remove_all(dir);
  test::expect_resumes_bitwise(c, "gs_test_cyclic_cv", {50},
                               {"summary.json", "timeseries.csv", "cycles.csv"});
}

/// The same specimen, stress-controlled: cycles of tau +-amplitude, |u| at most `cap`.
nlohmann::json stress_cyclic_json(double amplitude, int cycles, double cap) {
  nlohmann::json j = cyclic_json(0.0002, cycles);
  j["shear"] = {{"speed", 0.03},
                {"cyclic_stress_amplitude", amplitude},
                {"cycles", cycles},
                {"displacement", cap}};
  return j;
}

TEST(Cyclic, StressControlledTurnsAtTheFirstRowPastTheAmplitude) {
  const double a = 60.0;  // kPa
  const CaseConfig c = parse_case(stress_cyclic_json(1e3 * a, 4, 0.0008), "stress.json");
  const fs::path dir = fresh("stress");
  const nlohmann::json s = run(c, dir);
  auto ts = test::csv_columns(dir / "timeseries.csv");
  const std::vector<double>&u = ts["shear_disp_mm"], &tau = ts["shear_stress_kPa"];
  ASSERT_GT(u.size(), 20u);
  // Where u turns (a local extreme of the rows' u), tau has just passed the amplitude: the row
  // of the turn at or past it, the row before not yet.
  int tops = 0, bottoms = 0;
  for (std::size_t i = 1; i + 1 < u.size(); ++i) {
    if (u[i] > u[i - 1] && u[i] > u[i + 1]) {
      ++tops;
      EXPECT_GE(tau[i], a) << "u = " << u[i];
      EXPECT_LT(tau[i - 1], a) << "u = " << u[i];
    } else if (u[i] < u[i - 1] && u[i] < u[i + 1]) {
      ++bottoms;
      EXPECT_LE(tau[i], -a) << "u = " << u[i];
      EXPECT_GT(tau[i - 1], -a) << "u = " << u[i];
    }
  }
  EXPECT_EQ(tops, 4);
  EXPECT_EQ(bottoms, 4);
  // Four cycles, each ending where tau is back at 0 or above on the way up, each balancing its
  // energy within 1 %; not capped.
  auto cy = test::csv_columns(dir / "cycles.csv");
  ASSERT_EQ(cy["cycle"].size(), 4u);
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_GE(cy["shear_stress_end_kPa"][k], 0.0);
    EXPECT_GE(cy["shear_stress_max_kPa"][k], a);
    EXPECT_LE(cy["shear_stress_min_kPa"][k], -a);
    EXPECT_LT(std::fabs(cy["energy_balance_error"][k]), 0.01);
  }
  EXPECT_EQ(tau.back(), cy["shear_stress_end_kPa"].back());
  EXPECT_FALSE(s["cyclic_capped"].get<bool>());
  EXPECT_EQ(s["cycles_done"].get<int>(), 4);
  fs::remove_all(dir);
}

TEST(Cyclic, StressControlledBeyondTheStrengthStopsAtTheCap) {
  // 500 kPa, far above the specimen's strength at 150 kPa: the box runs to the cap of 0.3 mm.
  const fs::path dir = fresh("capped");
  const nlohmann::json s = run(parse_case(stress_cyclic_json(5e5, 3, 0.0003), "cap.json"), dir);
  EXPECT_TRUE(s["cyclic_capped"].get<bool>());
  EXPECT_EQ(s["cycles_done"].get<int>(), 0);
  auto ts = test::csv_columns(dir / "timeseries.csv");
  EXPECT_GE(ts["shear_disp_mm"].back(), 0.3);
  EXPECT_LT(ts["shear_disp_mm"].back(), 0.3 + 0.011);  // within a row of it
  EXPECT_NE(s["stages"]["shear"]["end_condition"].get<std::string>().find("(the cap)"),
            std::string::npos);
  fs::remove_all(dir);
}

TEST(Cyclic, StressControlledStoppedMidCycleResumesToTheSameBits) {
  // On the first leg down, and up.
  test::expect_resumes_bitwise(parse_case(stress_cyclic_json(6e4, 2, 0.0008), "stress.json"),
                               "gs_test_cyclic_stress", {6, 14},
                               {"summary.json", "timeseries.csv", "cycles.csv"});
}

TEST(Cyclic, ImpossibleCombinationsAreRefusedWithTheirPath) {
  const auto error = [](nlohmann::json j) {
    return test::input_error_of([&] { parse_case(j, "bad.json"); });
  };
  nlohmann::json j = cyclic_json(0.001, 2);  // the extension is 1 mm
  EXPECT_NE(error(j).find("cyclic_amplitude 0.001 m needs box.extension_length > it"),
            std::string::npos)
      << error(j);
  j = cyclic_json(0.0002, 2);
  j["shear"]["until"] = "critical_state";
  EXPECT_NE(error(j).find("bad.json: /shear/until"), std::string::npos) << error(j);
  j = cyclic_json(0.0002, 2);
  j["shear"]["damping_reference"] = "mean_flow";
  EXPECT_NE(error(j).find("bad.json: /shear/damping_reference"), std::string::npos) << error(j);
  j = cyclic_json(0.0002, 0);
  EXPECT_NE(error(j).find("/shear/cycles"), std::string::npos) << error(j);
  j = cyclic_json(0.0002, 2);
  j["shear"]["cyclic_stress_amplitude"] = 50000;
  EXPECT_NE(error(j).find("/shear/cyclic_stress_amplitude: a cyclic shear is displacement- or "
                          "stress-controlled"),
            std::string::npos)
      << error(j);
  j = stress_cyclic_json(5e4, 2, 0.001);  // the cap reaches the 1 mm extension
  EXPECT_NE(error(j).find("the cap on |u| of a stress-controlled cyclic shear"), std::string::npos)
      << error(j);
  j = cyclic_json(-0.0002, 1);
  EXPECT_NE(error(j).find("/shear/cyclic_amplitude"), std::string::npos) << error(j);
}

}  // namespace
}  // namespace gs
