#pragma once
// What every study command (run, run-case, status, collect, submit) shares about a results
// folder: where it is, the guard that it holds this study, and each case's status.json. A file of
// its own so that collect (study_collect.cpp) and submit (study_slurm.cpp) use it without the
// runner's process handling (study_runner.cpp).
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "case_lock.hpp"  // now_epoch, hostname: the clock and host of status.json

namespace gs {

struct Study;

/// --results (`results`), else runs/<study name> in the current folder: outside the tracked
/// results/ of the repository (runs/ is git-ignored), the same rule for run, run-case, status,
/// collect and submit (and the folder scripts/reproduce.sh uses).
std::filesystem::path results_dir(const std::string& results, const Study& s);

/// Checks that `dir` holds this study (or nothing) before anything is written; then (`write`)
/// records it in study.json. Throws InputError if it holds another study, or a case that ran
/// with another configuration or a lowered bound.
void claim_results_dir(const Study& s, const std::filesystem::path& dir, bool write);

struct CaseStatus {
  std::string state = "pending";  ///< pending, running, done, failed
  std::string stage, detail, message;
  double fraction = 0, updated = 0, started = 0;
  /// The case's overall fraction (see overall_fraction) when this session began: the ETA of a
  /// resumed case comes from this session's rate, not from the fraction done before it.
  double session_start_fraction = 0;
  bool resumable = false;  ///< a checkpoint exists
  /// Done, but it failed its own checks (quality_reasons): `message` says why.
  bool questionable = false;
};

/// A case's status.json; a damaged one (not JSON, or not of this program) makes the case
/// "failed" with a message naming the file: `study status` shows it, and the next `study run`
/// runs the case again (it resumes from its checkpoint and writes the status anew).
CaseStatus read_status(const std::filesystem::path& case_dir);

/// Writes the case's status.json (atomically), with this process's host, pid and time.
void write_status(const std::filesystem::path& case_dir, const CaseStatus& s);

/// A case's fraction of its wall time, from its stage and the stage's own fraction (the stage
/// table's shares), for progress and ETA.
double overall_fraction(const CaseStatus& s);
/// A finished case's wall time from its timing.json [s]: its stages' (all sessions) and the
/// search of its target after confinement before them (docs/densities.md); 0 without them.
double case_seconds(const nlohmann::json& timing);

/// --jobs / --threads when given (>= 0), else the study's value; 0 is "automatic" either way.
int choose(int option, int study_value);

}  // namespace gs
