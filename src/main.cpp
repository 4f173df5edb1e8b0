// The `dem` command line: one options struct and one run_* function per subcommand; main() maps
// exceptions to exit codes (2: bad input, 1: runtime failure, 3: unphysical state of a case,
// 4: the case is already being run by another process).
#include <omp.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <iostream>

#include <fmt/format.h>
#include <hdf5.h>
#include <CLI/CLI.hpp>

#include "bench.hpp"
#include "calibration.hpp"
#include "case_config.hpp"
#include "case_lock.hpp"
#include "densities.hpp"
#include "direct_shear.hpp"
#include "input_bounds.hpp"
#include "json_input.hpp"
#include "provenance.hpp"
#include "scene.hpp"
#include "scene_runner.hpp"
#include "study_runner.hpp"
#include "threads.hpp"
#include "version.hpp"

namespace {

/// Checks of option values with a message a person reads ("--jobs: an integer >= 0 (0: all
/// cores), not \"abc\""); CLI11's own range checks print the range of a double.
CLI::Validator integer_at_least(long long min, const std::string& note = "") {
  return CLI::Validator(
      [min, note](std::string& v) -> std::string {
        std::size_t used = 0;
        long long x = 0;
        try {
          x = std::stoll(v, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != v.size() || x < min)
          return fmt::format("an integer >= {}{}, not \"{}\"", min, note, v);
        return "";
      },
      fmt::format("INT>={}", min));
}
CLI::Validator number_above(double min, bool or_equal, const std::string& unit) {
  return CLI::Validator(
      [=](std::string& v) -> std::string {
        std::size_t used = 0;
        double x = 0;
        try {
          x = std::stod(v, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != v.size() || !std::isfinite(x) || x < min ||
            (!or_equal && x == min))
          return fmt::format("a number {} {:g}{}, not \"{}\"", or_equal ? ">=" : ">", min, unit, v);
        return "";
      },
      fmt::format("NUMBER{}{:g}", or_equal ? ">=" : ">", min));
}
const char* kAllCores = " (0: all cores)";

std::string join_args(int argc, char** argv) {
  std::string s;
  for (int k = 0; k < argc; ++k) s += (k ? " " : "") + std::string(argv[k]);
  return s;
}

std::string self_exe(const char* argv0) {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(argv0) : p.string();
}

struct SimulateOptions {
  std::string scene;
  std::string out;
  int threads = 0;
  bool quiet = false;
};

int run_simulate(const SimulateOptions& o, const std::string& cmdline) {
  const gs::Scene scene = gs::load_scene(o.scene);  // validates before anything is written
  gs::ensure_writable_dir(o.out, "the output folder", "--out folder");
  gs::SceneRunOptions ro;
  ro.out_dir = o.out;
  ro.threads = gs::set_engine_threads(o.threads);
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
  double checkpoint_interval = gs::kDefaultCheckpointInterval;
  std::string specimen_cache;
};

int run_case(const RunOptions& o, const std::string& cmdline) {
  const gs::CaseConfig c = gs::load_case(o.case_file);  // validates before anything is written
  for (const std::string& line : gs::unusual_case_values(c)) std::cerr << line << "\n";
  gs::ensure_writable_dir(o.out, "the output folder", "--out folder");
  // One run per folder: a second one (another terminal, a script run twice) would write the
  // same files.
  // The folder itself is locked: nothing in it changes before the checkpoint is read.
  gs::FolderLock lock(o.out);
  std::string holder;
  if (!lock.acquire(holder)) {
    std::cerr << fmt::format(
        "error: {} is being run into {} by {}; not starting it twice: wait for it, or choose "
        "another --out folder\n",
        c.name, o.out, holder);
    return 4;
  }
  gs::CaseRunOptions ro;
  ro.out_dir = o.out;
  ro.threads = gs::set_engine_threads(o.threads);
  ro.progress = !o.quiet;
  ro.command_line = cmdline;
  ro.checkpoint_interval_s = o.checkpoint_interval;
  ro.specimen_cache_dir = o.specimen_cache;
  ro.handle_signals = true;
  try {
    gs::run_direct_shear(c, ro);
  } catch (const gs::UnphysicalState& e) {
    std::cerr << "error: unphysical state: " << e.what() << "\n";
    return 3;
  } catch (const gs::Interrupted& e) {
    // On a terminal the progress line is still open (and ^C was echoed on it): a line of its own.
    if (isatty(2)) std::cerr << "\n";
    std::cerr << "case " << c.name << ": " << e.what() << "\n";
    return 130;
  }
  return 0;
}

/// Bounds of the work an input may imply (input_bounds.hpp), as given on the command line; 0: the
/// default.
struct LimitOptions {
  double max_particles = 0, max_steps = 0;
};

/// Every subcommand's options and its CLI11 node, filled by parsing; held in main() for as long
/// as the nodes refer to its members.
struct Commands {
  LimitOptions limits;
  SimulateOptions sim;
  CLI::App* simulate = nullptr;
  RunOptions run;
  CLI::App* run_cmd = nullptr;
  gs::StudyOptions study;
  CLI::App* study_cmd = nullptr;
  CLI::App* study_run = nullptr;
  CLI::App* study_case = nullptr;
  CLI::App* study_status = nullptr;
  CLI::App* study_collect = nullptr;
  CLI::App* study_submit = nullptr;
  bool slurm = false;  ///< `study submit --slurm`: required, the only scheduler there is
  gs::CalibrateOptions cal;
  CLI::App* calibrate = nullptr;
  gs::DensitiesOptions dens;
  CLI::App* densities = nullptr;
  gs::BenchOptions bench;
  bool no_append = false;  ///< `bench --no-append`: an older spelling of the default
  CLI::App* bench_cmd = nullptr;
};

/// --max-particles and --max-steps, on every subcommand that reads an input.
void add_limits(CLI::App* c, LimitOptions& limits) {
  c->add_option("--max-particles", limits.max_particles,
                fmt::format("Refuse inputs that imply more disks (default {:.0f})",
                            gs::input_limits().max_particles))
      ->check(number_above(0, false, ""));
  c->add_option(
       "--max-steps", limits.max_steps,
       fmt::format("Refuse inputs that imply more time steps in one stage (default {:.0e})",
                   gs::input_limits().max_steps))
      ->check(number_above(0, false, ""));
}

/// `dem simulate`: a generic scene.
void add_simulate(CLI::App& app, Commands& cmd) {
  SimulateOptions& sim = cmd.sim;
  auto* s =
      app.add_subcommand("simulate", "Run a generic DEM scene (JSON) and write CSV/HDF5 output");
  s->add_option("scene", sim.scene, "Scene file (JSON), see docs/scene-format.md")->required();
  s->add_option("--out", sim.out, "Output folder (created)")->required();
  s->add_option("--threads", sim.threads, "OpenMP threads (default 0: all cores)")
      ->check(integer_at_least(0, kAllCores));
  s->add_flag("--quiet", sim.quiet, "No progress output");
  add_limits(s, cmd.limits);
  cmd.simulate = s;
}

/// `dem run`: one direct shear case.
void add_run(CLI::App& app, Commands& cmd) {
  RunOptions& run = cmd.run;
  auto* r =
      app.add_subcommand("run", "Run one direct shear case (JSON) from an empty box to the end");
  r->add_option("case", run.case_file, "Case file (JSON), see docs/case-format.md")->required();
  r->add_option("--out", run.out, "Output folder (created)")->required();
  r->add_option("--threads", run.threads, "OpenMP threads (default 0: all cores)")
      ->check(integer_at_least(0, kAllCores));
  r->add_flag("--quiet", run.quiet, "No progress output");
  r->add_option(
       "--checkpoint-interval", run.checkpoint_interval,
       fmt::format("Wall-clock seconds between checkpoints (default {:g}; checkpoints are also "
                   "written at every stage's end; running again in the same folder resumes)",
                   gs::kDefaultCheckpointInterval))
      ->check(number_above(0, false, " s"));
  r->add_option("--specimen-cache", run.specimen_cache,
                "Folder where prepared specimens are kept and reused");
  add_limits(r, cmd.limits);
  cmd.run_cmd = r;
}

/// `dem study run | run-case | status | collect | submit`: one options struct for all five.
void add_study(CLI::App& app, Commands& cmd) {
  gs::StudyOptions& study = cmd.study;
  auto* st =
      app.add_subcommand("study", "Run, resume, inspect and collect a study (a matrix of cases)");
  st->require_subcommand(1);
  const auto study_common = [&](CLI::App* c) {
    c->add_option("study", study.study_file, "Study file (JSON), see docs/study-format.md")
        ->required();
    c->add_option("--results", study.results,
                  "Results folder (default: runs/<study name> in the current folder)");
    add_limits(c, cmd.limits);  // the study's keys max_particles / max_steps, overridden
  };
  auto* st_run = st->add_subcommand(
      "run", "Run every unfinished case (resuming from checkpoints), then collect");
  study_common(st_run);
  st_run
      ->add_option("--jobs", study.jobs,
                   "Cases at a time (default: the study's `jobs`; 0: as many as cores)")
      ->check(integer_at_least(0, " (0: as many as cores)"));
  st_run
      ->add_option("--threads", study.threads,
                   "Threads per case (default: the study's `threads`; 0: cores / jobs)")
      ->check(integer_at_least(0, " (0: cores / jobs)"));
  st_run->add_flag("--quiet", study.quiet, "No live view");
  auto* st_case =
      st->add_subcommand("run-case", "Run (or resume) one case of the study in this process");
  study_common(st_case);
  st_case->add_option("--case", study.case_id, "Case id (see `dem study status`)")->required();
  st_case
      ->add_option("--threads", study.threads,
                   "Threads (default: the study's `threads`; 0: all cores)")
      ->check(integer_at_least(0, kAllCores));
  st_case->add_flag("--quiet", study.quiet, "No progress output");
  auto* st_status =
      st->add_subcommand("status", "Table of cases: done, running, failed, pending; progress; ETA");
  study_common(st_status);
  st_status
      ->add_option("--jobs", study.jobs,
                   "Jobs assumed for the ETA (default: the study's `jobs`; 0: as many as cores)")
      ->check(integer_at_least(0, " (0: as many as cores)"));
  auto* st_collect =
      st->add_subcommand("collect", "Write summary.csv, pivot tables and the time series");
  study_common(st_collect);
  auto* st_submit =
      st->add_subcommand("submit", "Write a Slurm job-array script for the pending cases");
  study_common(st_submit);
  st_submit->add_flag("--slurm", cmd.slurm, "Slurm sbatch job array (the only scheduler supported)")
      ->required();
  st_submit
      ->add_option("--threads", study.threads,
                   "CPUs per array task (default: the study's `threads`; 0: 2)")
      ->check(integer_at_least(0, " (0: 2 per task)"));
  st_submit->add_option("--partition", study.slurm_partition, "Slurm partition");
  st_submit->add_option("--time", study.slurm_time, "Slurm time limit per case (default 24:00:00)");
  st_submit->add_option("--sbatch", study.slurm_options,
                        "A further sbatch option for the job script, e.g. --sbatch=--account=proj "
                        "--sbatch=--mem=4G --sbatch=--qos=long (repeat it; each becomes an #SBATCH "
                        "line)");
  cmd.study_cmd = st;
  cmd.study_run = st_run;
  cmd.study_case = st_case;
  cmd.study_status = st_status;
  cmd.study_collect = st_collect;
  cmd.study_submit = st_submit;
}

/// `dem calibrate`: the rolling coefficient for a lab's friction angle.
void add_calibrate(CLI::App& app, Commands& cmd) {
  gs::CalibrateOptions& cal = cmd.cal;
  auto* ca = app.add_subcommand(
      "calibrate",
      "Choose the rolling coefficient mu_r that matches a lab's friction angle (runs cases through "
      "the study runner; see docs/calibration.md)");
  ca->add_option("calibration", cal.file, "Calibration file (JSON), see docs/calibration.md")
      ->required();
  ca->add_option("--results", cal.results, "Results folder (default: results/<name>)");
  ca->add_option("--jobs", cal.jobs, "Cases at a time (default: the file's, else the cores)")
      ->check(CLI::PositiveNumber);
  ca->add_option("--threads", cal.threads, "Threads per case (default: cores / jobs)")
      ->check(CLI::PositiveNumber);
  ca->add_flag("--quiet", cal.quiet, "No live view of the cases");
  ca->add_flag("--slurm", cal.slurm,
               "Submit each round's cases as a Slurm job array (run again when it is done)");
  ca->add_option("--partition", cal.slurm_partition, "Slurm partition (with --slurm)");
  ca->add_option("--time", cal.slurm_time, "Slurm time limit per case (with --slurm)");
  add_limits(ca, cmd.limits);
  cmd.calibrate = ca;
}

/// `dem densities`: the limit densities of a case's gradation.
void add_densities(CLI::App& app, Commands& cmd) {
  gs::DensitiesOptions& d = cmd.dens;
  auto* c = app.add_subcommand(
      "densities",
      "The densest and loosest porosity (e_min, e_max) of a case's gradation under its normal "
      "stress, over seeds, for relative densities (docs/densities.md)");
  c->add_option("case", d.case_file, "Case file (JSON): its gradation, box and protocol")
      ->required()
      ->check(CLI::ExistingFile);
  c->add_option("--out", d.out, "Folder of densities.csv and densities_summary.csv")->required();
  c->add_option("--seeds", d.seeds, "Seeds 1..N of each procedure (default 5)")
      ->check(integer_at_least(2));
  c->add_option("--loose-porosity", d.loose_porosity,
                "Porosity the specimens are generated at, looser than any packing (default 0.30)");
  c->add_option("--dense-friction", d.dense_friction,
                "Ball-ball friction of the densest procedure (default 0)");
  c->add_option("--loose-friction", d.loose_friction,
                "Ball-ball friction of the loosest procedure (default 1)");
  c->add_option("--cache", d.cache_dir, "Stage cache folder (confined specimens kept for reuse)");
  c->add_flag("--quiet", d.quiet, "No progress");
  add_limits(c, cmd.limits);
  cmd.densities = c;
}

/// `dem bench`: the engine's standard workload, timed.
void add_bench(CLI::App& app, Commands& cmd) {
  gs::BenchOptions& bench = cmd.bench;
  auto* b =
      app.add_subcommand("bench", "Benchmark the engine on the standard dense shear workload");
  b->add_option("--threads", bench.threads, "OpenMP threads (default 1; 0: all cores)")
      ->check(integer_at_least(0, kAllCores));
  b->add_option("--steps", bench.steps, "Timed steps")->check(integer_at_least(1));
  b->add_option("--warmup", bench.warmup, "Untimed warm-up steps")->check(integer_at_least(0));
  b->add_option("--cache", bench.cache_dir, "Folder for the prepared packing");
  b->add_option(
       "--skin-fraction", bench.skin_fraction,
       "Verlet skin as a fraction of the smallest radius (default: the engine's, as in a case)")
      ->check(number_above(0, true, ""));
  b->add_option("--record", bench.record_path,
                "Append the result row to this CSV file (its header first if it is new); without "
                "it the row is only printed (e.g. --record results/bench/bench.csv)");
  // Older spellings, kept for scripts: --csv FILE is --record FILE; --no-append is the default.
  b->add_option("--csv", bench.record_path, "Same as --record")->group("");
  b->add_flag("--no-append", cmd.no_append, "The default: the row is only printed")->group("");
  b->add_option("--kernel", bench.kernel_reps,
                "After the timed steps, time the ball-ball contact loop alone N times on that "
                "state (one thread; fastest, fastest tenth and median ns per pair on stderr)")
      ->check(integer_at_least(0));
  b->add_flag("--phased", bench.phased,
              "Step in three passes over all particles (contacts, walls, integration) instead of "
              "the fused band pass: same trajectory, per-phase times; its row is never recorded");
  b->add_flag("--no-energy-balance", bench.no_energy_balance,
              "Without the energy sums (a case's \"energy_balance\": false): the same trajectory, "
              "what the sums cost; its row is never recorded");
  cmd.bench_cmd = b;
}

/// The bounds given on the command line replace the defaults (and a study's keys).
void apply_limits(Commands& cmd) {
  if (cmd.limits.max_particles > 0) {
    gs::input_limits().max_particles = cmd.study.max_particles = cmd.limits.max_particles;
    gs::input_limits().particles_from_command_line = true;
  }
  if (cmd.limits.max_steps > 0) {
    gs::input_limits().max_steps = cmd.study.max_steps = cmd.limits.max_steps;
    gs::input_limits().steps_from_command_line = true;
  }
}

/// Runs the subcommand that was parsed; its exit code.
int dispatch(Commands& cmd, const std::string& cmdline, const char* argv0) {
  if (*cmd.simulate) return run_simulate(cmd.sim, cmdline);
  if (*cmd.run_cmd) return run_case(cmd.run, cmdline);
  if (*cmd.study_cmd) {
    gs::StudyOptions& study = cmd.study;
    study.command_line = cmdline;
    study.exe = self_exe(argv0);
    if (*cmd.study_run) return gs::study_run(study);
    if (*cmd.study_case) return gs::study_run_case(study);
    if (*cmd.study_status) return gs::study_status(study);
    if (*cmd.study_collect) return gs::study_collect(study);
    if (*cmd.study_submit) return gs::study_submit_slurm(study);
  }
  if (*cmd.calibrate) {
    gs::CalibrateOptions& cal = cmd.cal;
    cal.command_line = cmdline;
    cal.exe = self_exe(argv0);
    cal.max_particles = cmd.study.max_particles;
    cal.max_steps = cmd.study.max_steps;
    return gs::calibrate_command(cal);
  }
  if (*cmd.densities) {
    cmd.dens.command_line = cmdline;
    return gs::densities_command(cmd.dens);
  }
  if (*cmd.bench_cmd) {
    cmd.bench.command_line = cmdline;
    return gs::run_bench(cmd.bench);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // HDF5's exit handler would try to flush files whose close failed (a full disk) and crash;
  // every file is closed by its owner, so the handler has nothing to do.
  H5dont_atexit();
  CLI::App app{"granshear: 2D DEM direct shear tests with rolling resistance"};
  app.set_version_flag("--version", fmt::format("granshear {} ({})", gs::kVersion, gs::kGitCommit));
  app.require_subcommand(1);
  const std::string cmdline = join_args(argc, argv);
  Commands cmd;  // the options' storage, outliving the parse
  add_simulate(app, cmd);
  add_run(app, cmd);
  add_study(app, cmd);
  add_calibrate(app, cmd);
  add_densities(app, cmd);
  add_bench(app, cmd);

  // Without arguments: what there is to run (the help), exit code 2 as for any usage error.
  if (argc <= 1) {
    app.name("dem");
    std::cerr << app.help()
              << "\nA command is required: dem <command> --help for its options "
                 "(docs/case-format.md, docs/study-format.md).\n";
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  apply_limits(cmd);
  try {
    return dispatch(cmd, cmdline, argv[0]);
  } catch (const gs::InputError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
