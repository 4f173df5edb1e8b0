// `dem densities` (densities.hpp, docs/densities.md): the densest (frictionless) and loosest
// (high friction) confinement of a gradation, over seeds: each seed's frictionless specimen is
// denser and better connected than its frictional one, both hold the case's normal stress, the
// summary's means and intervals are those of the rows (Student t), the tables are the same bytes
// on a rerun, and bad options are refused before anything is written. consolidation.friction,
// the control it uses, is part of a case's identity only when given.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "case_config.hpp"
#include "densities.hpp"
#include "json_input.hpp"
#include "test_case_run.hpp"
#include "test_support.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;

const std::string kCase = test::kSourceDir + "/studies/cases/small-coarse.json";

DensitiesOptions options(const fs::path& out) {
  DensitiesOptions o;
  o.case_file = kCase;
  o.out = out.string();
  o.seeds = 3;
  o.quiet = true;
  return o;
}

TEST(Densities, FrictionlessConfinementIsDenserThanFrictionalForEverySeed) {
  const fs::path out = test::fresh_dir("gs_test_densities");
  testing::internal::CaptureStdout();
  ASSERT_EQ(densities_command(options(out)), 0);
  const std::string said = testing::internal::GetCapturedStdout();
  EXPECT_NE(said.find("e_min = "), std::string::npos) << said;
  auto rows = test::csv_columns(out / "densities.csv");
  ASSERT_EQ(rows["seed"].size(), 6u);  // densest seeds 1-3, then loosest seeds 1-3
  for (std::size_t k = 0; k < 3; ++k) {
    SCOPED_TRACE(k + 1);
    const double dense = rows["porosity"][k], loose = rows["porosity"][k + 3];
    EXPECT_EQ(rows["seed"][k], rows["seed"][k + 3]);
    EXPECT_LT(dense, loose - 0.02);  // measured: 0.18 against 0.22-0.23
    EXPECT_GT(rows["coordination"][k], rows["coordination"][k + 3]);
    for (std::size_t i : {k, k + 3}) {
      EXPECT_NEAR(rows["normal_stress_kPa"][i], 150.0, 1.5);  // the confinement's 1 %
      EXPECT_NEAR(rows["porosity_generated"][i], 0.30, 1e-9);
      EXPECT_NEAR(rows["void_ratio"][i], rows["porosity"][i] / (1.0 - rows["porosity"][i]), 1e-12);
    }
  }
  // The summary: mean, sd and the Student t interval of each procedure's rows;
  // t(0.975; 2) = 4.302652730.
  auto sum = test::csv_columns(out / "densities_summary.csv");
  ASSERT_EQ(sum["n"].size(), 2u);
  for (std::size_t p = 0; p < 2; ++p) {
    const double* x = &rows["porosity"][3 * p];
    const double m = (x[0] + x[1] + x[2]) / 3.0;
    const double sd = std::sqrt(
        ((x[0] - m) * (x[0] - m) + (x[1] - m) * (x[1] - m) + (x[2] - m) * (x[2] - m)) / 2.0);
    EXPECT_NEAR(sum["porosity_mean"][p], m, 1e-12);
    EXPECT_NEAR(sum["porosity_sd"][p], sd, 1e-12);
    EXPECT_NEAR(sum["porosity_ci95_high"][p], m + 4.302652730 * sd / std::sqrt(3.0), 1e-8);
  }
  // The same bytes on a rerun.
  const fs::path again = test::fresh_dir("gs_test_densities_again");
  testing::internal::CaptureStdout();
  ASSERT_EQ(densities_command(options(again)), 0);
  testing::internal::GetCapturedStdout();
  for (const char* f : {"densities.csv", "densities_summary.csv"})
    EXPECT_EQ(test::file_bytes(out / f), test::file_bytes(again / f)) << f;
  fs::remove_all(out);
  fs::remove_all(again);
}

TEST(Densities, BadOptionsAreRefusedBeforeAnythingIsWritten) {
  const fs::path out = test::fresh_dir("gs_test_densities_bad");
  DensitiesOptions o = options(out);
  o.seeds = 1;
  EXPECT_NE(test::input_error_of([&] { densities_command(o); }).find("--seeds must be >= 2"),
            std::string::npos);
  o = options(out);
  o.loose_friction = 0.0;
  EXPECT_NE(test::input_error_of([&] { densities_command(o); }).find("--loose-friction above"),
            std::string::npos);
  o = options(out);
  o.case_file = test::kSourceDir + "/studies/cases/no-such-case.json";
  EXPECT_NE(test::input_error_of([&] { densities_command(o); }).find("no-such-case.json"),
            std::string::npos);
  EXPECT_FALSE(fs::exists(out));
}

