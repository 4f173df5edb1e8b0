#pragma once
// Provenance written beside every result: program version, git commit of the build, threads,
// host, start time and the command line.
#include <string>

#include <nlohmann/json.hpp>

namespace gs {

nlohmann::json provenance(int threads, const std::string& command_line);
/// Writes text to `path` atomically (temporary file in the same folder, then rename).
void write_file_atomic(const std::string& path, const std::string& text);
/// Number of OpenMP threads to use: `requested` if > 0, else the OpenMP default.
int resolve_threads(int requested);

}  // namespace gs
