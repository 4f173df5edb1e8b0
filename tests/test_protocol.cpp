// The protocol as data (shear.protocol, docs/protocol.md): a case lists its shear stages after the
// confinement, each an object of shear keys over the case's own. One stage is the case itself (the
// same bits); a cyclic stage at constant volume followed by a drained monotonic one runs as one
// test (one time series, continuous, the height held in the first stage and the normal stress in
// the second), resumes to the same bits after a stop in either stage, and bad lists are refused
// before any work with the JSON path of the offending key. A rest between stages
// (shear.reconsolidate) brings sigma_n back to normal_stress with the box at rest.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "case_config.hpp"
#include "direct_shear.hpp"
#include "json_input.hpp"
#include "study_folder.hpp"
#include "test_case_run.hpp"
#include "test_support.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;

/// studies/cases/small-coarse.json's specimen (mu_r 0.2) at 0.03 m/s, with `shear` over its
/// shear object.
nlohmann::json protocol_json(const nlohmann::json& shear) {
  nlohmann::json j = test::small_case_json(
      1, {{"box", {{"extension_length", 0.002}}},
          {"contact", {{"ball_ball", {{"rolling_friction", 0.2}}}}},
          {"shear", {{"speed", 0.03}, {"displacement", 0.0004}}},
          {"preparation", {{"steps_per_increment", 2000}, {"max_equilibrium_steps", 20000}}},
          {"consolidation", {{"min_steps", 5000}, {"max_steps", 200000}}},
          {"output", {{"interval", 1e-5}, {"circle_rows", 2}, {"circle_cols", 4}}}});
  if (shear.is_object()) j["shear"].merge_patch(shear);
  return j;
}

/// One cycle of +-0.2 mm at constant volume, then 0.4 mm of drained monotonic shear.
nlohmann::json cyclic_then_drained() {
  return protocol_json({{"protocol",
                         {{{"platen", "fixed"}, {"cyclic_amplitude", "0.2 mm"}, {"cycles", 1}},
                          nlohmann::json::object()}}});
}

std::string refusal(const nlohmann::json& j) {
  return test::input_error_of([&] { parse_case(j, "protocol.json"); });
}

TEST(Protocol, EachStageIsTheCaseWithItsKeysOverTheShearObject) {
  const CaseConfig c = parse_case(cyclic_then_drained(), "protocol.json");
  ASSERT_EQ(c.shear_protocol.size(), 2u);
  const std::vector<CaseConfig> s = {shear_stage_case(c, 0), shear_stage_case(c, 1)};
  EXPECT_EQ(s[0].shear_platen, PlatenControl::fixed);
  EXPECT_DOUBLE_EQ(s[0].cyclic.amplitude, 0.0002);  // "0.2 mm", in SI
  EXPECT_EQ(s[0].cyclic.cycles, 1);
  EXPECT_DOUBLE_EQ(s[0].shear_speed, 0.03);  // the shear object's
  EXPECT_EQ(s[1].shear_platen, PlatenControl::servo);
  EXPECT_DOUBLE_EQ(s[1].cyclic.amplitude, 0.0);
  EXPECT_DOUBLE_EQ(s[1].shear_displacement, 0.0004);
  EXPECT_TRUE(s[0].shear_protocol.empty());
  EXPECT_EQ(direct_shear_protocol(c), "prepare,consolidate,shear_1,shear");
  // Written and read back: the same stages (and the same identity).
  const nlohmann::json written = case_to_json(c);
  ASSERT_TRUE(written["shear"]["protocol"].is_array());
  EXPECT_EQ(written["shear"]["protocol"][0]["platen"], "fixed");
  EXPECT_EQ(case_to_json(parse_case(written, "written.json")), written);
  // Without a protocol: none written (the identities of earlier cases stay), one stage "shear".
  const CaseConfig plain = parse_case(protocol_json({}), "plain.json");
  EXPECT_FALSE(case_to_json(plain)["shear"].contains("protocol"));
  EXPECT_EQ(direct_shear_protocol(plain), direct_shear_protocol());
  EXPECT_EQ(case_to_json(shear_stage_case(plain, 0)), case_to_json(plain));
}

