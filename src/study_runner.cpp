// `dem study run | run-case | status`: the cases, each in a process of its own, J at a time;
// their progress and ETA. Collect and submit are in study_collect.cpp and study_slurm.cpp, the
// results folder and the status files they all read in study_folder.cpp.
#include "study_runner.hpp"

#include <fcntl.h>
#include <omp.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <sstream>
#include <thread>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "case_lock.hpp"
#include "direct_shear.hpp"
#include "input_bounds.hpp"
#include "json_input.hpp"
#include "progress.hpp"
#include "provenance.hpp"
#include "results_files.hpp"
#include "stop_signals.hpp"
#include "study.hpp"
#include "study_folder.hpp"
#include "threads.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;

/// The overall fraction a running case gained in this session, once it is enough to give a rate
/// (1 % of the case, and 5 s); 0 otherwise.
double session_gain(const CaseStatus& s) {
  if (s.state != "running" || s.started <= 0 || s.session_start_fraction < 0) return 0.0;
  const double g = overall_fraction(s) - s.session_start_fraction;
  return g >= 0.01 && now_epoch() - s.started >= 5.0 ? g : 0.0;
}

int machine_cores() {
  return available_cpus();
}

}  // namespace

int study_run_case(const StudyOptions& o) {
  const Study s = load_study(o.study_file);
  const StudyCase* sc = find_case(s, o.case_id);
  if (!sc)
    throw InputError(fmt::format("{}: no case \"{}\" in this study", o.study_file, o.case_id));
  const fs::path dir = results_dir(o.results, s);
  claim_results_dir(s, dir, true);
  const fs::path cdir = dir / sc->id;
  fs::create_directories(cdir);
  CaseLock lock(cdir);
  std::string previous;
  if (!lock.acquire(previous)) {
    std::fprintf(stderr, "case %s is being run by %s (lock %s); not starting it twice\n",
                 sc->id.c_str(), CaseLock::describe(previous).c_str(), (cdir / "lock").c_str());
    return 4;
  }
  FolderLock folder_lock(cdir);  // the lock `dem run --out` takes: the two exclude each other
  std::string holder;
  if (!folder_lock.acquire(holder)) {
    std::fprintf(stderr, "case %s is being run into %s by %s; not starting it twice\n",
                 sc->id.c_str(), cdir.c_str(), holder.c_str());
    return 4;
  }
  if (!previous.empty() && !o.quiet)
    std::fprintf(stderr, "case %s: took over the stale lock of a process that stopped (%s)\n",
                 sc->id.c_str(), previous.c_str());
  CaseStatus st = read_status(cdir);
  if (st.state == "done" && fs::exists(cdir / "summary.json")) {
    if (!o.quiet) std::fprintf(stderr, "case %s is already done\n", sc->id.c_str());
    return 0;
  }
  const int threads = set_engine_threads(choose(o.threads, s.default_threads));
  st.state = "running";
  st.message.clear();
  st.started = now_epoch();
  st.session_start_fraction = -1;  // set by the first report of this session
  write_status(cdir, st);
  CaseRunOptions ro;
  ro.out_dir = cdir.string();
  ro.threads = threads;
  ro.progress = !o.quiet;
  ro.command_line = o.command_line;
  ro.checkpoint_interval_s = s.checkpoint_interval_s;
  if (s.reuse_specimens) ro.specimen_cache_dir = (dir / "specimens").string();
  ro.handle_signals = true;
  auto last = std::chrono::steady_clock::now();
  ro.on_status = [&](const std::string& stage, double fraction, const std::string& detail) {
    const auto now = std::chrono::steady_clock::now();
    st.stage = stage;
    st.fraction = fraction;
    st.detail = detail;
    if (st.session_start_fraction < 0) st.session_start_fraction = overall_fraction(st);
    if (std::chrono::duration<double>(now - last).count() < 2.0) return;
    last = now;
    write_status(cdir, st);
    lock.heartbeat();
  };
  nlohmann::json summary;
  try {
    summary = run_direct_shear(sc->config, ro);
  } catch (const InputError& e) {
    st.state = "failed";
    st.message = e.what();
    write_status(cdir, st);
    throw;  // exit code 2
  } catch (const Interrupted& e) {
    st.state = "interrupted";
    st.message = e.what();
    write_status(cdir, st);
    std::fprintf(stderr, "case %s: %s\n", sc->id.c_str(), e.what());
    return 130;
  } catch (const UnphysicalState& e) {
    st.state = "failed";
    st.message = fmt::format("unphysical state: {}", e.what());
    write_status(cdir, st);
    std::fprintf(stderr, "case %s failed: %s\n", sc->id.c_str(), st.message.c_str());
    return 3;
  } catch (const std::exception& e) {
    st.state = "failed";
    st.message = e.what();
    write_status(cdir, st);
    std::fprintf(stderr, "case %s failed: %s\n", sc->id.c_str(), e.what());
    return 1;
  }
  st.state = "done";
  st.stage = "done";
  st.fraction = 1.0;
  st.detail.clear();
  const std::vector<std::string> reasons =
      summary.is_object() ? summary.value("quality_reasons", std::vector<std::string>{})
                          : std::vector<std::string>{};
  st.questionable = !reasons.empty();
  st.message = fmt::format("{}", fmt::join(reasons, "; "));
  write_status(cdir, st);
  return 0;
}

