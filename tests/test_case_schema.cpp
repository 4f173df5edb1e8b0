// The case's schema (src/case_schema.hpp) against what it replaced: the identity JSON of every case
// the repository holds and the answer to every fuzz seed of a case are those of the hand-written
// parser and writer (tests/data/case_schema_reference.json, written by them before the schema);
// docs/case-format.md lists every key with the schema's unit and default; a study's columns keep
// their units.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "case_config.hpp"
#include "case_schema.hpp"
#include "direct_shear.hpp"
#include "json_input.hpp"
#include "study.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;

const fs::path kSource = GRANSHEAR_SOURCE_DIR;
const fs::path kReference = kSource / "tests/data/case_schema_reference.json";

std::string source_relative(const fs::path& p) {
  return p.lexically_relative(kSource).generic_string();
}

/// FNV-1a, 64 bits, in hexadecimal: a text's stable hash.
std::string fnv1a(const std::string& text) {
  std::uint64_t h = 14695981039346656037ull;
  for (const unsigned char ch : text) h = (h ^ ch) * 1099511628211ull;
  std::ostringstream out;
  out << std::hex << h;
  return out.str();
}

std::vector<fs::path> sorted_files(const fs::path& dir, bool recursive) {
  std::vector<fs::path> out;
  const auto add = [&](const fs::directory_entry& e) {
    if (e.is_regular_file() && e.path().extension() == ".json") out.push_back(e.path());
  };
  if (recursive)
    for (const auto& e : fs::recursive_directory_iterator(dir)) add(e);
  else
    for (const auto& e : fs::directory_iterator(dir)) add(e);
  std::sort(out.begin(), out.end());
  return out;
}

/// What the repository's cases are as case_to_json and case_to_json_all_keys write them, and the
/// cache keys of their stages (Stage::cache_inputs): every
/// case file of studies/cases/ and every case of every study under studies/ (key: the file, with
/// the study's case id). The first case of each file in full, the others by the hashes of the
/// texts (the reference stays small).
std::map<std::string, nlohmann::json> repository_cases() {
  std::map<std::string, nlohmann::json> out;
  std::set<std::string> files;
  const auto add = [&](const std::string& file, const std::string& key, const CaseConfig& c) {
    std::map<std::string, std::string> texts = {
        {"case_to_json", case_to_json(c).dump()},
        {"case_to_json_all_keys", case_to_json_all_keys(c).dump()}};
    for (const auto& stage : direct_shear_stages(c))
      texts["cache_inputs " + stage->name()] = stage->cache_inputs().dump();
    const bool full = files.insert(file).second;
    for (const auto& [what, text] : texts) out[key][what] = full ? text : fnv1a(text);
  };
  for (const auto& p : sorted_files(kSource / "studies/cases", false))
    add(source_relative(p), source_relative(p), load_case(p.string()));
  for (const auto& p : sorted_files(kSource / "studies", true)) {
    if (p.parent_path().filename() == "cases") continue;
    if (!load_json_file(p.string()).contains("matrix")) continue;  // samples.json
    const Study s = load_study(p.string());
    for (const auto& sc : s.cases)
      add(source_relative(p), source_relative(p) + "#" + sc.id, sc.config);
  }
  return out;
}

std::string answer_of(const nlohmann::json& doc) {
  try {
    return "ok " + case_to_json(parse_case(doc, "/nonexistent/fuzz/case.json")).dump();
  } catch (const InputError& e) {
    return std::string("error ") + e.what();
  }
}

/// The answer of parse_case to every seed of the case fuzzer: the identity JSON it accepts, or
/// the message of the first error it finds (the order of the checks shows in it). The file is
/// named by an absolute path, so that messages naming a library path do not depend on the folder
/// the test runs in.
std::map<std::string, std::string> corpus_answers() {
  std::map<std::string, std::string> out;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(kSource / "tests/fuzz/corpus/case"))
    if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& p : files) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    const nlohmann::json doc = nlohmann::json::parse(ss.str(), nullptr, false);
    if (doc.is_discarded()) continue;
    out[p.filename().string()] = answer_of(doc);
  }
  return out;
}

