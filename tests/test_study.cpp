// Study expansion: case count, ids, parameter overrides and input errors.
#include <gtest/gtest.h>

#include "json_input.hpp"
#include "study.hpp"

namespace gs {
namespace {

const std::string kSamples = std::string(GRANSHEAR_SOURCE_DIR) + "/studies/samples.json";

nlohmann::json base_study() {
  return {{"name", "t"},
          {"base", {{"normal_stress", 150000}, {"shear", {{"speed", 0.005}}}}},
          {"samples",
           {{"fine", {{"library", kSamples}, {"name", "fine"}, {"seed", 1}}},
            {"coarse", {{"library", kSamples}, {"name", "coarse"}, {"seed", 2}}}}},
          {"matrix",
           {{{"parameter", "sample"}, {"values", {"fine", "coarse"}}},
            {{"parameter", "rolling_friction"}, {"values", {0.0, 0.1, 0.2}}}}}};
}

std::string error_of(const nlohmann::json& j) {
  try {
    parse_study(j, "study.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Study, PaperMatrixExpandsToFifteenCasesWithReadableIds) {
  const Study s = load_study(std::string(GRANSHEAR_SOURCE_DIR) + "/studies/paper.json");
  ASSERT_EQ(s.cases.size(), 15u);
  EXPECT_EQ(s.cases.front().id, "fine-mur0");
  EXPECT_EQ(s.cases[1].id, "fine-mur0.1");
  EXPECT_EQ(s.cases.back().id, "sample3-mur0.4");
  for (const auto& c : s.cases) {
    // The paper's Table 1 everywhere, mu_r from the matrix.
    EXPECT_DOUBLE_EQ(c.config.engine.contact.ball_ball.normal_stiffness, 1.5e8);
    EXPECT_DOUBLE_EQ(c.config.engine.contact.ball_ball.shear_stiffness, 1.0e8);
    EXPECT_DOUBLE_EQ(c.config.engine.contact.ball_ball.friction, 0.5);
    EXPECT_DOUBLE_EQ(c.config.engine.contact.ball_wall.friction, 0.0);
    EXPECT_DOUBLE_EQ(c.config.engine.contact.ball_wall.rolling_friction, 0.0);
    EXPECT_DOUBLE_EQ(c.config.engine.density, 2670.0);
    EXPECT_DOUBLE_EQ(c.config.engine.local_damping, 0.7);
    EXPECT_DOUBLE_EQ(c.config.specimen.porosity, 0.15);
    EXPECT_DOUBLE_EQ(c.config.normal_stress, 150e3);
    EXPECT_DOUBLE_EQ(c.config.shear_speed, 0.005);
    EXPECT_DOUBLE_EQ(c.config.shear_displacement, 0.002);
    EXPECT_DOUBLE_EQ(c.config.box.length, 0.045);
    EXPECT_DOUBLE_EQ(c.config.box.height, 0.020);
    EXPECT_DOUBLE_EQ(c.config.engine.contact.ball_ball.rolling_friction,
                     c.params["rolling_friction"].get<double>());
    EXPECT_EQ(c.config.sample, c.params["sample"].get<std::string>());
  }
  EXPECT_DOUBLE_EQ(s.cases[7].config.engine.contact.ball_ball.rolling_friction, 0.2);
  EXPECT_EQ(s.cases[7].id, "coarse-mur0.2");
}

TEST(Study, OverridesAnyParameterAndMoreThanTwoDimensions) {
  nlohmann::json j = base_study();
  j["matrix"].push_back({{"parameter", "normal_stress"}, {"values", {100000, 200000}}});
  j["matrix"].push_back({{"parameter", "contact.ball_wall.friction"}, {"values", {0.0, 0.25}}});
  const Study s = parse_study(j, "study.json");
  ASSERT_EQ(s.cases.size(), 2u * 3u * 2u * 2u);
  const StudyCase* c = find_case(s, "coarse-mur0.2-sn200000-friction0.25");
  ASSERT_NE(c, nullptr);
  EXPECT_DOUBLE_EQ(c->config.normal_stress, 200000.0);
  EXPECT_DOUBLE_EQ(c->config.engine.contact.ball_wall.friction, 0.25);
  EXPECT_DOUBLE_EQ(c->config.engine.contact.ball_ball.rolling_friction, 0.2);
  EXPECT_EQ(c->config.specimen.seed, 2u);  // from the sample entry
  EXPECT_DOUBLE_EQ(c->config.specimen.gradation.diameter_mm.front(), 0.35);
  // The base applies to every case, the matrix overrides it.
  EXPECT_DOUBLE_EQ(find_case(s, "fine-mur0-sn100000-friction0")->config.shear_speed, 0.005);
  // Seeds as a dimension.
  nlohmann::json k = base_study();
  k["matrix"][1] = {{"parameter", "seed"}, {"values", {1, 2, 3}}};
  const Study t = parse_study(k, "study.json");
  EXPECT_EQ(t.cases.size(), 6u);
  EXPECT_EQ(find_case(t, "fine-seed3")->config.specimen.seed, 3u);
}

TEST(Study, BadMatricesAreErrorsNamingTheJsonPath) {
  const auto with = [](auto edit) {
    nlohmann::json j = base_study();
    edit(j);
    return error_of(j);
  };
  EXPECT_NE(with([](auto& j) { j["matrix"] = nlohmann::json::array(); }).find("/matrix"),
            std::string::npos);
  EXPECT_NE(with([](auto& j) {
              j["matrix"][1]["values"] = nlohmann::json::array();
            }).find("/matrix/1/values"),
            std::string::npos);
  EXPECT_NE(with([](auto& j) {
              j["matrix"][1]["parameter"] = "rolling_frictoin";
            }).find("/matrix/1/parameter"),
            std::string::npos);
  EXPECT_NE(
      with([](auto& j) { j["matrix"][1]["parameter"] = "sample"; }).find("already a dimension"),
      std::string::npos);
  EXPECT_NE(with([](auto& j) {
              j["matrix"][0]["values"] = {"fine", "medium"};
            }).find("/matrix/0/values/1"),
            std::string::npos);
  EXPECT_NE(with([](auto& j) {
              j["matrix"][1]["values"] = {0.1, 0.1};
            }).find("duplicate"),
            std::string::npos);
  EXPECT_NE(with([](auto& j) {
              j["matrix"][1]["values"] = {0.1, "x"};
            }).find("/matrix/1/values/1"),
            std::string::npos);
  EXPECT_NE(with([](auto& j) { j["base"]["sample"] = "fine"; }).find("/base/sample"),
            std::string::npos);
  EXPECT_NE(with([](auto& j) { j["bogus"] = 1; }).find("/bogus: unknown key"), std::string::npos);
  EXPECT_NE(with([](auto& j) { j.erase("name"); }).find("missing key \"name\""), std::string::npos);
  // A value that makes an impossible case: the case is named.
  EXPECT_NE(with([](auto& j) {
              j["matrix"][1]["values"] = {0.1, -0.2};
            }).find("(case fine-mur-0.2)"),
            std::string::npos);
  EXPECT_NE(with([](auto& j) { j["base"]["shear"]["sped"] = 1; }).find("/shear/sped: unknown key"),
            std::string::npos);
  EXPECT_EQ(error_of(base_study()), "");
}

}  // namespace
}  // namespace gs