namespace {

/// Estimated work of a case (particles x shear steps, from the gradation and the time step):
/// orders the queue and scales the time of finished cases into an ETA for the others.
double case_cost(const StudyCase& c) {
  const CaseConfig& k = c.config;
  const double area_mm2 = (1.0 - k.specimen.porosity) * k.box.length * k.box.height * 1e6;
  const double n = k.specimen.gradation.expected_count(area_mm2);
  return n * (k.shear_displacement / k.shear_speed) / estimated_case_time_step(k);
}

/// Cases of one group share their prepared and consolidated specimen (the stage cache): the
/// sample, its seed and what the consolidation uses (a rough key, only for scheduling).
std::string specimen_group(const StudyCase& c) {
  const nlohmann::json j = case_to_json(c.config);
  return fmt::format(
      "{}-{}-{}", c.config.sample, c.config.specimen.seed,
      nlohmann::json{j["consolidation"], consolidation_rolling(c.config), j["normal_stress"]}
          .dump());
}

std::string status_table(const Study& s, const fs::path& dir, double* eta_out, int jobs) {
  std::size_t w = 24;  // the case column: the longest id
  for (const auto& c : s.cases) w = std::max(w, c.id.size());
  std::string out = fmt::format("{:<{}} {:<12} {:<12} {:>7}  {}\n", "case", w, "state", "stage",
                                "done", "detail");
  std::map<std::string, std::pair<double, int>> sample_time;  // sample -> (sum wall s, n)
  double remaining = 0.0, done_seconds = 0.0, done_cost = 0.0;
  int unknown = 0;
  // The running cases' rates in this session: seconds per unit of estimated work (case_cost),
  // for the cases of which nothing is finished yet.
  double run_seconds = 0.0, run_cost = 0.0;
  std::vector<std::pair<const StudyCase*, CaseStatus>> rows;
  for (const auto& c : s.cases) {
    const CaseStatus st = read_status(dir / c.id);
    rows.push_back({&c, st});
    if (st.state == "done") {
      const nlohmann::json t = read_json_or_null(dir / c.id / "timing.json");
      if (t.is_object()) {
        const double seconds = case_seconds(t);
        auto& e = sample_time[c.config.sample];
        e.first += seconds;
        e.second += 1;
        done_seconds += seconds;
        done_cost += case_cost(c);
      }
    } else if (const double g = session_gain(st); g > 0.0) {
      run_seconds += now_epoch() - st.started;
      run_cost += g * case_cost(c);
    }
  }
  for (const auto& [c, st] : rows) {
    const double f = overall_fraction(st);
    std::string state = st.state;
    if (state == "interrupted" || (state == "pending" && st.resumable)) state = "resumable";
    if (state == "done" && st.questionable) state = "questionable";
    out += fmt::format("{:<{}} {:<12} {:<12} {:>6.1f}%  {}\n", c->id, w, state, st.stage, 100.0 * f,
                       st.state == "failed" || st.questionable ? st.message : st.detail);
    if (st.state == "done" || st.state == "failed") continue;
    const auto it = sample_time.find(c->config.sample);
    if (it != sample_time.end() && it->second.second > 0)
      remaining += (1.0 - f) * it->second.first / it->second.second;
    else if (done_cost > 0.0)  // no finished case of this sample: scale by the estimated work
      remaining += (1.0 - f) * case_cost(*c) * done_seconds / done_cost;
    else if (const double g = session_gain(st); g > 0.0)  // its own rate in this session
      remaining += (now_epoch() - st.started) * (1.0 - f) / g;
    else if (run_cost > 0.0)  // pending: the running cases' rate, scaled by the work
      remaining += (1.0 - f) * case_cost(*c) * run_seconds / run_cost;
    else
      ++unknown;
  }
  if (eta_out) *eta_out = unknown ? NAN : remaining / std::max(1, jobs);
  return out;
}

}  // namespace