/// The JSON pointers of the leaves of every key a case writes, and one unknown key in each object.
std::vector<nlohmann::json::json_pointer> mutation_points() {
  std::vector<nlohmann::json::json_pointer> out;
  const nlohmann::json flat = case_to_json_all_keys(CaseConfig{}).flatten();
  std::set<std::string> objects = {""};
  for (const auto& [key, v] : flat.items()) {
    if (key.find("/gradation_mm") != std::string::npos) continue;
    out.emplace_back(key);
    objects.insert(nlohmann::json::json_pointer(key).parent_pointer().to_string());
  }
  for (const auto& o : objects) out.emplace_back(o + "/zzz");
  return out;
}

/// parse_case's answer to a valid case with one key, or two keys, given a bad value: each value
/// of a few of every kind at every key, and "x" at every pair of keys (the first error found).
/// Accepted cases and the pairs by the hashes of the answers.
std::map<std::string, std::string> mutation_answers() {
  const nlohmann::json base =
      load_json_file((kSource / "tests/fuzz/corpus/case/every_key.json").string());
  const auto points = mutation_points();
  const std::vector<nlohmann::json> values = {"x", -1, 0, 0.5, 1, 2.5, true, "case", "5 mm"};
  std::map<std::string, std::string> out;
  for (const auto& p : points)
    for (const auto& v : values) {
      nlohmann::json doc = base;
      doc[p] = v;
      const std::string a = answer_of(doc);
      out[p.to_string() + " = " + v.dump()] = a.starts_with("ok ") ? "ok " + fnv1a(a) : a;
    }
  for (std::size_t i = 0; i < points.size(); ++i)
    for (std::size_t k = i + 1; k < points.size(); ++k) {
      nlohmann::json doc = base;
      doc[points[i]] = "x";
      doc[points[k]] = "x";
      out[points[i].to_string() + " " + points[k].to_string()] = fnv1a(answer_of(doc));
    }
  return out;
}

nlohmann::json current_answers() {
  nlohmann::json j;
  j["cases"] = repository_cases();
  j["corpus"] = corpus_answers();
  j["mutations"] = mutation_answers();
  return j;
}

// GRANSHEAR_WRITE_CASE_REFERENCE=1 writes the reference (from the hand-written parser and writer
// it was made with; not to be rewritten to make a change pass).
TEST(CaseSchema, WriteReference) {
  const char* w = getenv("GRANSHEAR_WRITE_CASE_REFERENCE");
  if (!w || std::string(w) != "1") GTEST_SKIP() << "GRANSHEAR_WRITE_CASE_REFERENCE is not 1";
  fs::create_directories(kReference.parent_path());
  std::ofstream(kReference) << current_answers().dump(1) << "\n";
}

TEST(CaseSchema, IdentityOfEveryRepositoryCaseIsUnchanged) {
  const nlohmann::json ref = load_json_file(kReference.string());
  const std::map<std::string, nlohmann::json> now = repository_cases();
  ASSERT_EQ(now.size(), ref["cases"].size());
  for (const auto& [key, j] : now) {
    ASSERT_TRUE(ref["cases"].contains(key)) << key;
    EXPECT_EQ(j, ref["cases"][key]) << key;
  }
}

TEST(CaseSchema, AnswerToEveryBadValueIsUnchanged) {
  const nlohmann::json ref = load_json_file(kReference.string());
  const std::map<std::string, std::string> now = mutation_answers();
  ASSERT_EQ(now.size(), ref["mutations"].size());
  for (const auto& [key, answer] : now) {
    ASSERT_TRUE(ref["mutations"].contains(key)) << key;
    EXPECT_EQ(answer, ref["mutations"][key].get<std::string>()) << key;
  }
}

TEST(CaseSchema, AnswerToEveryFuzzSeedIsUnchanged) {
  const nlohmann::json ref = load_json_file(kReference.string());
  const std::map<std::string, std::string> now = corpus_answers();
  ASSERT_EQ(now.size(), ref["corpus"].size());
  for (const auto& [key, answer] : now) {
    ASSERT_TRUE(ref["corpus"].contains(key)) << key;
    EXPECT_EQ(answer, ref["corpus"][key].get<std::string>()) << key;
  }
}

