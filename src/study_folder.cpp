// The results folder of a study: where it is, its guard (study.json) and the cases' status files
// (study_folder.hpp).
#include "study_folder.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>

#include "case_config.hpp"
#include "case_lock.hpp"
#include "direct_shear.hpp"
#include "json_input.hpp"
#include "provenance.hpp"
#include "results_files.hpp"
#include "study.hpp"

namespace gs {

namespace fs = std::filesystem;

fs::path results_dir(const std::string& results, const Study& s) {
  return results.empty() ? fs::path("runs") / s.name : fs::path(results);
}

void claim_results_dir(const Study& s, const fs::path& dir, bool write) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw InputError(
        fmt::format("{}: --results {} is a file, not a folder; choose another --results folder",
                    s.file, dir.string()));
  const nlohmann::json held = read_json_or_null(dir / "study.json");
  if (!held.is_null()) {
    if (held.value("name", "") != s.name)
      throw InputError(fmt::format(
          "{}: the results folder {} holds another study (\"{}\"); choose another --results folder",
          s.file, dir.string(), held.value("name", "?")));
  } else if (fs::exists(dir) && !fs::is_empty(dir)) {
    throw InputError(
        fmt::format("{}: the results folder {} is not empty and holds no study; choose another "
                    "--results folder",
                    s.file, dir.string()));
  }
  // Every case that ran with another configuration, and what differs (the JSON paths, the value it
  // ran with and the study's now).
  std::vector<std::string> changed;
  for (const auto& c : s.cases) {
    const nlohmann::json was = read_json_or_null(dir / c.id / "config.resolved.json");
    if (was.is_null()) continue;
    // Only the sanity bound may differ, and only upwards (case_identity_json).
    const nlohmann::json a = case_identity_json(was), b = case_identity_json(c.config);
    if (a == b) continue;
    std::vector<std::string> keys;
    for (const auto& op : nlohmann::json::diff(a, b)) {
      const std::string path = op.value("path", "");
      const nlohmann::json::json_pointer ptr(path);
      const std::string before = a.contains(ptr) ? a.at(ptr).dump() : "(none)";
      const std::string after = b.contains(ptr) ? b.at(ptr).dump() : "(none)";
      keys.push_back(
          fmt::format("{}: ran with {}, now {}", path, before.substr(0, 60), after.substr(0, 60)));
      if (keys.size() == 4) break;
    }
    changed.push_back(fmt::format("{} ({})", c.id, fmt::join(keys, "; ")));
  }
  if (!changed.empty()) {
    const std::size_t shown = std::min<std::size_t>(changed.size(), 5);
    throw InputError(fmt::format(
        "{}: {} case{} in {} {} run with another configuration: {}{}; the study changed since: "
        "undo the change, remove those case folders, or choose another --results folder",
        s.file, changed.size(), changed.size() == 1 ? "" : "s", dir.string(),
        changed.size() == 1 ? "was" : "were",
        fmt::join(changed.begin(), changed.begin() + static_cast<long>(shown), ", "),
        changed.size() > shown ? fmt::format(", and {} more", changed.size() - shown) : ""));
  }
  for (const auto& c : s.cases) {
    const nlohmann::json was = read_json_or_null(dir / c.id / "config.resolved.json");
    if (was.is_null()) continue;
    if (const std::string why = lowered_bound_reason(was, c.config); !why.empty())
      throw InputError(fmt::format("{}: {}, remove {} or choose another --results folder", s.file,
                                   why, (dir / c.id).string()));
  }
  if (!write) return;
  ensure_writable_dir(dir, fmt::format("{}: the results folder", s.file), "--results");
  nlohmann::json j = {{"name", s.name},
                      {"file", s.file},
                      {"replicates", s.replicates},
                      {"dimensions", nlohmann::json::array()},
                      {"cases", nlohmann::json::array()}};
  for (const auto& d : s.dimensions)
    j["dimensions"].push_back({{"parameter", d.parameter}, {"values", d.values}});
  for (const auto& c : s.cases)
    j["cases"].push_back({{"id", c.id},
                          {"cell", c.cell},
                          {"replicate", c.replicate},
                          {"seed", c.seed},
                          {"params", c.params}});
  if (held != j) write_file_atomic((dir / "study.json").string(), j.dump(2) + "\n");
}

CaseStatus read_status(const fs::path& case_dir) {
  CaseStatus s;
  const fs::path file = case_dir / "status.json";
  std::ifstream in(file, std::ios::binary);
  if (in) {
    try {
      const nlohmann::json j = nlohmann::json::parse(in);
      if (!j.is_object()) throw std::runtime_error("not a JSON object");
      s.state = j.value("state", "pending");
      s.stage = j.value("stage", "");
      s.detail = j.value("detail", "");
      s.message = j.value("message", "");
      s.fraction = j.value("fraction", 0.0);
      s.updated = j.value("updated", 0.0);
      s.started = j.value("started", 0.0);
      s.session_start_fraction = j.value("session_start_fraction", 0.0);
      s.questionable = j.value("questionable", false);
      if (s.state != "pending" && s.state != "running" && s.state != "done" &&
          s.state != "failed" && s.state != "interrupted")
        throw std::runtime_error(fmt::format("unknown state \"{}\"", s.state));
    } catch (const std::exception& e) {  // parse and type errors alike
      s = CaseStatus{};
      s.state = "failed";
      s.message = fmt::format(
          "{}: damaged status file ({}); the next study run runs the case again (from its "
          "checkpoint, if any) and writes it anew",
          file.string(), e.what());
    }
  }
  s.resumable = fs::exists(case_dir / "checkpoint.h5");
  if (s.state == "running" && !CaseLock::held(case_dir)) s.state = "interrupted";
  return s;
}

void write_status(const fs::path& case_dir, const CaseStatus& s) {
  const nlohmann::json j = {{"state", s.state},
                            {"stage", s.stage},
                            {"fraction", s.fraction},
                            {"detail", s.detail},
                            {"message", s.message},
                            {"updated", now_epoch()},
                            {"started", s.started},
                            {"host", hostname()},
                            {"pid", static_cast<long>(::getpid())},
                            {"session_start_fraction", s.session_start_fraction},
                            {"questionable", s.questionable}};
  write_file_atomic((case_dir / "status.json").string(), j.dump(2) + "\n");
}

double case_seconds(const nlohmann::json& timing) {
  if (!timing.is_object()) return 0.0;
  return timing.value("wall_seconds", 0.0) + timing.value("target_search_seconds", 0.0);
}

double overall_fraction(const CaseStatus& s) {
  if (s.state == "done") return 1.0;
  double before = 0.0;
  // A stage of shear.protocol ("shear_1", ...) is the table's shear: its fraction is the whole
  // list's (ShearStage::fraction).
  const StageInfo* stage = find_stage_info(s.stage);
  for (const StageInfo& info : direct_shear_stage_table()) {
    if (stage == &info)
      return before + info.time_share * std::min(1.0, info.progress_gain * s.fraction);
    before += info.time_share;
  }
  return 0.0;
}

int choose(int option, int study_value) {
  return option >= 0 ? option : study_value;
}

}  // namespace gs