TEST(Protocol, BadListsAreRefusedWithTheirPath) {
  using nlohmann::json;
  const auto with = [](const json& protocol) { return protocol_json({{"protocol", protocol}}); };
  EXPECT_NE(refusal(with(json::array())).find("/shear/protocol: expected a non-empty array"),
            std::string::npos);
  EXPECT_NE(refusal(with({1})).find("/shear/protocol/0: expected an object"), std::string::npos);
  EXPECT_NE(refusal(with({json::object(), {{"sped", 1}}})).find("/shear/protocol/1/sped"),
            std::string::npos)
      << refusal(with({json::object(), {{"sped", 1}}}));
  EXPECT_NE(refusal(with({{{"protocol", {json::object()}}}})).find("no protocol of its own"),
            std::string::npos);
  EXPECT_NE(refusal(with({{{"speed", -1}}})).find("/shear/protocol/0/speed: must be > 0"),
            std::string::npos);
  // The checks across a stage's keys name the stage's key.
  EXPECT_NE(refusal(with({{{"cyclic_amplitude", 0.0001}, {"until", "critical_state"}}}))
                .find("/shear/protocol/0/until"),
            std::string::npos);
  // A stage's key that conflicts with one it takes from the shear object names that one.
  json j = with({{{"cyclic_amplitude", 0.0001}}});
  j["shear"]["until"] = "critical_state";
  EXPECT_NE(refusal(j).find("/shear/until"), std::string::npos) << refusal(j);
  // The box's travel over the stages: 3 x 0.6 mm is beyond the extension of 2 mm.
  const json far = {{"displacement", 0.0006}};
  EXPECT_NE(refusal(with({far, far, far, {{"cyclic_amplitude", 0.0003}}}))
                .find("/shear/protocol: the stages move the upper box by up to 0.0021 m"),
            std::string::npos)
      << refusal(with({far, far, far, {{"cyclic_amplitude", 0.0003}}}));
  // Multi-stage loading goes into a stage.
  j = with(json::array({json::object()}));
  j["shear"]["reload_stresses"] = {200000};
  EXPECT_NE(refusal(j).find("/shear/reload_stresses: with shear.protocol"), std::string::npos)
      << refusal(j);
  EXPECT_EQ(refusal(with({{{"reload_stresses", {200000}}}})), "");
}