// A target after confinement (docs/densities.md) on the small case: the search's ends are `dem
// densities`' procedures (the same porosities, bit for bit), the case starts shearing within the
// tolerance of the target, reports its relative density from the limits, and resumes bitwise
// after a stop in its shear (the search replayed from its cache).
TEST(Densities, TargetRelativeDensityIsReachedAndTheCaseResumesBitwise) {
  const fs::path dir = test::fresh_dir("gs_test_target_case");
  fs::create_directories(dir);
  nlohmann::json j = load_json_file(kCase);
  j["sample"]["library"] = test::kSourceDir + "/studies/samples.json";
  j["sample"].erase("porosity");                      // generated at 0.30, as `dem densities` does
  j["sample"]["void_ratio_limits"] = {0.221, 0.292};  // the small box's (docs/densities.md)
  j["preparation"]["target_relative_density"] = 0.5;
  std::ofstream(dir / "target.json") << j.dump(1);
  const CaseConfig c = load_case((dir / "target.json").string());
  const double n_target = target_porosity(c.target);
  const nlohmann::json sum = test::run_case(c, dir / "run");
  ASSERT_FALSE(sum.is_null());
  const double n = sum["porosity_consolidated"].get<double>();
  EXPECT_LE(std::abs(n - n_target), c.target.tolerance) << n << " against " << n_target;
  const double e = n / (1.0 - n);
  EXPECT_NEAR(sum["void_ratio_consolidated"].get<double>(), e, 1e-15);
  EXPECT_NEAR(sum["relative_density_consolidated"].get<double>(), (0.292 - e) / (0.292 - 0.221),
              1e-12);
  EXPECT_TRUE(sum["preparation_target"]["reached"].get<bool>());
  EXPECT_EQ(sum["quality_reasons"].dump().find("preparation target"), std::string::npos);
  const double f = sum["target_friction"].get<double>();
  EXPECT_GT(f, 0.0);
  EXPECT_LT(f, 1.0);
  auto search = test::csv_columns(dir / "run" / "target_search.csv");
  ASSERT_GE(search["friction"].size(), 3u);
  EXPECT_EQ(search["friction"][0], 0.0);
  EXPECT_EQ(search["friction"][1], 1.0);
  EXPECT_EQ(search["porosity"].back(), n);  // here the last confinement is the one kept
  // The ends are `dem densities`' densest and loosest of seed 1.
  DensitiesOptions o = options(dir / "densities");
  o.case_file = (dir / "target.json").string();
  o.seeds = 2;
  testing::internal::CaptureStdout();
  ASSERT_EQ(densities_command(o), 0);
  testing::internal::GetCapturedStdout();
  auto rows = test::csv_columns(dir / "densities" / "densities.csv");
  EXPECT_EQ(rows["porosity"][0], search["porosity"][0]);  // densest, seed 1
  EXPECT_EQ(rows["porosity"][2], search["porosity"][1]);  // loosest, seed 1
  // Stopped in the shear and resumed: the same bytes.
  test::expect_resumes_bitwise(c, "gs_test_target_resume", {4},
                               {"summary.json", "timeseries.csv", "target_search.csv"});
  fs::remove_all(dir);
}

TEST(Densities, ConsolidationFrictionIsPartOfTheIdentityOnlyWhenGiven) {
  const nlohmann::json base = test::small_case_json(1);
  const CaseConfig plain = parse_case(base, "a.json");
  EXPECT_EQ(consolidation_friction(plain), plain.engine.contact.ball_ball.friction);
  EXPECT_FALSE(case_to_json(plain)["consolidation"].contains("friction"));
  nlohmann::json j = base;
  j["consolidation"] = {{"friction", 0.0}};
  const CaseConfig dense = parse_case(j, "b.json");
  EXPECT_EQ(consolidation_friction(dense), 0.0);
  EXPECT_EQ(case_to_json(dense)["consolidation"]["friction"], 0.0);
  j["consolidation"]["friction"] = -0.1;
  EXPECT_NE(test::input_error_of([&] {
              parse_case(j, "c.json");
            }).find("c.json: /consolidation/friction"),
            std::string::npos);
}

}  // namespace
}  // namespace gs