// The cache keys of the prepare and consolidate stages as they were written by hand before the
// schema's tags chose their keys (direct_shear.cpp).
nlohmann::json prepare_key_before(const CaseConfig& c) {
  nlohmann::json j = case_to_json(c);
  nlohmann::json k = {{"algorithm", "radius-expansion-2"},
                      {"sample", j["sample"]},
                      {"box", j["box"]},
                      {"preparation", j["preparation"]},
                      {"density", j["density"]},
                      {"contact", j["contact"]},
                      {"local_damping", j["local_damping"]},
                      {"mass_scale", j["mass_scale"]},
                      {"skin_fraction", j["skin_fraction"]},
                      {"timestep", j["timestep"]}};
  if (j.contains("density_scaling_diameter"))
    k["density_scaling_diameter"] = j["density_scaling_diameter"];
  k["contact"]["ball_ball"].erase("friction");
  k["contact"]["ball_ball"].erase("rolling_friction");
  k["contact"]["ball_wall"].erase("rolling_friction");
  return k;
}

nlohmann::json consolidate_key_before(const CaseConfig& c) {
  const nlohmann::json j = case_to_json(c);
  nlohmann::json contact = j["contact"];
  contact["ball_ball"]["rolling_friction"] = consolidation_rolling(c);
  return {{"normal_stress", j["normal_stress"]},
          {"consolidation", j["consolidation"]},
          {"rolling_friction", consolidation_rolling(c)},
          {"contact", contact},
          {"servo", j["servo"]}};
}

