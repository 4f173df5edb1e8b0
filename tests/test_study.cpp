// Study expansion: case count, ids, parameter overrides, replicates and input errors; and
// `dem study collect` on hand-written results folders (summary.csv, cells.csv, pivots).
#include <gtest/gtest.h>
#include <stdlib.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "case_config.hpp"
#include "json_input.hpp"
#include "study.hpp"
#include "study_folder.hpp"
#include "study_runner.hpp"
#include "test_support.hpp"

namespace gs {
namespace {

using test::kSamples;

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

TEST(Study, PaperMatrixExpandsToFifteenCellsOfFiveReplicatesWithReadableIds) {
  const Study s = load_study(std::string(GRANSHEAR_SOURCE_DIR) + "/studies/paper.json");
  ASSERT_EQ(s.cases.size(), 75u);
  EXPECT_EQ(s.cases[0].id, "fine-mur0");
  EXPECT_EQ(s.cases[1].id, "fine-mur0-rep2");
  EXPECT_EQ(s.cases[4].id, "fine-mur0-rep5");
  EXPECT_EQ(s.cases[5].id, "fine-mur0.1");
  EXPECT_EQ(s.cases.back().id, "sample3-mur0.4-rep5");
  // The replicates of a cell take the sample's seed and the next ones.
  for (int r = 1; r < 5; ++r)
    EXPECT_EQ(s.cases[0].config.specimen.seed + r, s.cases[r].config.specimen.seed);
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
    EXPECT_DOUBLE_EQ(c.config.max_particle_speed, 5.0);  // see the study's description
    EXPECT_DOUBLE_EQ(c.config.engine.contact.ball_ball.rolling_friction,
                     c.params["rolling_friction"].get<double>());
    EXPECT_EQ(c.config.sample, c.params["sample"].get<std::string>());
  }
  EXPECT_DOUBLE_EQ(s.cases[35].config.engine.contact.ball_ball.rolling_friction, 0.2);
  EXPECT_EQ(s.cases[35].id, "coarse-mur0.2");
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

TEST(Study, EnergyBalanceSwitchIsInTheIdentityOnlyWhenOff) {
  // "energy_balance": false reaches the engine and the case's identity; left at its default the
  // identity has no such key, as before the option (finished cases and checkpoints stay valid).
  nlohmann::json j = base_study();
  const Study on = parse_study(j, "study.json");
  ASSERT_FALSE(on.cases.empty());
  EXPECT_TRUE(on.cases[0].config.engine.energy_balance);
  EXPECT_FALSE(case_to_json(on.cases[0].config).contains("energy_balance"));
  j["base"]["energy_balance"] = false;
  const Study off = parse_study(j, "study.json");
  EXPECT_FALSE(off.cases[0].config.engine.energy_balance);
  EXPECT_EQ(case_to_json(off.cases[0].config).at("energy_balance"), false);
  EXPECT_NE(case_identity_json(off.cases[0].config), case_identity_json(on.cases[0].config));
  // Read back from the resolved form.
  EXPECT_FALSE(
      parse_case(case_to_json(off.cases[0].config), "resolved.json").engine.energy_balance);
  j["base"]["energy_balance"] = "no";
  EXPECT_NE(error_of(j).find("/energy_balance"), std::string::npos) << error_of(j);
}

TEST(Study, DimensionalKeysTakeTheirUnits) {
  // "150 kPa" is 150000 Pa, "0.5 mm" 0.0005 m, "5 mm/s" 0.005 m/s, "2.67 g/cm3" 2670 kg/m^3,
  // "150 MN/m" 1.5e8 N/m: the same doubles as the SI literals (one rounding of the decimal), so
  // the case is the same case (its identity) as one written in SI.
  nlohmann::json si = base_study();
  si["base"] = {{"normal_stress", 150000},
                {"density", 2670},
                {"box", {{"length", 0.045}, {"height", 0.02}}},
                {"contact", {{"ball_ball", {{"normal_stiffness", 1.5e8}}}}},
                {"shear", {{"speed", 0.005}, {"displacement", 0.0005}}}};
  nlohmann::json units = si;
  units["base"] = {{"normal_stress", "150 kPa"},
                   {"density", "2.67 g/cm3"},
                   {"box", {{"length", "45 mm"}, {"height", "2 cm"}}},
                   {"contact", {{"ball_ball", {{"normal_stiffness", "150 MN/m"}}}}},
                   {"shear", {{"speed", "5 mm/s"}, {"displacement", "0.5 mm"}}}};
  const Study a = parse_study(si, "study.json"), b = parse_study(units, "study.json");
  ASSERT_EQ(a.cases.size(), b.cases.size());
  EXPECT_EQ(b.cases[0].config.normal_stress, 150000.0);
  EXPECT_EQ(b.cases[0].config.shear_displacement, 0.0005);
  EXPECT_EQ(b.cases[0].config.shear_speed, 0.005);
  EXPECT_EQ(b.cases[0].config.engine.density, 2670.0);
  EXPECT_EQ(b.cases[0].config.engine.contact.ball_ball.normal_stiffness, 1.5e8);
  EXPECT_EQ(case_identity_json(a.cases[0].config), case_identity_json(b.cases[0].config));
  // An exponent in the number, spaces around it: "1.5e2 kPa".
  units["base"]["normal_stress"] = " 1.5e2   kPa ";
  EXPECT_EQ(parse_study(units, "study.json").cases[0].config.normal_stress, 150000.0);
  // A unit of another quantity, or none: the path and the units it takes.
  units["base"]["normal_stress"] = "150 mm";
  EXPECT_NE(error_of(units).find("/normal_stress: \"150 mm\": the unit \"mm\" is not one of "
                                 "Pa, kPa, MPa, GPa"),
            std::string::npos)
      << error_of(units);
  units["base"]["normal_stress"] = "150";
  EXPECT_NE(error_of(units).find("/normal_stress: expected a number (SI) or a value"),
            std::string::npos)
      << error_of(units);
}

TEST(Study, ASampleMayNameItsLibraryEntryOtherwise) {
  // "coarse-loose" is the library's coarse sand at another porosity, beside "coarse" itself: the
  // key names the sample (ids, the specimen cache), "name" the library entry.
  nlohmann::json j = base_study();
  j["samples"] = {{"coarse", {{"library", kSamples}, {"seed", 2}}},
                  {"coarse-loose",
                   {{"library", kSamples}, {"name", "coarse"}, {"porosity", 0.2}, {"seed", 2}}}};
  j["matrix"] = {{{"parameter", "sample"}, {"values", {"coarse", "coarse-loose"}}},
                 {{"parameter", "rolling_friction"}, {"values", {0.0}}}};
  const Study s = parse_study(j, "study.json");
  ASSERT_EQ(s.cases.size(), 2u);
  EXPECT_EQ(s.cases[1].id, "coarse-loose-mur0");
  EXPECT_EQ(s.cases[1].config.sample, "coarse-loose");
  EXPECT_EQ(s.cases[1].config.specimen.porosity, 0.2);
  EXPECT_EQ(s.cases[0].config.specimen.porosity, 0.15);
  EXPECT_EQ(s.cases[1].config.specimen.gradation.to_json(),
            s.cases[0].config.specimen.gradation.to_json());
  // Their identities differ (the name and the porosity), so are their specimens.
  EXPECT_NE(case_identity_json(s.cases[0].config), case_identity_json(s.cases[1].config));
  // An entry the library lacks is named at its path; "entry" belongs to case files.
  j["samples"]["coarse-loose"]["name"] = "gravel";
  EXPECT_NE(error_of(j).find("no sample \"gravel\""), std::string::npos) << error_of(j);
  j["samples"]["coarse-loose"]["name"] = "coarse";
  j["samples"]["coarse-loose"]["entry"] = "coarse";
  EXPECT_NE(error_of(j).find("/samples/coarse-loose/entry"), std::string::npos) << error_of(j);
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

TEST(Study, ReplicatesRunEachCellWithConsecutiveSeeds) {
  nlohmann::json j = base_study();
  j["replicates"] = 3;
  const Study s = parse_study(j, "study.json");
  EXPECT_EQ(s.replicates, 3);
  ASSERT_EQ(s.cases.size(), 2u * 3u * 3u);
  // Cell by cell in matrix order, replicates 1..3 in each; replicate 1 keeps the cell's id.
  const std::vector<std::string> first = {"fine-mur0", "fine-mur0-rep2", "fine-mur0-rep3",
                                          "fine-mur0.1"};
  for (std::size_t k = 0; k < first.size(); ++k) EXPECT_EQ(s.cases[k].id, first[k]);
  for (const auto& c : s.cases) {
    const std::uint64_t base_seed = c.config.sample == "fine" ? 1u : 2u;  // from the samples
    EXPECT_EQ(c.seed, base_seed + static_cast<std::uint64_t>(c.replicate - 1)) << c.id;
    EXPECT_EQ(c.config.specimen.seed, c.seed) << c.id;
    EXPECT_EQ(c.config.name, c.id);
    EXPECT_EQ(c.cell, c.replicate == 1 ? c.id : c.id.substr(0, c.id.rfind("-rep")));
  }
  const StudyCase* c = find_case(s, "coarse-mur0.2-rep3");
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->replicate, 3);
  EXPECT_EQ(c->cell, "coarse-mur0.2");
  EXPECT_EQ(c->seed, 4u);
  EXPECT_DOUBLE_EQ(c->config.engine.contact.ball_ball.rolling_friction, 0.2);
  EXPECT_EQ(c->params, find_case(s, "coarse-mur0.2")->params);
}

TEST(Study, AddingReplicatesKeepsTheCasesAlreadyRun) {
  // The cases of the study with N = 1 are replicates 1 at any N: same ids, same configuration
  // (the resolved case, which guards a case folder and its checkpoint).
  const Study one = parse_study(base_study(), "study.json");
  nlohmann::json j = base_study();
  j["replicates"] = 4;
  const Study four = parse_study(j, "study.json");
  EXPECT_EQ(one.replicates, 1);
  ASSERT_EQ(one.cases.size(), 6u);
  for (const auto& c : one.cases) {
    EXPECT_EQ(c.replicate, 1);
    EXPECT_EQ(c.cell, c.id);
    const StudyCase* same = find_case(four, c.id);
    ASSERT_NE(same, nullptr) << c.id;
    EXPECT_EQ(same->replicate, 1);
    EXPECT_EQ(case_to_json(same->config), case_to_json(c.config)) << c.id;
  }
  // And N = 4 -> 5 keeps replicates 1-4 the same way.
  j["replicates"] = 5;
  const Study five = parse_study(j, "study.json");
  for (const auto& c : four.cases)
    EXPECT_EQ(case_to_json(find_case(five, c.id)->config), case_to_json(c.config)) << c.id;
}

TEST(Study, BadReplicatesAreErrorsAtTheirJsonPath) {
  for (const nlohmann::json& bad :
       {nlohmann::json(0), nlohmann::json(-2), nlohmann::json(2.5), nlohmann::json("3"),
        nlohmann::json(true), nlohmann::json::array({3}), nlohmann::json(1e9)}) {
    nlohmann::json j = base_study();
    j["replicates"] = bad;
    const std::string e = error_of(j);
    EXPECT_NE(e.find("study.json: /replicates: "), std::string::npos) << bad.dump() << ": " << e;
  }
  nlohmann::json ok = base_study();
  ok["replicates"] = 2.0;  // a whole number written with a decimal point
  EXPECT_EQ(error_of(ok), "");
  // Seeds as a dimension: the replicates of two seed values must not overlap.
  nlohmann::json k = base_study();
  k["matrix"][1] = {{"parameter", "seed"}, {"values", {1, 3}}};
  k["replicates"] = 3;
  EXPECT_NE(error_of(k).find("/replicates: 3 replicates of the seeds 1 and 3 would share seed 3"),
            std::string::npos)
      << error_of(k);
  k["matrix"][1]["values"] = {1, 4};
  EXPECT_EQ(error_of(k), "");
}

// --- collect on hand-written results folders ---------------------------------------------------

std::filesystem::path temp_dir() {
  std::string t = (std::filesystem::temp_directory_path() / "gs-collect-XXXXXX").string();
  if (!mkdtemp(t.data())) throw std::runtime_error("mkdtemp failed");
  return t;
}

void write(const std::filesystem::path& p, const std::string& text) {
  std::filesystem::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// A CSV file as rows of column -> text, and its header.
struct Csv {
  std::vector<std::string> header;
  std::vector<std::map<std::string, std::string>> rows;
};
Csv read_csv(const std::filesystem::path& p) {
  Csv c;
  std::istringstream in(slurp(p));
  std::string line;
  const auto split = [](const std::string& l) {
    std::vector<std::string> out;
    std::string cur;
    for (char ch : l) {
      if (ch == ',') {
        out.push_back(cur);
        cur.clear();
      } else {
        cur += ch;
      }
    }
    out.push_back(cur);
    return out;
  };
  if (std::getline(in, line)) c.header = split(line);
  while (std::getline(in, line)) {
    const auto v = split(line);
    std::map<std::string, std::string> row;
    for (std::size_t k = 0; k < c.header.size() && k < v.size(); ++k) row[c.header[k]] = v[k];
    c.rows.push_back(row);
  }
  return c;
}

/// A study of one sample x two mu_r x 3 replicates (plus `extra` dimensions) whose cases are
/// "done" with hand-written summaries: peak = the given values, and a new key the collect must
/// pick up without being told (lateral_stress_ratio_initial).
struct FakeStudy {
  std::filesystem::path root, results, file;
  Study study;
};
FakeStudy fake_study(const nlohmann::json& extra_dims = nlohmann::json::array()) {
  FakeStudy f;
  f.root = temp_dir();
  f.results = f.root / "results";
  f.file = f.root / "rep.json";
  nlohmann::json j = base_study();
  j["name"] = "rep";
  j["samples"].erase("fine");
  j["matrix"] = {{{"parameter", "sample"}, {"values", {"coarse"}}},
                 {{"parameter", "rolling_friction"}, {"values", {0.0, 0.3}}}};
  for (const auto& d : extra_dims) j["matrix"].push_back(d);
  j["replicates"] = 3;
  write(f.file, j.dump(2));
  f.study = load_study(f.file.string());
  write(f.results / "study.json", nlohmann::json({{"name", "rep"}}).dump());
  return f;
}
void fake_case(const FakeStudy& f, const std::string& id, double peak, double k0) {
  const nlohmann::json sum = {{"case", id},
                              {"sample", "coarse"},
                              {"rolling_friction", 0.0},
                              {"peak_shear_stress_kPa", peak},
                              {"final_vertical_disp_mm", 0.1 * peak},
                              {"coordination_final", 3.0},
                              {"particles", 145},
                              {"lateral_stress_ratio_initial", k0},
                              {"converged", true},
                              {"specimen", {{"d50_mm", 0.5}}}};
  write(f.results / id / "summary.json", sum.dump(2));
  write(f.results / id / "status.json", R"({"state": "done", "stage": "done", "fraction": 1})");
  write(f.results / id / "timeseries.csv", "shear_disp_mm,shear_stress_kPa\n0,1\n");
}

int collect(const FakeStudy& f, std::string* out = nullptr) {
  StudyOptions o;
  o.study_file = f.file.string();
  o.results = f.results.string();
  testing::internal::CaptureStdout();
  const int rc = study_collect(o);
  const std::string text = testing::internal::GetCapturedStdout();
  if (out) *out = text;
  return rc;
}

double num(const std::string& text) {
  EXPECT_FALSE(text.empty());
  return std::stod(text);
}

TEST(StudyCollect, CellsHoldTheMeanSdAndStudentIntervalOfTheReplicates) {
  const FakeStudy f = fake_study();
  // mu_r = 0: peaks 60, 64, 71 (mean 65, sd sqrt(31)); mu_r = 0.3: 90 and 100, the third
  // replicate without a summary (running): n = 2, mean 95, sd sqrt(50).
  fake_case(f, "coarse-mur0", 60, 0.40);
  fake_case(f, "coarse-mur0-rep2", 64, 0.44);
  fake_case(f, "coarse-mur0-rep3", 71, 0.45);
  fake_case(f, "coarse-mur0.3", 90, 0.5);
  fake_case(f, "coarse-mur0.3-rep2", 100, 0.6);
  write(f.results / "coarse-mur0.3-rep3" / "status.json", R"({"state": "running"})");
  std::string out;
  ASSERT_EQ(collect(f, &out), 0);
  // collect names the case without a summary.
  EXPECT_NE(out.find("1 of 6 cases have no summary yet, left out: coarse-mur0.3-rep3"),
            std::string::npos)
      << out;

  Csv sum = read_csv(f.results / "summary.csv");
  ASSERT_EQ(sum.rows.size(), 5u);
  const std::vector<std::string> head = {"case",      "sample", "rolling_friction",
                                         "replicate", "seed",   "peak_shear_stress_kPa"};
  for (std::size_t k = 0; k < head.size(); ++k) EXPECT_EQ(sum.header[k], head[k]);
  // Every numeric top-level key of summary.json, and no other (strings, booleans, objects, the
  // dimension's own key).
  for (const std::string m : {"final_vertical_disp_mm", "coordination_final", "particles",
                              "lateral_stress_ratio_initial", "wall_seconds"})
    EXPECT_EQ(std::count(sum.header.begin(), sum.header.end(), m), 1) << m;
  for (const std::string m : {"converged", "specimen", "sample", "case"})
    EXPECT_EQ(std::count(sum.header.begin(), sum.header.end(), m), m == "case" || m == "sample")
        << m;
  EXPECT_EQ(std::count(sum.header.begin(), sum.header.end(), "rolling_friction"), 1);
  EXPECT_EQ(sum.rows[2]["case"], "coarse-mur0-rep3");
  EXPECT_EQ(sum.rows[2]["replicate"], "3");
  EXPECT_EQ(sum.rows[2]["seed"], "4");  // coarse's seed 2, + 2
  EXPECT_EQ(sum.rows[2]["peak_shear_stress_kPa"], "71");

  Csv cells = read_csv(f.results / "cells.csv");
  ASSERT_EQ(cells.rows.size(), 2u);
  auto a = cells.rows[0], b = cells.rows[1];
  EXPECT_EQ(a["cell"], "coarse-mur0");
  EXPECT_EQ(a["sample"], "coarse");
  EXPECT_EQ(a["rolling_friction"], "0");
  EXPECT_EQ(a["replicates"], "3");
  EXPECT_EQ(a["replicates_done"], "3");
  EXPECT_EQ(b["replicates_done"], "2");
  // By hand: t(0.975; 2) = 0.95 / sqrt(2 0.975 0.025) = 4.30265 (closed form for 2 degrees of
  // freedom), t(0.975; 1) = tan(0.475 pi) = 12.7062. The CSV holds the shortest exact decimal of
  // each double, so the tolerance is the computation's rounding, 1e-12 relative.
  const double t2 = 0.95 / std::sqrt(2 * 0.975 * 0.025), t1 = std::tan(0.475 * M_PI);
  const double ha = t2 * std::sqrt(31.0) / std::sqrt(3.0),
               hb = t1 * std::sqrt(50.0) / std::sqrt(2.0);
  EXPECT_DOUBLE_EQ(num(a["peak_shear_stress_kPa_mean"]), 65.0);
  EXPECT_NEAR(num(a["peak_shear_stress_kPa_sd"]), std::sqrt(31.0), 1e-12);
  EXPECT_EQ(a["peak_shear_stress_kPa_n"], "3");
  EXPECT_NEAR(num(a["peak_shear_stress_kPa_ci95_low"]), 65.0 - ha, 1e-10);
  EXPECT_NEAR(num(a["peak_shear_stress_kPa_ci95_high"]), 65.0 + ha, 1e-10);
  EXPECT_DOUBLE_EQ(num(b["peak_shear_stress_kPa_mean"]), 95.0);
  EXPECT_NEAR(num(b["peak_shear_stress_kPa_sd"]), std::sqrt(50.0), 1e-12);
  EXPECT_EQ(b["peak_shear_stress_kPa_n"], "2");
  EXPECT_NEAR(num(b["peak_shear_stress_kPa_ci95_low"]), 95.0 - hb, 1e-9);
  EXPECT_NEAR(num(b["peak_shear_stress_kPa_ci95_high"]), 95.0 + hb, 1e-9);
  // The new key, picked up as a metric like any other: 0.40, 0.44, 0.45.
  EXPECT_NEAR(num(a["lateral_stress_ratio_initial_mean"]), 1.29 / 3, 1e-15);
  EXPECT_EQ(a["particles_sd"], "0");
  // Pivots: the means and the half-widths over sample x rolling_friction.
  EXPECT_EQ(slurp(f.results / "pivot_peak_shear_stress_kPa.csv"),
            "sample\\rolling_friction,0,0.3\ncoarse,65,95\n");
  Csv ci = read_csv(f.results / "pivot_peak_shear_stress_kPa_ci95.csv");
  ASSERT_EQ(ci.rows.size(), 1u);
  EXPECT_NEAR(num(ci.rows[0]["0"]), ha, 1e-10);
  EXPECT_NEAR(num(ci.rows[0]["0.3"]), hb, 1e-9);
  std::filesystem::remove_all(f.root);
}

TEST(StudyCollect, OneReplicateGivesEmptyIntervalsAndNoCaseGivesAnEmptyCell) {
  const FakeStudy f = fake_study();
  fake_case(f, "coarse-mur0", 60, 0.4);
  std::string out;
  ASSERT_EQ(collect(f, &out), 0);
  EXPECT_NE(out.find("5 of 6 cases have no summary yet"), std::string::npos) << out;
  Csv cells = read_csv(f.results / "cells.csv");
  ASSERT_EQ(cells.rows.size(), 2u);
  auto a = cells.rows[0], b = cells.rows[1];
  EXPECT_EQ(a["peak_shear_stress_kPa_mean"], "60");
  EXPECT_EQ(a["peak_shear_stress_kPa_n"], "1");
  // n = 1: a mean, and empty (not zero) sd and interval columns.
  EXPECT_EQ(a["peak_shear_stress_kPa_sd"], "");
  EXPECT_EQ(a["peak_shear_stress_kPa_ci95_low"], "");
  EXPECT_EQ(a["peak_shear_stress_kPa_ci95_high"], "");
  EXPECT_EQ(b["replicates_done"], "0");
  EXPECT_EQ(b["peak_shear_stress_kPa_n"], "0");
  EXPECT_EQ(b["peak_shear_stress_kPa_mean"], "");
  EXPECT_EQ(slurp(f.results / "pivot_peak_shear_stress_kPa_ci95.csv"),
            "sample\\rolling_friction,0,0.3\ncoarse,,\n");
  std::filesystem::remove_all(f.root);
}

TEST(StudyCollect, MoreDimensionsGiveOnePivotPerValueOfTheOthers) {
  const FakeStudy f = fake_study({{{"parameter", "normal_stress"}, {"values", {100000, 200000}}}});
  fake_case(f, "coarse-mur0.3-sn200000", 80, 0.4);
  fake_case(f, "coarse-mur0.3-sn200000-rep2", 84, 0.4);
  fake_case(f, "coarse-mur0-sn100000", 50, 0.4);
  ASSERT_EQ(collect(f), 0);
  Csv cells = read_csv(f.results / "cells.csv");
  ASSERT_EQ(cells.rows.size(), 4u);
  EXPECT_EQ(cells.rows[3]["cell"], "coarse-mur0.3-sn200000");
  // The dimension's column names its unit (the values as in the study and the ids, Pa).
  EXPECT_EQ(cells.rows[3]["normal_stress_Pa"], "200000");
  EXPECT_EQ(cells.rows[3].count("normal_stress"), 0u);
  const std::string summary = slurp(f.results / "summary.csv");
  EXPECT_EQ(summary.substr(0, summary.find('\n'))
                .find("case,sample,rolling_friction,normal_stress_Pa,"
                      "replicate,seed,"),
            0u)
      << summary;
  EXPECT_EQ(cells.rows[3]["peak_shear_stress_kPa_mean"], "82");
  EXPECT_EQ(slurp(f.results / "pivot_peak_shear_stress_kPa-sn100000.csv"),
            "sample\\rolling_friction,0,0.3\ncoarse,50,\n");
  EXPECT_EQ(slurp(f.results / "pivot_peak_shear_stress_kPa-sn200000.csv"),
            "sample\\rolling_friction,0,0.3\ncoarse,,82\n");
  EXPECT_TRUE(std::filesystem::exists(f.results / "pivot_peak_shear_stress_kPa_ci95-sn200000.csv"));
  EXPECT_FALSE(std::filesystem::exists(f.results / "pivot_peak_shear_stress_kPa.csv"));
  std::filesystem::remove_all(f.root);
}

TEST(Study, DimensionColumnsNameTheUnitOfTheirValues) {
  EXPECT_EQ(case_parameter_unit("normal_stress"), "Pa");
  EXPECT_EQ(case_parameter_unit("consolidation.lateral_stress"), "Pa");
  EXPECT_EQ(case_parameter_unit("shear.speed"), "m_per_s");
  EXPECT_EQ(case_parameter_unit("shear.displacement"), "m");
  EXPECT_EQ(case_parameter_unit("box.length"), "m");
  EXPECT_EQ(case_parameter_unit("box.shear_plane_fraction"), "");
  EXPECT_EQ(case_parameter_unit("density"), "kg_per_m3");
  EXPECT_EQ(case_parameter_unit("contact.ball_wall.normal_stiffness"), "N_per_m_per_m");
  EXPECT_EQ(case_parameter_unit("contact.ball_ball.rolling_friction"), "");
  EXPECT_EQ(case_parameter_unit("consolidation.max_steps"), "");
  EXPECT_EQ(case_parameter_unit("output.snapshot_interval"), "m");
  nlohmann::json j = base_study();
  j["matrix"].push_back({{"parameter", "shear_speed"}, {"values", {0.005, 0.01}}});
  const Study s = parse_study(j, "units.json");
  ASSERT_EQ(s.dimensions.size(), 3u);
  EXPECT_EQ(s.dimensions[0].column, "sample");
  EXPECT_EQ(s.dimensions[1].column, "rolling_friction");
  EXPECT_EQ(s.dimensions[2].column, "shear_speed_m_per_s");
}

TEST(Study, AFinishedCasesTimeCountsItsTargetSearch) {
  // The ETA scales the finished cases' times: a case with a target after confinement spent
  // target_search_seconds before its stages (timing.json keeps the two apart).
  EXPECT_DOUBLE_EQ(case_seconds({{"wall_seconds", 250.0}, {"target_search_seconds", 120.0}}),
                   370.0);
  EXPECT_DOUBLE_EQ(case_seconds({{"wall_seconds", 250.0}}), 250.0);
  EXPECT_DOUBLE_EQ(case_seconds(nullptr), 0.0);
}

}  // namespace
}  // namespace gs
