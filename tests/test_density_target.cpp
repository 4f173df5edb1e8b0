// A target state after confinement (density_target.hpp, docs/densities.md), without a simulation:
// the search against porosity curves of a known shape (where each evaluation lands, how close it
// ends, what a target beyond the reach keeps), and the case keys (a relative density through
// the limits, the limits from a `dem densities` table, the checks that refuse a target before
// any work, naming the reachable range, and identities unchanged without a target).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "case_config.hpp"
#include "density_target.hpp"
#include "json_input.hpp"
#include "test_case_run.hpp"
#include "test_support.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;

/// The coarse sand's measured curve in the paper's box (porosity after confinement against the
/// friction during generation and confinement, seed 1; docs/densities.md), linear between points.
double measured_curve(double f) {
  const double fs_[] = {0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0};
  const double n[] = {0.1620, 0.1697, 0.1752, 0.1841, 0.1905, 0.2005, 0.2030, 0.2091};
  for (int k = 0; k < 7; ++k)
    if (f <= fs_[k + 1]) return n[k] + (n[k + 1] - n[k]) * (f - fs_[k]) / (fs_[k + 1] - fs_[k]);
  return n[7];
}

DensityTarget porosity_target(double n) {
  DensityTarget t;
  t.porosity = n;
  return t;
}

TEST(DensityTarget, SearchReachesTargetsAcrossTheMeasuredCurve) {
  for (const double n : {0.165, 0.175, 0.185, 0.195, 0.205}) {
    SCOPED_TRACE(n);
    const DensityTarget t = porosity_target(n);
    const TargetSearch s = search_target_friction(t, measured_curve);
    EXPECT_TRUE(s.reached);
    EXPECT_LE(std::abs(s.porosity - n), t.tolerance);
    EXPECT_NEAR(measured_curve(s.friction), s.porosity, 1e-15);  // the friction kept made it
    EXPECT_LE(s.evaluations.size(), 7u);                         // both ends and at most five more
    EXPECT_DOUBLE_EQ(s.evaluations[0].friction, 0.0);
    EXPECT_DOUBLE_EQ(s.evaluations[1].friction, 1.0);
    EXPECT_DOUBLE_EQ(s.reach_low, 0.1620);
    EXPECT_DOUBLE_EQ(s.reach_high, 0.2091);
  }
}

TEST(DensityTarget, FirstSecantOfALinearCurveInSqrtFrictionHitsIt) {
  // n = 0.16 + 0.05 sqrt(f): the secant on x = sqrt(f) through the ends lands on the target.
  const auto curve = [](double f) { return 0.16 + 0.05 * std::sqrt(f); };
  const DensityTarget t = porosity_target(0.18);
  const TargetSearch s = search_target_friction(t, curve);
  ASSERT_EQ(s.evaluations.size(), 3u);
  EXPECT_NEAR(s.friction, 0.16, 1e-12);  // sqrt(f) = 0.4
  EXPECT_NEAR(s.porosity, 0.18, 1e-12);
}

TEST(DensityTarget, NoisyCurveStillClosesInAndOutOfReachKeepsTheNearerEnd) {
  // A rough curve (a deterministic ripple of +-0.0004, the seed-to-seed scatter's size).
  const auto rough = [](double f) { return measured_curve(f) + 4e-4 * std::sin(157.0 * f); };
  const TargetSearch s = search_target_friction(porosity_target(0.19), rough);
  EXPECT_TRUE(s.reached);
  EXPECT_LE(std::abs(s.porosity - 0.19), 0.001);
  // Beyond the reach: the nearer end, said to be missed.
  TargetSearch dense = search_target_friction(porosity_target(0.155), measured_curve);
  EXPECT_FALSE(dense.reached);
  EXPECT_EQ(dense.friction, 0.0);
  EXPECT_EQ(dense.evaluations.size(), 2u);
  TargetSearch loose = search_target_friction(porosity_target(0.215), measured_curve);
  EXPECT_FALSE(loose.reached);
  EXPECT_EQ(loose.friction, 1.0);
  // Too few confinements: the closest, missed.
  DensityTarget few = porosity_target(0.1701);
  few.max_confinements = 3;
  few.tolerance = 1e-6;
  const TargetSearch cut = search_target_friction(few, measured_curve);
  EXPECT_EQ(cut.evaluations.size(), 3u);
  EXPECT_FALSE(cut.reached);
  const std::string said = target_text(few, cut);
  EXPECT_NE(said.find("MISSED"), std::string::npos) << said;
  EXPECT_NE(said.find("this seed reaches 0.1620 to 0.2091"), std::string::npos) << said;
}