// Every case the fuzz seeds and the single bad values leave valid, and a few more: the stages'
// cache keys are those of before, byte for byte.
TEST(CaseSchema, StageCacheKeysAreThoseOfBefore) {
  std::vector<nlohmann::json> docs;
  for (const auto& e : fs::directory_iterator(kSource / "tests/fuzz/corpus/case")) {
    std::ifstream in(e.path(), std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    const nlohmann::json doc = nlohmann::json::parse(ss.str(), nullptr, false);
    if (!doc.is_discarded()) docs.push_back(doc);
  }
  const nlohmann::json base =
      load_json_file((kSource / "tests/fuzz/corpus/case/every_key.json").string());
  for (const auto& p : mutation_points())
    for (const nlohmann::json& v : {nlohmann::json(0.5), nlohmann::json(1), nlohmann::json("case"),
                                    nlohmann::json("mean_flow"), nlohmann::json("fixed")}) {
      nlohmann::json doc = base;
      doc[p] = v;
      docs.push_back(doc);
    }
  int checked = 0;
  for (const auto& doc : docs) {
    CaseConfig c;
    try {
      c = parse_case(doc, "/nonexistent/fuzz/case.json");
    } catch (const InputError&) {
      continue;
    }
    const StageList stages = direct_shear_stages(c);
    EXPECT_EQ(stages.at(0)->cache_inputs().dump(), prepare_key_before(c).dump()) << doc.dump();
    EXPECT_EQ(stages.at(1)->cache_inputs().dump(), consolidate_key_before(c).dump()) << doc.dump();
    ++checked;
  }
  EXPECT_GT(checked, 100);
}

// --- the schema itself -----------------------------------------------------------------------

TEST(CaseSchema, KeysAreUniqueAndEachObjectsKeysTogether) {
  std::set<std::string> paths, groups_done;
  std::string group;
  for (const CaseKey& k : case_schema()) {
    EXPECT_TRUE(paths.insert(k.path).second) << "twice: " << k.path;
    EXPECT_FALSE(k.description.empty()) << k.path;
    EXPECT_TRUE(k.description.ends_with("]")) << k.path << ": the description ends with its unit";
    if (k.kind == KeyKind::special && !k.read_elsewhere) {
      EXPECT_TRUE(k.read) << k.path;
    }
    if (k.kind == KeyKind::choice) {
      EXPECT_FALSE(k.choices.empty()) << k.path;
    }
    if (k.kind != KeyKind::special) {
      EXPECT_TRUE(k.get && k.set) << k.path;
    }
    if (k.read_elsewhere) continue;
    // parse_case opens each object once: its keys must follow each other.
    if (k.group() != group) {
      groups_done.insert(group);
      group = k.group();
      if (!group.empty()) {
        EXPECT_FALSE(groups_done.contains(group)) << k.path;
      }
    }
  }
}

TEST(CaseSchema, SetOfGetChangesNothing) {
  CaseConfig c = load_case((kSource / "studies/cases/small-coarse.json").string());
  const std::string before = case_to_json_all_keys(c).dump();
  for (const CaseKey& k : case_schema())
    if (k.set) k.set(c, k.get(c));
  // The two keys whose value is resolved (lateral_stress_target, shear_local_damping) now hold
  // it; the identity is the same.
  EXPECT_EQ(case_to_json_all_keys(c).dump(), before);
}

TEST(CaseSchema, FindsJsonAndDottedPaths) {
  ASSERT_NE(find_case_key("shear/speed"), nullptr);
  EXPECT_EQ(find_case_key("shear.speed"), find_case_key("shear/speed"));
  EXPECT_EQ(find_case_key("shear/speed")->column_unit(), "m_per_s");
  EXPECT_EQ(find_case_key("contact.ball_wall.normal_stiffness")->column_unit(), "N_per_m_per_m");
  EXPECT_EQ(find_case_key("shear/sped"), nullptr);
}

// --- the study's column units ----------------------------------------------------------------

// The units case_parameter_unit gave before the schema (from its list of key names), for every
// numeric key; density_scaling_diameter, a length, got none there (its key was not in the list;
// no study varies it) and gets its unit from the schema.
TEST(CaseSchema, ColumnUnitsAreThoseOfBefore) {
  const std::map<std::string, std::string> before = {
      {"box.extension_length", "m"},
      {"box.height", "m"},
      {"box.length", "m"},
      {"box.shear_plane_fraction", ""},
      {"box.upper_wall_extra", ""},
      {"consolidation.check_interval", ""},
      {"consolidation.consecutive_checks", ""},
      {"consolidation.friction", ""},       // added with the key (limit densities)
      {"preparation.target_porosity", ""},  // added with the keys (density after confinement)
      {"preparation.target_relative_density", ""},
      {"preparation.target_tolerance", ""},
      {"preparation.target_max_confinements", ""},
      {"sample.void_ratio_limits", ""},  // a pair, no column
      {"consolidation.equilibrium_ratio", ""},
      {"consolidation.lateral", ""},
      {"consolidation.lateral_stress", "Pa"},
      {"consolidation.max_steps", ""},
      {"consolidation.min_steps", ""},
      {"consolidation.rolling_friction", ""},
      {"consolidation.stress_tolerance", ""},
      {"contact.ball_ball.friction", ""},
      {"contact.ball_ball.normal_damping", ""},
      {"contact.ball_ball.normal_stiffness", "N_per_m_per_m"},
      {"contact.ball_ball.rolling_friction", ""},
      {"contact.ball_ball.shear_damping", ""},
      {"contact.ball_ball.shear_stiffness", "N_per_m_per_m"},
      {"contact.ball_wall.friction", ""},
      {"contact.ball_wall.normal_damping", ""},
      {"contact.ball_wall.normal_stiffness", "N_per_m_per_m"},
      {"contact.ball_wall.rolling_friction", ""},
      {"contact.ball_wall.shear_damping", ""},
      {"contact.ball_wall.shear_stiffness", "N_per_m_per_m"},
      {"density", "kg_per_m3"},
      {"density_scaling_diameter", "m"},  // "" before
      {"energy_balance", ""},
      {"local_damping", ""},
      {"mass_scale", ""},
      {"max_particle_speed", "m_per_s"},
      {"name", ""},
      {"normal_stress", "Pa"},
      {"output.circle_cols", ""},
      {"output.circle_rows", ""},
      {"output.interval", "m"},
      {"output.map_nx", ""},
      {"output.map_ny", ""},
      {"output.profile_bins", ""},
      {"output.shear_band_half_width", "m"},
      {"output.snapshot_interval", "m"},
      {"preparation.equilibrium_ratio", ""},
      {"preparation.expansion_increments", ""},
      {"preparation.friction", ""},
      {"preparation.max_equilibrium_steps", ""},
      {"preparation.placement_radius_factor", ""},
      {"preparation.steps_per_increment", ""},
      {"sample.name", ""},
      {"sample.porosity", ""},
      {"sample.seed", ""},
      {"servo.gain", ""},
      {"servo.lateral_gain", ""},
      {"servo.lateral_max_speed", "m_per_s"},
      {"servo.max_speed", "m_per_s"},
      {"shear.cycles", ""},  // added with the keys (cyclic shear)
      {"shear.cyclic_amplitude", "m"},
      {"shear.cyclic_stress_amplitude", "Pa"},
      {"shear.damping_reference", ""},
      {"shear.displacement", "m"},
      {"shear.local_damping", ""},
      {"shear.platen", ""},           // added with the key (constant volume), dimensionless
      {"shear.protocol", ""},         // added with the key (the protocol as data): no column
      {"shear.reconsolidate", ""},    // added with the key (a rest before a stage)
      {"shear.reload_stresses", ""},  // added with the key (multi-stage loading): a list, no column
      {"shear.speed", "m_per_s"},
      {"shear.stage_end_after_peak", "m"},  // added with the key (multi-stage at the peak)
      {"shear.steady_ratio_change", ""},    // added with the keys (critical state)
      {"shear.steady_volume_change", ""},
      {"shear.steady_window", "m"},
      {"shear.until", ""},
      {"skin_fraction", ""},
      {"timestep.safety", ""},
  };
  for (const auto& [path, unit] : before) EXPECT_EQ(case_parameter_unit(path), unit) << path;
  // Every key a study's matrix can name is in the list.
  for (const CaseKey& k : case_schema()) {
    if (!k.get || k.path == "sample/gradation_mm") continue;
    std::string dotted = k.path;
    std::replace(dotted.begin(), dotted.end(), '/', '.');
    EXPECT_TRUE(before.contains(dotted)) << dotted;
  }
}

// scripts/results.py strips the unit suffixes of the columns it reads: it must know every unit.
TEST(CaseSchema, ResultsScriptKnowsEveryColumnUnit) {
  std::ifstream in(kSource / "scripts/results.py");
  std::string line, suffixes;
  while (std::getline(in, line))
    if (line.starts_with("UNIT_SUFFIXES = ")) suffixes = line;
  ASSERT_FALSE(suffixes.empty());
  for (const CaseKey& k : case_schema()) {
    if (k.column_unit().empty()) continue;
    EXPECT_NE(suffixes.find("\"_" + k.column_unit() + "\""), std::string::npos) << k.path;
  }
}

// --- docs/case-format.md ---------------------------------------------------------------------

struct DocKey {
  std::string unit, default_text, allowed;
};

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(' ');
  const auto e = s.find_last_not_of(' ');
  return b == std::string::npos ? "" : s.substr(b, e - b + 1);
}