int study_status(const StudyOptions& o) {
  const Study s = load_study(o.study_file);
  const fs::path dir = results_dir(o.results, s);
  claim_results_dir(s, dir, false);
  double eta = NAN;
  const int jobs =
      choose(o.jobs, s.default_jobs) > 0 ? choose(o.jobs, s.default_jobs) : machine_cores();
  // Which folder this is, and whether anything has run there (a status read from another folder
  // than the runs' would otherwise show "0 of N done" without a word).
  if (fs::exists(dir))
    std::printf("results in %s\n", dir.c_str());
  else
    std::printf(
        "results in %s: no such folder yet, nothing has run there (the default is "
        "runs/<study> in the current folder; give --results DIR for another)\n",
        dir.c_str());
  std::fputs(status_table(s, dir, &eta, jobs).c_str(), stdout);
  int done = 0, failed = 0, questionable = 0;
  // Per cell: replicates done and failed, in matrix order.
  std::vector<std::string> cells;
  std::map<std::string, std::pair<int, int>> per_cell;
  for (const auto& c : s.cases) {
    const CaseStatus st = read_status(dir / c.id);
    done += st.state == "done";
    failed += st.state == "failed";
    questionable += st.state == "done" && st.questionable;
    if (!per_cell.count(c.cell)) cells.push_back(c.cell);
    auto& e = per_cell[c.cell];
    e.first += st.state == "done";
    e.second += st.state == "failed";
  }
  int complete = 0;
  for (const auto& cell : cells) complete += per_cell[cell].first == s.replicates;
  if (s.replicates > 1) {
    std::size_t w = 24;
    for (const auto& cell : cells) w = std::max(w, cell.size());
    std::printf("\n%-*s %10s %6s %6s\n", static_cast<int>(w), "cell", "replicates", "done",
                "failed");
    for (const auto& cell : cells)
      std::printf("%-*s %10d %6d %6d\n", static_cast<int>(w), cell.c_str(), s.replicates,
                  per_cell[cell].first, per_cell[cell].second);
  }
  const std::string q =
      questionable > 0
          ? fmt::format(", {} questionable (done, but failing their own checks: see above)",
                        questionable)
          : std::string();
  std::printf(
      "%d of %zu cases done (%zu cells x %d replicate%s, %d cell%s complete), %d failed%s; "
      "estimated time left (at %d jobs): %s\n",
      done, s.cases.size(), cells.size(), s.replicates, s.replicates == 1 ? "" : "s", complete,
      complete == 1 ? "" : "s", failed, q.c_str(), jobs, Progress::format_duration(eta).c_str());
  return 0;
}