TEST(Protocol, OneEmptyStageIsTheCaseItself) {
  const CaseConfig plain = parse_case(protocol_json({}), "plain.json");
  const CaseConfig listed =
      parse_case(protocol_json({{"protocol", nlohmann::json::array({nlohmann::json::object()})}}),
                 "listed.json");
  const fs::path a = test::fresh_dir("gs_test_protocol_plain");
  const fs::path b = test::fresh_dir("gs_test_protocol_listed");
  const nlohmann::json sa = test::run_case(plain, a), sb = test::run_case(listed, b);
  ASSERT_FALSE(sa.is_null());
  ASSERT_FALSE(sb.is_null());
  for (const char* f : {"timeseries.csv", "consolidation.csv", "velocity_profile.csv"})
    EXPECT_EQ(test::file_bytes(a / f), test::file_bytes(b / f)) << f;
  EXPECT_EQ(sa["peak_shear_stress_kPa"], sb["peak_shear_stress_kPa"]);
  EXPECT_EQ(sa["coordination_final"], sb["coordination_final"]);
  ASSERT_EQ(sb["protocol_stages"].size(), 1u);
  EXPECT_EQ(sb["protocol_stages"][0]["test"], "monotonic");
  EXPECT_EQ(sb["protocol_stages"][0]["peak_shear_stress_kPa"], sb["peak_shear_stress_kPa"]);
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(Protocol, CyclicAtConstantVolumeThenDrainedRunsAsOneTest) {
  const CaseConfig c = parse_case(cyclic_then_drained(), "protocol.json");
  const fs::path dir = test::fresh_dir("gs_test_protocol_two");
  const nlohmann::json s = test::run_case(c, dir);
  ASSERT_FALSE(s.is_null());
  auto ts = test::csv_columns(dir / "timeseries.csv");
  const std::vector<double>& u = ts["shear_disp_mm"];
  const std::vector<double>& dy = ts["vertical_disp_mm"];
  const std::vector<double>& step = ts["step"];
  ASSERT_GT(u.size(), 100u);
  // One series: every row a later step than the one before (the second stage does not repeat
  // the first's last row).
  for (std::size_t k = 1; k < step.size(); ++k) ASSERT_GT(step[k], step[k - 1]) << "row " << k;
  // The cycle (to +0.2, -0.2 mm and back) at constant volume: the platen at its height to 1e-5
  // of the specimen's (6 mm, in mm); then 0.4 mm drained from where the cycle ended (u = 0).
  const double h = s["height_consolidated_mm"].get<double>();
  std::size_t k = 0;
  double lo = 0.0;
  while (k < u.size() && !(lo < -0.19 && u[k] >= 0.0)) {
    lo = std::min(lo, u[k]);
    EXPECT_LT(std::fabs(dy[k]), 1e-5 * h) << "row " << k;
    ++k;
  }
  ASSERT_LT(k, u.size()) << "the cycle did not come back to the start";
  EXPECT_NEAR(u.back(), 0.4, 1e-4);  // within a step
  const nlohmann::json& st = s["protocol_stages"];
  ASSERT_EQ(st.size(), 2u);
  EXPECT_EQ(st[0]["test"], "cyclic");
  EXPECT_EQ(st[0]["platen"], "fixed");
  EXPECT_EQ(st[0]["cycles"], 1);
  EXPECT_EQ(st[1]["test"], "monotonic");
  EXPECT_EQ(st[1]["platen"], "servo");
  EXPECT_NEAR(st[1]["shear_disp_start_mm"].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(st[1]["shear_disp_end_mm"].get<double>(), 0.4, 1e-4);
  // The second stage starts where the first ended: its first state is the first's last.
  EXPECT_DOUBLE_EQ(st[1]["vertical_disp_start_mm"].get<double>(),
                   st[0]["vertical_disp_end_mm"].get<double>());
  EXPECT_DOUBLE_EQ(st[1]["normal_stress_start_kPa"].get<double>(),
                   st[0]["normal_stress_end_kPa"].get<double>());
  // The drained stage holds the case's normal stress (the servo's bound, 2 %, over its rows),
  // each stage balances its energy (1 %).
  EXPECT_LT(std::fabs(st[1]["normal_stress_mean_error"].get<double>()), 0.02);
  EXPECT_TRUE(st[0]["normal_stress_mean_error"].is_null());
  for (const auto& r : st) EXPECT_LT(std::fabs(r["energy_balance_error"].get<double>()), 0.01);
  // The summary's test results are the last stage's; the cycle's row is in cycles.csv.
  EXPECT_EQ(s["peak_shear_stress_kPa"], st[1]["peak_shear_stress_kPa"]);
  EXPECT_NEAR(s["shear_disp_start_mm"].get<double>(), 0.0, 1e-9);
  EXPECT_TRUE(s["stages"].contains("shear_1"));
  auto cy = test::csv_columns(dir / "cycles.csv");
  ASSERT_EQ(cy["cycle"].size(), 1u);
  fs::remove_all(dir);
}

TEST(Protocol, StoppedInEitherStageResumesToTheSameBits) {
  const CaseConfig c = parse_case(cyclic_then_drained(), "protocol.json");
  const std::vector<std::string> files = {"summary.json", "timeseries.csv", "cycles.csv"};
  test::expect_resumes_bitwise(c, "gs_test_protocol_first", {0, 15}, files, 2);
  test::expect_resumes_bitwise(c, "gs_test_protocol_second", {0, 10}, files, 3);
}

/// One cycle at constant volume, then (after a rest that reconsolidates to 150 kPa) 0.4 mm
/// drained.
nlohmann::json cyclic_rest_drained() {
  return protocol_json({{"protocol",
                         {{{"platen", "fixed"}, {"cyclic_amplitude", "0.2 mm"}, {"cycles", 1}},
                          {{"reconsolidate", true}}}}});
}

TEST(Protocol, ARestReconsolidatesBeforeTheNextStage) {
  const CaseConfig c = parse_case(cyclic_rest_drained(), "rest.json");
  const fs::path dir = test::fresh_dir("gs_test_protocol_rest");
  const nlohmann::json s = test::run_case(c, dir);
  ASSERT_FALSE(s.is_null());
  const nlohmann::json& st = s["protocol_stages"];
  ASSERT_EQ(st.size(), 2u);
  EXPECT_FALSE(st[0].contains("reconsolidation_steps"));
  ASSERT_TRUE(st[1]["reconsolidation_converged"].get<bool>());
  // At least min_steps (5000 here), in whole checks (consolidation.check_interval, 1000).
  const auto steps = st[1]["reconsolidation_steps"].get<std::int64_t>();
  EXPECT_GE(steps, 5000);
  EXPECT_EQ(steps % 1000, 0);
  // The cycle left sigma_n elsewhere; the rest brings it to 150 kPa within the consolidation's
  // tolerance (1 %) with the box where the cycle ended, and the drained stage starts from there.
  EXPECT_GT(std::fabs(st[0]["normal_stress_end_kPa"].get<double>() - 150.0), 1.5);
  EXPECT_NEAR(st[1]["normal_stress_start_kPa"].get<double>(), 150.0, 1.5);
  EXPECT_DOUBLE_EQ(st[1]["shear_disp_start_mm"].get<double>(),
                   st[0]["shear_disp_end_mm"].get<double>());
  // The reconsolidated state has its row: the row after the cycle's last, at the same u, with
  // sigma_n at 150 kPa and a jump of steps of the rest.
  auto ts = test::csv_columns(dir / "timeseries.csv");
  const std::vector<double>& step = ts["step"];
  std::size_t k = 1;
  while (k < step.size() && step[k] - step[k - 1] < static_cast<double>(steps)) ++k;
  ASSERT_LT(k, step.size()) << "no row after the rest";
  EXPECT_DOUBLE_EQ(ts["shear_disp_mm"][k], ts["shear_disp_mm"][k - 1]);
  EXPECT_NEAR(ts["normal_stress_kPa"][k], 150.0, 1.5);
  fs::remove_all(dir);
}

TEST(Protocol, StoppedDuringTheRestResumesToTheSameBits) {
  test::expect_resumes_bitwise(parse_case(cyclic_rest_drained(), "rest.json"),
                               "gs_test_protocol_rest", {3}, {"summary.json", "timeseries.csv"}, 3);
}

TEST(Protocol, ARestNeedsTheServoAndIsNotMultiStageLoadings) {
  using nlohmann::json;
  const auto with = [](const json& stage) {
    return protocol_json({{"protocol", json::array({stage})}});
  };
  EXPECT_NE(refusal(with({{"reconsolidate", true}, {"platen", "fixed"}}))
                .find("/shear/protocol/0/reconsolidate: a rest under the platen's servo"),
            std::string::npos);
  EXPECT_NE(refusal(with({{"reconsolidate", true}, {"reload_stresses", {200000}}}))
                .find("/shear/protocol/0/reconsolidate: multi-stage loading"),
            std::string::npos);
  EXPECT_EQ(refusal(with({{"reconsolidate", true}})), "");
}

TEST(Protocol, AStudyCountsEveryShearStageAsTheShearsShare) {
  // status.json names the running stage; ShearStage::fraction is then the whole list's.
  CaseStatus first, last, confined;
  first.state = last.state = confined.state = "running";
  first.stage = "shear_1";
  last.stage = "shear";
  first.fraction = last.fraction = 0.25;
  confined.stage = "consolidate";
  confined.fraction = 1.0;
  EXPECT_DOUBLE_EQ(overall_fraction(first), overall_fraction(last));
  EXPECT_GT(overall_fraction(first), overall_fraction(confined));
  EXPECT_LT(overall_fraction(first), 1.0);
}

}  // namespace
}  // namespace gs