std::vector<std::string> cells_of(const std::string& row) {
  std::vector<std::string> out;
  std::string cur;
  for (std::size_t i = 1; i < row.size(); ++i) {
    if (row[i] == '|') {
      out.push_back(trim(cur));
      cur.clear();
    } else {
      cur += row[i];
    }
  }
  return out;
}

/// The `quoted` names of a cell.
std::vector<std::string> backticked(const std::string& cell) {
  std::vector<std::string> out;
  for (std::size_t b = cell.find('`'); b != std::string::npos; b = cell.find('`', b + 1)) {
    const std::size_t e = cell.find('`', b + 1);
    if (e == std::string::npos) break;
    out.push_back(cell.substr(b + 1, e - b - 1));
    b = e;
  }
  return out;
}

std::vector<std::string> split_list(const std::string& cell, std::size_t n) {
  if (n == 1) return {cell};
  std::vector<std::string> out;
  std::size_t b = 0;
  for (std::size_t e = cell.find(", "); e != std::string::npos; e = cell.find(", ", b)) {
    out.push_back(cell.substr(b, e - b));
    b = e + 2;
  }
  out.push_back(cell.substr(b));
  return out;
}

/// The key tables of docs/case-format.md's "Keys": JSON path -> unit and default, one table per
/// object ("### Top level", "### `box`", ...; the contact table has a default per family).
std::map<std::string, DocKey> doc_keys() {
  std::ifstream in(kSource / "docs/case-format.md");
  std::map<std::string, DocKey> out;
  std::string line, group;
  bool keys = false;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    if (line.starts_with("## ")) keys = line == "## Keys";
    if (!keys) continue;
    if (line.starts_with("### ")) {
      const auto q = backticked(line);
      group = q.empty() ? "" : q.front() + "/";
      header.clear();
      continue;
    }
    if (!line.starts_with("|")) {
      header.clear();
      continue;
    }
    const auto cells = cells_of(line);
    if (header.empty()) {
      header = cells;
      continue;
    }
    if (cells.front().starts_with("---")) continue;
    const auto names = backticked(cells.front());
    for (std::size_t col = 0; col < header.size() && col < cells.size(); ++col) {
      const std::string& h = header[col];
      if (!h.ends_with("default")) continue;
      const auto family = backticked(h);  // the contact table: `ball_ball` default, `ball_wall` ...
      const std::string prefix = group + (family.empty() ? "" : family.front() + "/");
      const auto defaults = split_list(cells[col], names.size());
      for (std::size_t i = 0; i < names.size(); ++i) {
        DocKey& d = out[prefix + names[i]];
        d.default_text = i < defaults.size() ? defaults[i] : "";
        for (std::size_t u = 0; u < header.size(); ++u)
          if (header[u] == "unit") d.unit = cells[u];
        for (std::size_t u = 0; u < header.size(); ++u)
          if (header[u] == "allowed" && u < cells.size()) d.allowed = cells[u];
      }
    }
  }
  return out;
}