namespace {

/// The cases to run: every one not done, longest first (particles x steps, from the gradation and
/// the time step), so that the last case to finish is a short one. Among equal costs, replicate 1
/// of every cell first, then replicate 2, ...: a batch stopped half-way holds whole seeds, which
/// the comparisons paired by seed need; within a replicate, the first case of every specimen
/// group before the second of any, so that the groups' shared stages start early (pick_case also
/// keeps two cases of one group from making the same shared stages at once).
std::vector<const StudyCase*> run_queue(const Study& s, const fs::path& dir) {
  std::vector<const StudyCase*> queue;
  for (const auto& c : s.cases) {
    const CaseStatus st = read_status(dir / c.id);
    if (st.state != "done") queue.push_back(&c);
  }
  std::map<std::string, int> seen;
  std::map<const StudyCase*, int> rank;
  for (const StudyCase* c : queue) rank[c] = seen[specimen_group(*c)]++;
  std::stable_sort(queue.begin(), queue.end(), [&](auto a, auto b) {
    const double ca = case_cost(*a), cb = case_cost(*b);
    if (ca != cb) return ca > cb;
    if (a->replicate != b->replicate) return a->replicate < b->replicate;
    return rank[a] < rank[b];
  });
  return queue;
}

/// The threads of each case (`jobs` at a time): each case process caps its threads at the
/// processors (engine_threads), so does the count passed to them (and says so).
int case_threads(const StudyOptions& o, const Study& s, int jobs, int cores) {
  std::string thread_note;
  const int threads = choose(o.threads, s.default_threads) > 0
                          ? engine_threads(choose(o.threads, s.default_threads), &thread_note)
                          : std::max(1, cores / jobs);
  if (!thread_note.empty()) std::printf("%s\n", thread_note.c_str());
  return threads;
}

/// What the run is about to do, and the unusual values of the cases to run (each line once,
/// with the cases it concerns).
void print_run_plan(const Study& s, const std::vector<const StudyCase*>& queue, int jobs,
                    int threads, const fs::path& dir) {
  std::printf(
      "study %s: %zu cases, %zu to run, %d at a time with %d thread(s) each; results in %s\n",
      s.name.c_str(), s.cases.size(), queue.size(), jobs, threads, dir.c_str());
  if (const std::string note = shared_processors_note(jobs, threads); !note.empty())
    std::printf("%s\n", note.c_str());
  std::vector<std::string> notes;
  std::map<std::string, std::vector<std::string>> note_cases;
  for (const StudyCase* c : queue)
    for (const std::string& line : unusual_case_values(c->config)) {
      if (!note_cases.count(line)) notes.push_back(line);
      note_cases[line].push_back(c->id);
    }
  for (const std::string& line : notes) {
    const auto& ids = note_cases[line];
    const std::string which =
        ids.size() == 1 ? "case " + ids[0] : fmt::format("{} cases: {}, ...", ids.size(), ids[0]);
    std::printf("%s (%s)\n", line.c_str(), which.c_str());
  }
  std::fflush(stdout);
}

/// A case running in a child process.
struct Child {
  pid_t pid;
  const StudyCase* c;
};

/// The first case in the queue (from `next`, not `taken`) whose specimen group is not being
/// prepared or consolidated by a running case (else it would make the same shared stages
/// again); `next` if all are.
std::size_t pick_case(const std::vector<const StudyCase*>& queue, const std::vector<bool>& taken,
                      std::size_t next, const std::vector<Child>& running, const fs::path& dir) {
  for (std::size_t k = next; k < queue.size(); ++k) {
    if (taken[k]) continue;
    bool busy = false;
    for (const auto& r : running)
      if (specimen_group(*r.c) == specimen_group(*queue[k])) {
        // Busy unless that case is past the stages that make the shared specimen.
        const StageInfo* info = find_stage_info(read_status(dir / r.c->id).stage);
        busy = busy || info == nullptr || info->forms_specimen;
      }
    if (!busy) return k;
  }
  return next;
}

/// Starts `dem study run-case` for case `c` in a child process, its output into the case's
/// log.txt; the child's pid.
pid_t start_case_process(const StudyOptions& o, const Study& s, const fs::path& dir,
                         const StudyCase& c, int threads) {
  const std::string log = (dir / c.id / "log.txt").string();
  // The command line of the case, made before fork (the child only calls what exec needs).
  std::vector<std::string> args = {
      o.exe, "study",     "run-case",   s.file,      "--case",
      c.id,  "--results", dir.string(), "--threads", std::to_string(threads)};
  // The runner's own bounds go to its cases (a study's keys reach them with the study).
  if (o.max_particles > 0)
    args.insert(args.end(), {"--max-particles", fmt::format("{}", o.max_particles)});
  if (o.max_steps > 0) args.insert(args.end(), {"--max-steps", fmt::format("{}", o.max_steps)});
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t runner = ::getpid();
  const pid_t pid = ::fork();
  if (pid == 0) {
    // The case dies with the runner, however the runner ends (SIGKILL included): the kernel
    // sends it SIGTERM then (as the runner does on SIGINT/SIGTERM), and the case's lock goes
    // with it. The setting survives exec. If the runner died before it was made, the parent
    // is already another process: stop here. The runner's handlers are dropped first, so
    // that a signal before exec ends this process too.
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != runner) std::_Exit(143);
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      ::close(fd);
    }
    ::execv(o.exe.c_str(), argv.data());
    std::_Exit(127);
  }
  if (pid < 0) throw std::runtime_error("cannot start a case process");
  return pid;
}

