#pragma once
// Reading and writing the files of a study's results folder, shared by `dem study collect`
// (study_runner.cpp) and the envelopes (envelope.cpp).
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace gs {

/// The JSON document in `p`; null if the file is missing or not JSON (a case not yet run, or
/// one whose file is being written).
nlohmann::json read_json_or_null(const std::filesystem::path& p);

/// A summary value as a number; NaN if it is missing, null or not a number.
double summary_number(const nlohmann::json& summary, const std::string& key);

/// A number for a CSV cell: the shortest text that reads back to the same double; empty for NaN
/// and infinities (pandas reads an empty cell as NaN).
std::string csv_number(double v);

}  // namespace gs