bool unit_agrees(const CaseKey& k, const std::string& doc) {
  if (k.unit.empty())
    return doc == "-" || doc.starts_with("- (") || (k.kind == KeyKind::integer && doc == "steps");
  return doc == k.unit || doc.starts_with(k.unit + " (");
}

bool default_agrees(const CaseKey& k, const std::string& doc) {
  if (!k.default_text.empty()) return doc == k.default_text;
  const nlohmann::json v = k.default_value();
  if (v.is_boolean()) return doc == (v.get<bool>() ? "true" : "false");
  if (v.is_string()) return doc == "`\"" + v.get<std::string>() + "\"`";
  if (v.is_number()) {
    const std::string number = doc.substr(0, doc.find(' '));  // "0 (set per case)"
    try {
      return std::stod(number) == v.get<double>();
    } catch (const std::exception&) {
      return false;
    }
  }
  return false;
}

/// The doc's "allowed" begins with the bound ("> 0", "0 < n < 1", "integer >= 1", ...).
bool bound_agrees(const CaseKey& k, const std::string& doc) {
  const auto starts = [&](const char* pattern) {
    return std::regex_search(doc, std::regex(std::string("^(") + pattern + ")"));
  };
  switch (k.bound) {
    case KeyBound::none:
      return true;
    case KeyBound::positive:
      return starts("> 0");
    case KeyBound::non_negative:
      return starts(">= 0|a number >= 0");
    case KeyBound::open_fraction:
      return starts("0 < \\w+ < 1");
    case KeyBound::fraction_from_zero:
      return starts("0 <= \\w+ < 1|\\[0, 1\\)");
    case KeyBound::fraction_to_one:
      return starts("0 < \\w+ <= 1");
    case KeyBound::positive_integer:
      return starts("integers? >= 1");
    case KeyBound::non_negative_integer:
      return starts("(integer )?>= 0");
  }
  return false;
}

TEST(CaseSchema, DocListsEveryKeyWithItsUnitDefaultAndBound) {
  const std::map<std::string, DocKey> doc = doc_keys();
  ASSERT_GT(doc.size(), 50u);
  for (const CaseKey& k : case_schema()) {
    const auto it = doc.find(k.path);
    ASSERT_NE(it, doc.end()) << k.path << " is not in docs/case-format.md's tables";
    EXPECT_TRUE(unit_agrees(k, it->second.unit))
        << k.path << ": unit \"" << k.unit << "\", the doc's \"" << it->second.unit << "\"";
    EXPECT_TRUE(default_agrees(k, it->second.default_text))
        << k.path << ": default " << k.default_value().dump() << " \"" << k.default_text
        << "\", the doc's \"" << it->second.default_text << "\"";
    EXPECT_TRUE(bound_agrees(k, it->second.allowed))
        << k.path << ": the doc allows \"" << it->second.allowed << "\"";
  }
}

TEST(CaseSchema, EveryKeyOfTheDocIsInTheSchema) {
  for (const auto& [path, d] : doc_keys()) {
    // The objects of the top-level table (box, shear, ...) are the groups of their keys.
    bool group = false;
    for (const CaseKey& k : case_schema()) group = group || k.path.starts_with(path + "/");
    EXPECT_TRUE(find_case_key(path) || group) << path << " is in the doc, not in the schema";
  }
}

}  // namespace
}  // namespace gs