/// Takes the cases that ended off `running`, with their exit codes; every finished case gets a
/// line of its own, above the live view on a terminal (which starts anew below it).
void reap_finished(std::vector<Child>& running, std::map<std::string, int>& exit_codes,
                   const fs::path& dir, int& lines_drawn) {
  for (std::size_t k = 0; k < running.size();) {
    int wstatus = 0;
    const pid_t r = ::waitpid(running[k].pid, &wstatus, WNOHANG);
    if (r == running[k].pid) {
      const int code = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + WTERMSIG(wstatus);
      exit_codes[running[k].c->id] = code;
      const CaseStatus st = read_status(dir / running[k].c->id);
      const std::string what = code != 0 ? "FAILED (" + st.message + "; see " +
                                               (dir / running[k].c->id / "log.txt").string() + ")"
                               : st.questionable ? "done, QUESTIONABLE: " + st.message
                                                 : std::string("done");
      std::printf("%s: case %s %s\n",
                  fmt::format("{:%H:%M:%S}", fmt::localtime(std::time(nullptr))).c_str(),
                  running[k].c->id.c_str(), what.c_str());
      lines_drawn = 0;
      running.erase(running.begin() + static_cast<long>(k));
    } else {
      ++k;
    }
  }
}

/// The live view: the running cases' rows of the status table and the batch's ETA; on a
/// terminal it replaces the `lines_drawn` lines drawn last.
void draw_live_view(const Study& s, const fs::path& dir, int jobs, bool tty, int& lines_drawn) {
  double eta = NAN;
  std::string table = status_table(s, dir, &eta, jobs);
  // Only the running cases in the live view.
  std::string live;
  std::istringstream is(table);
  std::string line;
  int shown = 0;
  while (std::getline(is, line))
    if (line.find(" running ") != std::string::npos) {
      live += line + "\n";
      ++shown;
    }
  int done = 0;
  for (const auto& c : s.cases) done += read_status(dir / c.id).state == "done";
  live += fmt::format("{} of {} done; batch ETA {}\n", done, s.cases.size(),
                      Progress::format_duration(eta));
  if (tty) {
    for (int k = 0; k < lines_drawn; ++k) std::fputs("\033[1A\033[2K", stdout);
    lines_drawn = shown + 1;
  }
  std::fputs(live.c_str(), stdout);
  std::fflush(stdout);
}

