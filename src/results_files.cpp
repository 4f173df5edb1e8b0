#include "results_files.hpp"

#include <cmath>
#include <fstream>
#include <limits>

#include <fmt/format.h>

namespace gs {

nlohmann::json read_json_or_null(const std::filesystem::path& p) {
  std::ifstream in(p);
  if (!in) return nullptr;
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception&) {
    return nullptr;
  }
}

double summary_number(const nlohmann::json& summary, const std::string& key) {
  const auto it = summary.find(key);
  return it != summary.end() && it->is_number() ? it->get<double>()
                                                : std::numeric_limits<double>::quiet_NaN();
}

std::string csv_number(double v) {
  return std::isfinite(v) ? fmt::format("{}", v) : std::string();
}

}  // namespace gs
