#include "bench.hpp"

#include <omp.h>
#include <unistd.h>

#include <time.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>

#include "h5file.hpp"
#include "progress.hpp"
#include "shear_box.hpp"
#include "specimen.hpp"
#include "version.hpp"

#ifndef GRANSHEAR_SOURCE_DIR
#define GRANSHEAR_SOURCE_DIR "."
#endif

namespace gs {
namespace {

double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

constexpr double kSafety = 0.3;        // automatic time step safety factor of the cases
constexpr double kStress = 150e3;      // [Pa]
constexpr double kShearSpeed = 0.005;  // [m/s]
constexpr std::uint64_t kSeed = 20261213;

EngineParams bench_engine() {
  EngineParams e;
  e.contact.ball_ball.rolling_friction = 0.3;
  e.local_damping = 0.7;
  return e;
}

SpecimenParams bench_specimen() {
  SpecimenParams sp;
  sp.gradation.diameter_mm = {0.175, 0.35};
  sp.gradation.passing_pct = {0.0, 100.0};
  sp.seed = kSeed;
  return sp;
}

std::string exe_dir() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : p.parent_path().string();
}

struct Packing {
  Particles p;
  double platen_y = 0;
};

void save_packing(const std::string& path, const Simulation& sim) {
  const std::string tmp = path + ".tmp";
  {
    H5File f(tmp, 'w');
    const Particles& p = sim.particles();
    f.write("/id", p.id);
    f.write("/x", p.x);
    f.write("/y", p.y);
    f.write("/r", p.r);
    f.write("/vx", p.vx);
    f.write("/vy", p.vy);
    f.write("/w", p.w);
    f.attr("/", "platen_y", sim.walls()[kTopPlaten].a.y);
  }
  std::filesystem::rename(tmp, path);
}

Packing load_packing(const std::string& path) {
  H5File f(path, 'r');
  Packing k;
  k.p.id = f.read_int64("/id");
  k.p.x = f.read_doubles("/x");
  k.p.y = f.read_doubles("/y");
  k.p.r = f.read_doubles("/r");
  k.p.vx = f.read_doubles("/vx");
  k.p.vy = f.read_doubles("/vy");
  k.p.w = f.read_doubles("/w");
  const std::size_t n = k.p.x.size();
  k.p.theta.assign(n, 0.0);
  for (auto* v : {&k.p.inv_m, &k.p.inv_i, &k.p.fx, &k.p.fy, &k.p.t}) v->assign(n, 0.0);
  k.platen_y = f.attr_double("/", "platen_y");
  return k;
}

Packing prepare(const std::string& path) {
  fmt::print(stderr, "bench: preparing the packing once (cached in {})\n", path);
  Progress prog(true, 10.0);
  SpecimenReport rep;
  const ShearBoxGeometry box;
  Particles p = generate_specimen(bench_specimen(), box, bench_engine(), rep,
                                  [&](const std::string& st, double fr, const Simulation& s) {
                                    prog.update(st, fr, s.step_count());
                                  });
  Simulation sim(bench_engine(), std::move(p), make_shear_box(box));
  sim.set_time_step(kSafety * sim.critical_time_step());
  PlatenServo servo;
  servo.target_force = kStress * box.length;
  sim.add_controller(servo);
  // Consolidate as a case does (case_config.hpp defaults): stress within 1 % and unbalanced-force
  // ratio below 1e-3 at three checks in a row, after at least 20,000 steps, and the platen
  // settled (below 1 mm/s), so that the timed shear starts from rest.
  int passed = 0;
  for (int chunk = 1; chunk <= 3000; ++chunk) {
    sim.run(1000);
    const double err = std::fabs(sim.walls()[kTopPlaten].force.y / servo.target_force - 1.0);
    const double ratio = sim.unbalanced_force_ratio();
    const double vp = std::fabs(sim.walls()[kTopPlaten].velocity.y);
    passed = (err < 0.01 && ratio < 1e-3 && vp < 1e-3) ? passed + 1 : 0;
    prog.update("consolidate", chunk / 3000.0, sim.step_count(),
                fmt::format("stress err {:.3f} ratio {:.2e}", err, ratio));
    if (chunk >= 20 && passed >= 3) break;
  }
  prog.finish(fmt::format("bench: packing of {} disks ready", sim.particles().size()));
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  save_packing(path, sim);
  return load_packing(path);
}

}  // namespace

