#pragma once
// Study files: a base case, named samples and a matrix of dimensions expanded into cases (the
// paper: sample x rolling_friction = 3 x 5 = 15 cases). A dimension is any case parameter, named
// by an alias (sample, rolling_friction, friction, normal_stress, seed, porosity, shear_speed) or
// by its dotted path in the case file (e.g. "contact.ball_wall.friction"); there may be any number
// of dimensions. Case ids are stable and readable: the sample name, then <label><value> per
// dimension, joined by '-' (e.g. "fine-mur0.2"). See docs/study-format.md.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "case_config.hpp"

namespace gs {

struct StudyDimension {
  std::string parameter;               ///< as written in the study file
  std::string path;                    ///< dotted path in the case JSON ("" for sample)
  std::string label;                   ///< short label used in case ids
  std::vector<nlohmann::json> values;  ///< numbers (or sample names)
};

struct StudyCase {
  std::string id;
  nlohmann::json params;  ///< dimension parameter -> value
  nlohmann::json doc;     ///< the case file this expands to
  CaseConfig config;
};

struct Study {
  std::string name;
  std::string file;  ///< the study file (absolute)
  std::vector<StudyDimension> dimensions;
  std::vector<StudyCase> cases;
  bool reuse_specimens = true;
  double checkpoint_interval_s = 300;
  int default_jobs = 0;     ///< 0: decided from the machine
  int default_threads = 0;  ///< 0: decided from the machine
};

/// Parses, validates and expands a study file. Throws InputError naming file and JSON path.
Study load_study(const std::string& path);
Study parse_study(const nlohmann::json& doc, const std::string& file);

/// Case by id (nullptr if none).
const StudyCase* find_case(const Study& s, const std::string& id);

}  // namespace gs
