// The `dem` command line: one options struct and one run_* function per subcommand; main() maps
// exceptions to exit codes (2: bad input, 1: runtime failure).
#include <omp.h>

#include <filesystem>
#include <iostream>

#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include "bench.hpp"
#include "case_config.hpp"
#include "direct_shear.hpp"
#include "json_input.hpp"
#include "scene.hpp"
#include "scene_runner.hpp"
#include "version.hpp"

namespace {

std::string join_args(int argc, char** argv) {
  std::string s;
  for (int k = 0; k < argc; ++k) s += (k ? " " : "") + std::string(argv[k]);
  return s;
}

struct SimulateOptions {
  std::string scene;
  std::string out;
  int threads = 0;
  bool quiet = false;
};

int run_simulate(const SimulateOptions& o, const std::string& cmdline) {
  const gs::Scene scene = gs::load_scene(o.scene);  // validates before anything is written
  if (o.threads > 0) omp_set_num_threads(o.threads);
  gs::SceneRunOptions ro;
  ro.out_dir = o.out;
  ro.threads = o.threads;
  ro.progress = !o.quiet;
  ro.command_line = cmdline;
  gs::run_scene(scene, ro);
  return 0;
}

struct RunOptions {
  std::string case_file;
  std::string out;
  int threads = 0;
  bool quiet = false;
  double checkpoint_interval = 300;
  std::string specimen_cache;
};

int run_case(const RunOptions& o, const std::string& cmdline) {
  const gs::CaseConfig c = gs::load_case(o.case_file);  // validates before anything is written
  if (o.threads > 0) omp_set_num_threads(o.threads);
  gs::CaseRunOptions ro;
  ro.out_dir = o.out;
  ro.threads = o.threads;
  ro.progress = !o.quiet;
  ro.command_line = cmdline;
  ro.checkpoint_interval_s = o.checkpoint_interval;
  ro.specimen_cache_dir = o.specimen_cache;
  try {
    gs::run_direct_shear(c, ro);
  } catch (const gs::UnphysicalState& e) {
    std::cerr << "error: unphysical state: " << e.what() << "\n";
    return 3;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"granshear: 2D DEM direct shear tests with rolling resistance"};
  app.set_version_flag("--version", fmt::format("granshear {} ({})", gs::kVersion, gs::kGitCommit));
  app.require_subcommand(1);
  const std::string cmdline = join_args(argc, argv);

  SimulateOptions sim;
  auto* s =
      app.add_subcommand("simulate", "Run a generic DEM scene (JSON) and write CSV/HDF5 output");
  s->add_option("scene", sim.scene, "Scene file (JSON), see docs/scene-format.md")->required();
  s->add_option("--out", sim.out, "Output folder (created)")->required();
  s->add_option("--threads", sim.threads, "OpenMP threads (default: all cores)")
      ->check(CLI::PositiveNumber);
  s->add_flag("--quiet", sim.quiet, "No progress output");

  RunOptions run;
  auto* r =
      app.add_subcommand("run", "Run one direct shear case (JSON) from an empty box to the end");
  r->add_option("case", run.case_file, "Case file (JSON), see docs/case-format.md")->required();
  r->add_option("--out", run.out, "Output folder (created)")->required();
  r->add_option("--threads", run.threads, "OpenMP threads (default: all cores)")
      ->check(CLI::PositiveNumber);
  r->add_flag("--quiet", run.quiet, "No progress output");
  r->add_option("--checkpoint-interval", run.checkpoint_interval,
                "Wall-clock seconds between checkpoints (running again in the same folder resumes)")
      ->check(CLI::PositiveNumber);
  r->add_option("--specimen-cache", run.specimen_cache,
                "Folder where prepared specimens are kept and reused");

  gs::BenchOptions bench;
  auto* b =
      app.add_subcommand("bench", "Benchmark the engine on the standard dense shear workload");
  b->add_option("--threads", bench.threads, "OpenMP threads (default 1)")
      ->check(CLI::PositiveNumber);
  b->add_option("--steps", bench.steps, "Timed steps")->check(CLI::PositiveNumber);
  b->add_option("--warmup", bench.warmup, "Untimed warm-up steps")->check(CLI::NonNegativeNumber);
  b->add_option("--cache", bench.cache_dir, "Folder for the prepared packing");
  b->add_option("--csv", bench.csv_path, "CSV file the result row is appended to");
  b->add_flag("--no-append", bench.no_append, "Do not append the row to the CSV file");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    if (*s) return run_simulate(sim, cmdline);
    if (*r) return run_case(run, cmdline);
    if (*b) {
      bench.command_line = cmdline;
      return gs::run_bench(bench);
    }
  } catch (const gs::InputError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