TEST(DensityTarget, RelativeDensityGoesThroughTheLimits) {
  DensityTarget t;
  t.e_min = 0.2;
  t.e_max = 0.3;
  t.relative_density = 0.8;
  // e = 0.3 - 0.8 x 0.1 = 0.22, n = 0.22 / 1.22.
  EXPECT_NEAR(target_porosity(t), 0.22 / 1.22, 1e-15);
  EXPECT_NEAR(relative_density_of(t, 0.22 / 1.22), 0.8, 1e-12);
  EXPECT_NEAR(relative_density_of(t, 0.2 / 1.2), 1.0, 1e-12);
  EXPECT_NEAR(relative_density_of(t, 0.3 / 1.3), 0.0, 1e-12);
}

nlohmann::json target_case(const nlohmann::json& sample_patch, const nlohmann::json& prep) {
  nlohmann::json j = test::small_case_json(1);
  j["sample"].merge_patch(sample_patch);
  j["preparation"] = prep;
  return j;
}

TEST(DensityTarget, CaseKeysReadTheLimitsAndTheTarget) {
  const CaseConfig c = parse_case(
      target_case({{"void_ratio_limits", {0.2, 0.3}}}, {{"target_relative_density", 0.8}}),
      "a.json");
  EXPECT_TRUE(c.target.any());
  EXPECT_NEAR(target_porosity(c.target), 0.22 / 1.22, 1e-15);
  EXPECT_EQ(c.specimen.porosity, kTargetGenerationPorosity);  // generated loose unless given
  const nlohmann::json out = case_to_json(c);
  EXPECT_EQ(out["sample"]["void_ratio_limits"], nlohmann::json::array({0.2, 0.3}));
  EXPECT_EQ(out["preparation"]["target_relative_density"], 0.8);
  EXPECT_EQ(out["preparation"]["target_tolerance"], 0.001);
  EXPECT_EQ(out["sample"]["porosity"], 0.3);
  // Written back, it reads the same.
  EXPECT_EQ(case_to_json(parse_case(out, "b.json")), out);
  // A generation porosity given stays.
  const CaseConfig p =
      parse_case(target_case({{"void_ratio_limits", {0.2, 0.3}}, {"porosity", 0.25}},
                             {{"target_porosity", 0.18}}),
                 "c.json");
  EXPECT_EQ(p.specimen.porosity, 0.25);
  EXPECT_EQ(target_porosity(p.target), 0.18);
  // Without a target, the keys are not written: identities stay.
  const CaseConfig plain = parse_case(test::small_case_json(1), "d.json");
  EXPECT_FALSE(case_to_json(plain)["sample"].contains("void_ratio_limits"));
  EXPECT_FALSE(case_to_json(plain).contains("preparation") &&
               case_to_json(plain)["preparation"].contains("target_tolerance"));
  // Limits alone: written, no target.
  const CaseConfig lim =
      parse_case(target_case({{"void_ratio_limits", {0.2, 0.3}}}, nlohmann::json::object()), "e");
  EXPECT_FALSE(lim.target.any());
  EXPECT_EQ(lim.specimen.porosity, 0.15);
  EXPECT_TRUE(case_to_json(lim)["sample"].contains("void_ratio_limits"));
}

