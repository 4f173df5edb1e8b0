#pragma once
// Running a whole case in a test: a fresh folder under the temporary directory, the case run in
// it on one thread (optionally stopped, after a checkpoint, in its shear stage), a file's bytes
// for bitwise comparisons of outputs, and a CSV's columns by name.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "case_config.hpp"
#include "direct_shear.hpp"

namespace gs::test {

/// An empty folder `name` under the temporary directory (what an earlier run left is removed).
inline std::filesystem::path fresh_dir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / name;
  std::filesystem::remove_all(dir);
  return dir;
}

/// Runs (or resumes) the case in `dir` on one thread; with `stop_advances` >= 0, stops after that
/// many advances of the shear stage (of stage `stop_stage`: 2 is the first shear stage; the
/// summary is then null).
inline nlohmann::json run_case(const CaseConfig& c, const std::filesystem::path& dir,
                               int stop_advances = -1, int stop_stage = 2) {
  CaseRunOptions o;
  o.out_dir = dir.string();
  o.progress = false;
  if (stop_advances >= 0) {
    o.stop_stage = stop_stage;
    o.stop_advances = stop_advances;
  }
  omp_set_num_threads(1);
  return run_direct_shear(c, o);
}

/// The bytes of a file ("" if it cannot be read).
inline std::string file_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Runs the case straight, then, for each of `advances`, stopped after that many advances of its
/// shear stage and resumed: `files` of the resumed run must equal the straight run's, byte for
/// byte. Folders under the temporary directory named after `tag`.
inline void expect_resumes_bitwise(const CaseConfig& c, const std::string& tag,
                                   const std::vector<int>& advances,
                                   const std::vector<std::string>& files, int stop_stage = 2) {
  const std::filesystem::path straight = fresh_dir(tag + "_straight");
  ASSERT_FALSE(run_case(c, straight).is_null());
  for (const int n : advances) {
    const std::filesystem::path d = fresh_dir(tag + "_resumed_" + std::to_string(n));
    EXPECT_TRUE(run_case(c, d, n, stop_stage).is_null())
        << "did not stop after " << n << " advances of stage " << stop_stage;
    ASSERT_TRUE(std::filesystem::exists(d / "checkpoint.h5"));
    ASSERT_FALSE(run_case(c, d).is_null());
    for (const std::string& f : files)
      EXPECT_EQ(file_bytes(d / f), file_bytes(straight / f)) << f << " after " << n;
    std::filesystem::remove_all(d);
  }
  std::filesystem::remove_all(straight);
}

/// A CSV cell as a number; NaN for text ("densest", "true") and empty cells.
inline double number_or_nan(const std::string& cell) {
  char* end = nullptr;
  const double v = std::strtod(cell.c_str(), &end);
  return end != cell.c_str() && *end == '\0' ? v : std::nan("");
}

/// A CSV file's columns by their header's names, as numbers (NaN where a cell is not one; empty
/// if the file cannot be read).
inline std::map<std::string, std::vector<double>> csv_columns(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  std::stringstream header(line);
  for (std::string cell; std::getline(header, cell, ',');) names.push_back(cell);
  std::map<std::string, std::vector<double>> cols;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::size_t k = 0;
    for (std::string cell; std::getline(ss, cell, ',') && k < names.size(); ++k)
      cols[names[k]].push_back(number_or_nan(cell));
  }
  return cols;
}

}  // namespace gs::test