/// After a stop signal: the running cases stop at a checkpoint (SIGTERM), and the runner waits
/// for them.
void stop_cases(const std::vector<Child>& running) {
  for (const auto& ch : running) ::kill(ch.pid, SIGTERM);
  for (const auto& ch : running) ::waitpid(ch.pid, nullptr, 0);
  if (running.empty())
    std::printf("interrupted: no case was running; collecting what is done\n");
  else
    std::printf(
        "interrupted: %zu running case%s stopped (the same command resumes them); "
        "collecting what is done\n",
        running.size(), running.size() == 1 ? "" : "s");
  std::fflush(stdout);
}

}  // namespace

int study_run(const StudyOptions& o) {
  const Study s = load_study(o.study_file);
  const fs::path dir = results_dir(o.results, s);
  claim_results_dir(s, dir, true);
  const int cores = machine_cores();
  const std::vector<const StudyCase*> queue = run_queue(s, dir);
  std::vector<bool> taken(queue.size(), false);
  int jobs = choose(o.jobs, s.default_jobs) > 0 ? choose(o.jobs, s.default_jobs) : cores;
  jobs = std::max(1, std::min<int>(jobs, static_cast<int>(queue.size())));
  const int threads = case_threads(o, s, jobs, cores);
  print_run_plan(s, queue, jobs, threads, dir);
  std::vector<Child> running;
  std::map<std::string, int> exit_codes;
  // The cases run in child processes (their own handlers after exec); system calls resume
  // after a signal, as under std::signal.
  const StopSignalGuard stop_signals(true, true);
  const bool tty = isatty(fileno(stdout)) != 0;
  auto last_print = std::chrono::steady_clock::now() - std::chrono::hours(1);
  std::size_t next = 0;  // queue[k] for k < next are taken
  int lines_drawn = 0;
  while ((next < queue.size() || !running.empty()) && stop_signal_received() == 0) {
    while (static_cast<int>(running.size()) < jobs && next < queue.size()) {
      const std::size_t pick = pick_case(queue, taken, next, running, dir);
      taken[pick] = true;
      while (next < queue.size() && taken[next]) ++next;
      const StudyCase* c = queue[pick];
      fs::create_directories(dir / c->id);
      if (CaseLock::held(dir / c->id)) {
        std::printf("case %s is running in another process: skipped\n", c->id.c_str());
        continue;
      }
      running.push_back({start_case_process(o, s, dir, *c, threads), c});
    }
    reap_finished(running, exit_codes, dir, lines_drawn);
    const auto now = std::chrono::steady_clock::now();
    const double since = std::chrono::duration<double>(now - last_print).count();
    if (!o.quiet && since >= (tty ? 1.0 : 60.0)) {
      last_print = now;
      draw_live_view(s, dir, jobs, tty, lines_drawn);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  // Interrupted: the running cases stop at a checkpoint; what is done is collected all the same
  // (the collect is quick, writes its files atomically and finishes under a further Ctrl-C, whose
  // handler only sets the flag).
  const bool interrupted = stop_signal_received() != 0;
  if (interrupted) stop_cases(running);
  StudyOptions co = o;
  co.quiet = false;
  study_collect(co);
  if (interrupted) return 130;
  int failed = 0;
  for (const auto& [id, code] : exit_codes) failed += code != 0;
  if (failed) std::printf("%d case(s) failed; see their status.json and log.txt\n", failed);
  return failed ? 1 : 0;
}

void check_results_folder(const Study& s, const std::string& dir) {
  claim_results_dir(s, dir, false);
}

}  // namespace gs