int run_bench(const BenchOptions& opt) {
  const std::string cache_dir = opt.cache_dir.empty() ? exe_dir() + "/bench-cache" : opt.cache_dir;
  const std::string cache = fmt::format("{}/fine-n015-seed{}-v2.h5", cache_dir, kSeed);
  Packing pk = std::filesystem::exists(cache) ? load_packing(cache) : prepare(cache);

  omp_set_num_threads(opt.threads);
  ShearBoxGeometry box;
  std::vector<Wall> walls = make_shear_box(box);
  walls[kTopPlaten].a.y = walls[kTopPlaten].b.y = pk.platen_y;
  EngineParams engine = bench_engine();
  if (opt.skin_fraction >= 0.0) engine.skin_fraction = opt.skin_fraction;
  engine.fused_step = !opt.phased;
  Simulation sim(engine, std::move(pk.p), walls);
  sim.set_time_step(kSafety * sim.critical_time_step());
  PlatenServo servo;
  servo.target_force = kStress * box.length;
  sim.add_controller(servo);
  set_upper_box_velocity(sim.walls(), kShearSpeed);
  sim.run(opt.warmup);
  sim.enable_timers(true);
  const std::int64_t builds0 = sim.neighbor_builds();
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = process_cpu_seconds();
  sim.run(opt.steps);
  const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu = process_cpu_seconds() - cpu0;
  const std::size_t n = sim.particles().size();
  const double cpp =
      2.0 * static_cast<double>(sim.pair_contacts().touching()) / static_cast<double>(n);
  const double ns = sec * 1e9 / (static_cast<double>(n) * static_cast<double>(opt.steps));

  const std::time_t now = std::time(nullptr);
  char date[32];
  std::strftime(date, sizeof(date), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  char host[128] = {0};
  gethostname(host, sizeof(host) - 1);
  const std::string header =
      "date,commit,host,threads,particles,steps,contacts_per_particle,candidates_per_particle,"
      "neighbor_builds,dt_s,seconds,ns_per_particle_step";
  const std::string row =
      fmt::format("{},{},{},{},{},{},{:.3f},{:.3f},{},{:.4g},{:.4f},{:.2f}", date, kGitCommit, host,
                  opt.threads, n, opt.steps, cpp,
                  static_cast<double>(sim.pair_contacts().size()) / static_cast<double>(n),
                  sim.neighbor_builds() - builds0, sim.time_step(), sec, ns);
  fmt::print("{}\n{}\n", header, row);
  {
    const Particles& q = sim.particles();
    std::vector<double> sp(q.size());
    for (std::size_t k = 0; k < q.size(); ++k) sp[k] = std::hypot(q.vx[k], q.vy[k]);
    std::sort(sp.begin(), sp.end());
    fmt::print(stderr, "speeds: median {:.3g} p99 {:.3g} max {:.3g} m/s; platen vy {:.3g}\n",
               sp[sp.size() / 2], sp[sp.size() * 99 / 100], sp.back(),
               sim.walls()[kTopPlaten].velocity.y);
  }
  const auto& tm = sim.timers();
  const double per = 1e9 / (static_cast<double>(n) * static_cast<double>(opt.steps));
  // On a shared machine the wall time of one thread includes the time the host gave the core
  // to others; the process's CPU time does not (with several threads it includes their
  // spinning at the barriers).
  fmt::print(stderr, "CPU time [ns/particle-step, all threads]: {:.2f}\n", cpu * per);
  if (opt.phased)
    fmt::print(stderr,
               "phases [ns/particle-step]: neighbour {:.2f}, ball-ball {:.2f}, walls+servo {:.2f}, "
               "integrate {:.2f}\n",
               tm[0] * per, tm[1] * per, tm[2] * per, tm[3] * per);
  else {
    std::string busy;
    for (const double b : sim.thread_busy()) busy += fmt::format(" {:.2f}", b * per);
    fmt::print(stderr,
               "phases [ns/particle-step]: neighbour {:.2f}, band pass (ball-ball, walls, "
               "integration) {:.2f} (threads busy:{}), serial part of a step {:.2f} (of which "
               "servo and walls {:.2f})\n",
               tm[0] * per, tm[4] * per, busy, tm[3] * per, tm[2] * per);
  }
  if (!opt.no_append && !opt.phased) {
    const std::string csv = opt.csv_path.empty()
                                ? std::string(GRANSHEAR_SOURCE_DIR) + "/results/bench/bench.csv"
                                : opt.csv_path;
    const bool fresh = !std::filesystem::exists(csv);
    std::filesystem::create_directories(std::filesystem::path(csv).parent_path());
    std::ofstream out(csv, std::ios::app);
    if (!out) throw std::runtime_error(csv + ": cannot append");
    if (fresh) out << header << "\n";
    out << row << "\n";
  }
  return 0;
}

}  // namespace gs