TEST(DensityTarget, LimitsComeFromADensitiesTable) {
  const fs::path dir = test::fresh_dir("gs_test_target_limits");
  fs::create_directories(dir / "coarse");
  std::ofstream(dir / "coarse" / "densities_summary.csv")
      << "procedure,friction,n,void_ratio_mean\ndensest,0,5,0.1933\nloosest,1,5,0.2645\n";
  std::ofstream(dir / "bad.csv") << "procedure,void_ratio_mean\ndensest,0.3\nloosest,0.2\n";
  const fs::path file = dir / "case.json";
  for (const char* path : {"coarse", "coarse/densities_summary.csv"}) {
    const CaseConfig c = parse_case(
        target_case({{"void_ratio_limits", path}}, nlohmann::json::object()), file.string());
    EXPECT_EQ(c.target.e_min, 0.1933) << path;
    EXPECT_EQ(c.target.e_max, 0.2645) << path;
  }
  const std::string bad = test::input_error_of([&] {
    parse_case(target_case({{"void_ratio_limits", "bad.csv"}}, nlohmann::json::object()),
               file.string());
  });
  EXPECT_NE(bad.find("/sample/void_ratio_limits"), std::string::npos) << bad;
  EXPECT_NE(bad.find("0 < e_min < e_max"), std::string::npos) << bad;
  const std::string missing = test::input_error_of([&] {
    parse_case(target_case({{"void_ratio_limits", "nowhere"}}, nlohmann::json::object()),
               file.string());
  });
  EXPECT_NE(missing.find("nowhere/densities_summary.csv: cannot open"), std::string::npos)
      << missing;
  fs::remove_all(dir);
}

TEST(DensityTarget, TargetsAreRefusedBeforeWorkWithTheReachableRange) {
  const nlohmann::json lim = {{"void_ratio_limits", {0.1933, 0.2645}}};
  auto error = [&](const nlohmann::json& sample, const nlohmann::json& prep,
                   const nlohmann::json& extra = nlohmann::json::object()) {
    nlohmann::json j = target_case(sample, prep);
    j.merge_patch(extra);
    return test::input_error_of([&] { parse_case(j, "t.json"); });
  };
  const std::string far = error(lim, {{"target_porosity", 0.15}});
  EXPECT_NE(far.find("t.json: /preparation/target_porosity: porosity 0.1500 after confinement is "
                     "out of the gradation's reach: 0.1620 to 0.2092"),
            std::string::npos)
      << far;
  const nlohmann::json none = nlohmann::json::object();
  EXPECT_NE(error(none, {{"target_relative_density", 0.8}}).find("needs sample.void_ratio_limits"),
            std::string::npos);
  EXPECT_NE(error(none, {{"target_porosity", 0.18}}).find("needs sample.void_ratio_limits"),
            std::string::npos);
  EXPECT_NE(error(lim, {{"target_relative_density", 1.2}}).find("must be in [0, 1]"),
            std::string::npos);
  EXPECT_NE(
      error(lim, {{"target_relative_density", 0.5}, {"target_porosity", 0.18}}).find("not both"),
      std::string::npos);
  EXPECT_NE(error(lim, {{"target_porosity", 0.18}, {"friction", 0.3}})
                .find("/preparation/friction: the target after confinement"),
            std::string::npos);
  EXPECT_NE(error(lim, {{"target_porosity", 0.18}}, {{"consolidation", {{"friction", 0.3}}}})
                .find("/consolidation/friction: the target after confinement"),
            std::string::npos);
  EXPECT_NE(error({{"void_ratio_limits", {0.3, 0.2}}}, none).find("must be 0 < e_min < e_max"),
            std::string::npos);
  EXPECT_NE(error({{"void_ratio_limits", {0.3}}}, none).find("expected [e_min, e_max]"),
            std::string::npos);
}

}  // namespace
}  // namespace gs
