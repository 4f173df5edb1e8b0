#include "direct_shear.hpp"

#include <omp.h>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <numbers>

#include <fmt/format.h>

#include "checkpoint.hpp"
#include "json_input.hpp"
#include "measurements.hpp"
#include "progress.hpp"
#include "provenance.hpp"
#include "shear_box.hpp"
#include "snapshot.hpp"
#include "version.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// A CSV file written row by row; closing checks for write errors (full disk). Opened with
/// `resume_size` >= 0, an existing file is cut back to that many bytes and appended to.
struct Csv {
  std::FILE* f = nullptr;
  std::string path;
  Csv(const std::string& p, const std::string& header, std::int64_t resume_size = -1) : path(p) {
    if (resume_size >= 0) {
      std::error_code ec;
      fs::resize_file(p, static_cast<std::uintmax_t>(resume_size), ec);
      if (ec) throw std::runtime_error(p + ": cannot resume: " + ec.message());
      f = std::fopen(p.c_str(), "a");
    } else {
      f = std::fopen(p.c_str(), "w");
      if (f) std::fputs(header.c_str(), f);
    }
    if (!f) throw std::runtime_error(p + ": cannot write");
  }
  std::int64_t size() {
    if (std::fflush(f) != 0) throw std::runtime_error(path + ": write failed (disk full?)");
    return static_cast<std::int64_t>(std::ftell(f));
  }
  ~Csv() {
    if (f) std::fclose(f);
  }
  Csv(const Csv&) = delete;
  Csv& operator=(const Csv&) = delete;
  void close() {
    if (f && std::fclose(f) != 0) throw std::runtime_error(path + ": write failed (disk full?)");
    f = nullptr;
  }
};

struct Geometry {
  double length, shear_plane;
};

double platen_height(const Simulation& sim) {
  return sim.walls()[kTopPlaten].a.y;
}
double shear_displacement(const Simulation& sim) {
  return sim.walls()[kUpperLeft].a.x;
}

/// Throws UnphysicalState with a diagnostic if the state is not physical.
void check_state(const Simulation& sim, const CaseConfig& c, const std::string& stage) {
  const Particles& p = sim.particles();
  const double u = shear_displacement(sim);
  const double top = sim.walls()[kUpperLeft].b.y;
  const double ext = c.box.extension_length;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double v = std::hypot(p.vx[k], p.vy[k]);
    if (!std::isfinite(p.x[k]) || !std::isfinite(p.y[k]) || !std::isfinite(v))
      throw UnphysicalState(fmt::format("{}: particle {} has a non-finite state (t = {:.6g} s)",
                                        stage, p.id[k], sim.time()));
    if (v > c.max_particle_speed)
      throw UnphysicalState(
          fmt::format("{}: particle {} moves at {:.3g} m/s > max_particle_speed {:.3g} m/s "
                      "(t = {:.6g} s): the time step may be too large",
                      stage, p.id[k], v, c.max_particle_speed, sim.time()));
    if (p.x[k] < -ext || p.x[k] > c.box.length + ext + u || p.y[k] < -p.r[k] || p.y[k] > top)
      throw UnphysicalState(
          fmt::format("{}: particle {} escaped the box at ({:.6g}, {:.6g}) m (t = {:.6g} s)", stage,
                      p.id[k], p.x[k], p.y[k], sim.time()));
  }
}

nlohmann::json fabric_json(const Fabric& f) {
  return {{"contacts", f.contacts},
          {"rose_10deg", f.rose},
          {"fraction_100_160", f.fraction_100_160},
          {"anisotropy", f.anisotropy},
          {"principal_deg", f.principal_deg},
          {"phi", {f.phi_xx, f.phi_xy, f.phi_yy}}};
}

/// Circles, profile, map and band porosity of one state, appended to the stage CSV files.
nlohmann::json write_field_measurements(const Simulation& sim, const CaseConfig& c,
                                        const std::string& stage, Csv& circles, Csv& profile,
                                        Csv& map) {
  const double u = shear_displacement(sim), h = platen_height(sim), L = c.box.length;
  // The region both halves of the box cover: x in [u, L].
  const double x0 = u, x1 = L;
  const auto grid = circle_grid(x0, 0.0, x1, h, c.output.circle_rows, c.output.circle_cols);
  const auto meas = measure_circles(sim, grid);
  for (std::size_t k = 0; k < meas.size(); ++k) {
    const auto& m = meas[k];
    fmt::print(circles.f, "{},{},{},{:.6f},{:.6f},{:.6f},{:.6f},{:.5f},{:.5f},{:.5f},{}\n", stage,
               k / c.output.circle_cols, k % c.output.circle_cols, 1e3 * m.circle.center.x,
               1e3 * m.circle.center.y, 1e3 * m.circle.radius, m.porosity, m.coordination,
               m.fabric.fraction_100_160, m.fabric.anisotropy, m.fabric.contacts);
  }
  const auto prof = porosity_profile(sim, x0, x1, 0.0, h, c.output.profile_bins);
  for (std::size_t k = 0; k < prof.size(); ++k)
    fmt::print(profile.f, "{},{:.6f},{:.6f}\n", stage,
               1e3 * h * (static_cast<double>(k) + 0.5) / static_cast<double>(prof.size()),
               prof[k]);
  const int nx = c.output.map_nx, ny = c.output.map_ny;
  const auto pm = porosity_map(sim, x0, 0.0, x1, h, nx, ny);
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix)
      fmt::print(map.f, "{},{},{},{:.6f},{:.6f},{:.6f}\n", stage, ix, iy,
                 1e3 * (x0 + (x1 - x0) * (ix + 0.5) / nx), 1e3 * h * (iy + 0.5) / ny,
                 pm[iy * nx + ix]);
  const double yc = c.box.shear_plane_fraction * c.box.height;
  const BandPorosity band = band_porosity(sim, x0, x1, 0.0, h, yc, c.output.shear_band_half_width);
  const Coordination z = coordination(sim);
  return {{"porosity_shear_band", band.inside},
          {"porosity_outside_band", band.outside},
          {"coordination", z.z},
          {"coordination_mech", z.z_mech},
          {"rattlers", z.rattlers},
          {"fabric", fabric_json(contact_fabric(sim))},
          {"region_mm", {1e3 * x0, 0.0, 1e3 * x1, 1e3 * h}}};
}

/// Hash of a JSON document (FNV-1a of its canonical dump): identifies a configuration.
std::string config_hash(const nlohmann::json& j) {
  const std::string s = j.dump();
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char ch : s) {
    h ^= ch;
    h *= 1099511628211ull;
  }
  return fmt::format("{:016x}", h);
}

/// The part of a case that fixes its specimen (cache key).
nlohmann::json specimen_key(const CaseConfig& c) {
  nlohmann::json j = case_to_json(c);
  nlohmann::json k;
  k["algorithm"] = "radius-expansion-1";
  k["engine"] = kVersion;
  k["sample"] = j["sample"];
  k["box"] = j["box"];
  k["preparation"] = j["preparation"];
  k["density"] = j["density"];
  k["contact"] = j["contact"];  // stiffnesses (friction and rolling are replaced in preparation)
  k["local_damping"] = j["local_damping"];
  k["mass_scale"] = j["mass_scale"];
  k["skin_fraction"] = j["skin_fraction"];
  k["timestep"] = j["timestep"];
  k["contact"]["ball_ball"].erase("friction");
  k["contact"]["ball_ball"].erase("rolling_friction");
  k["contact"]["ball_wall"].erase("rolling_friction");
  return k;
}

/// Everything of a case run that is not in the engine state: saved in checkpoints.
struct RunState {
  std::string stage = "prepare";  ///< prepare, consolidate, shear, done
  // consolidate
  std::int64_t cons_steps = 0;
  std::int64_t cons_passed = 0;
  // shear
  std::int64_t shear_step = 0;
  double y0 = 0, peak = -1e300, peak_u = 0, min_dy = 0, err_sum = 0;
  std::int64_t rows = 0;
  // outputs
  std::int64_t ts_size = -1, circles_size = -1, profile_size = -1, map_size = -1;
  nlohmann::json stages = nlohmann::json::object();
  nlohmann::json consolidated = nlohmann::json::object();
  double wall_seconds = 0;  ///< accumulated over all sessions of this case
  std::int64_t sessions = 0;
  bool specimen_from_cache = false;  ///< only for the timing record (not saved: informative)
};

void save_checkpoint(const fs::path& dir, const std::string& hash, const RunState& st,
                     const Simulation& sim) {
  const fs::path path = dir / "checkpoint.h5", tmp = dir / "checkpoint.h5.tmp";
  try {
    H5File f(tmp.string(), 'w');
    f.attr("/", "config_hash", hash);
    f.attr("/", "stage", st.stage);
    f.write("/run_int", std::vector<std::int64_t>{st.cons_steps, st.cons_passed, st.shear_step,
                                                  st.rows, st.ts_size, st.circles_size,
                                                  st.profile_size, st.map_size, st.sessions});
    f.write("/run_double",
            std::vector<double>{st.y0, st.peak, st.peak_u, st.min_dy, st.err_sum, st.wall_seconds});
    f.attr("/", "stages", st.stages.dump());
    f.attr("/", "consolidated", st.consolidated.dump());
    save_simulation(f, "/state", sim);
    f.flush();
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);  // the old checkpoint stays; no partial new one
    throw;
  }
  fs::rename(tmp, path);  // atomic: a kill leaves the old or the new checkpoint
}

RunState load_run_state(const H5File& f) {
  RunState st;
  st.stage = f.attr_string("/", "stage");
  const auto vi = f.read_int64("/run_int");
  const auto vd = f.read_doubles("/run_double");
  if (vi.size() != 9 || vd.size() != 6)
    throw std::runtime_error(f.path() + ": bad checkpoint record");
  st.cons_steps = vi[0];
  st.cons_passed = vi[1];
  st.shear_step = vi[2];
  st.rows = vi[3];
  st.ts_size = vi[4];
  st.circles_size = vi[5];
  st.profile_size = vi[6];
  st.map_size = vi[7];
  st.sessions = vi[8];
  st.y0 = vd[0];
  st.peak = vd[1];
  st.peak_u = vd[2];
  st.min_dy = vd[3];
  st.err_sum = vd[4];
  st.wall_seconds = vd[5];
  st.stages = nlohmann::json::parse(f.attr_string("/", "stages"));
  st.consolidated = nlohmann::json::parse(f.attr_string("/", "consolidated"));
  return st;
}

/// The specimen: from the cache if there (and wanted), else generated (and cached).
Particles prepare_specimen(const CaseConfig& c, const CaseRunOptions& opt, SpecimenReport& rep,
                           nlohmann::json& report_json, bool& from_cache, Progress& progress) {
  from_cache = false;
  const nlohmann::json key = specimen_key(c);
  const std::string hash = config_hash(key);
  fs::path cache;
  if (!opt.specimen_cache_dir.empty()) {
    cache = fs::path(opt.specimen_cache_dir) /
            fmt::format("specimen-{}-seed{}-{}.h5", c.sample, c.specimen.seed, hash);
    if (fs::exists(cache)) {
      H5File f(cache.string(), 'r');
      if (f.attr_string("/", "key") == key.dump()) {
        // The report is that of the preparation itself: whether it came from the cache is not part
        // of the (reproducible) results.
        report_json = nlohmann::json::parse(f.attr_string("/", "report"));
        from_cache = true;
        rep.stats.d50 = report_json["d50_mm"].get<double>();
        rep.porosity_reached = report_json["porosity_reached"].get<double>();
        rep.count = report_json["count"].get<std::size_t>();
        rep.expansion_steps = report_json["expansion_steps"].get<std::int64_t>();
        rep.equilibrium_steps = report_json["equilibrium_steps"].get<std::int64_t>();
        return load_particles(f, "/specimen");
      }
    }
  }
  Particles p = generate_specimen(
      c.specimen, c.box, c.engine, rep, [&](const std::string& st, double fr, const Simulation& s) {
        const std::string detail = fmt::format("N = {}", s.particles().size());
        progress.update(st, fr, s.step_count(), detail);
        if (opt.on_status) opt.on_status(st, fr, detail);
      });
  report_json = rep.to_json();
  if (!cache.empty()) {
    fs::create_directories(cache.parent_path());
    const fs::path tmp = cache.string() + fmt::format(".tmp{}", static_cast<long>(::getpid()));
    {
      H5File f(tmp.string(), 'w');
      f.attr("/", "key", key.dump());
      f.attr("/", "report", report_json.dump());
      // The particles only (a Simulation around them gives the state back).
      Simulation holder(c.engine, p, {});
      save_simulation(f, "/specimen", holder);
    }
    fs::rename(tmp, cache);
  }
  return p;
}

PlatenServo make_servo(const CaseConfig& c) {
  PlatenServo servo;
  servo.target_force = c.normal_stress * c.box.length;
  servo.gain = c.servo_gain;
  servo.max_speed = c.servo_max_speed;
  servo.contact_stiffness = c.engine.contact.ball_wall.normal_stiffness;
  return servo;
}

}  // namespace

nlohmann::json run_direct_shear(const CaseConfig& c, const CaseRunOptions& opt) {
  const auto t_session = Clock::now();
  fs::create_directories(opt.out_dir);
  const fs::path dir(opt.out_dir);
  const int threads = resolve_threads(opt.threads);
  const nlohmann::json resolved = case_to_json(c);
  const std::string hash = config_hash(resolved);
  Progress progress(opt.progress);
  const double L = c.box.length;
  const double target = c.normal_stress * L;  // platen force [N/m]
  const auto status = [&](const std::string& stage, double fraction, const std::string& detail) {
    if (opt.on_status) opt.on_status(stage, fraction, detail);
  };

  // --- resume or start ---------------------------------------------------------------------------
  RunState st;
  std::unique_ptr<Simulation> sim;
  const fs::path ckpt = dir / "checkpoint.h5";
  if (fs::exists(ckpt)) {
    H5File f(ckpt.string(), 'r');
    if (f.attr_string("/", "config_hash") != hash)
      throw InputError(
          fmt::format("{}: the checkpoint belongs to another configuration of this case; "
                      "remove the folder to start again",
                      ckpt.string()));
    st = load_run_state(f);
    sim = std::make_unique<Simulation>(c.engine, load_particles(f, "/state"),
                                       load_walls(f, "/state"));
    restore_simulation(f, "/state", *sim);
    progress.finish(
        fmt::format("case {}: resuming at stage {}, step {}", c.name, st.stage, sim->step_count()));
  } else {
    write_file_atomic((dir / "config.resolved.json").string(), resolved.dump(2) + "\n");
  }
  ++st.sessions;
  nlohmann::json prov = provenance(threads, opt.command_line);
  prov["sessions"] = st.sessions;
  write_file_atomic((dir / "provenance.json").string(), prov.dump(2) + "\n");
  auto last_ckpt = Clock::now();
  const auto checkpoint = [&] {
    st.wall_seconds += seconds_since(last_ckpt);
    last_ckpt = Clock::now();
    save_checkpoint(dir, hash, st, *sim);
  };
  const auto checkpoint_due = [&] {
    return opt.checkpoint_interval_s > 0 && seconds_since(last_ckpt) >= opt.checkpoint_interval_s;
  };

  // --- prepare ---------------------------------------------------------------------------------
  SpecimenReport rep;
  if (st.stage == "prepare") {
    status("prepare", 0.0, "");
    nlohmann::json report;
    bool from_cache = false;
    Particles particles = prepare_specimen(c, opt, rep, report, from_cache, progress);
    st.specimen_from_cache = from_cache;
    st.stages["prepare"] = report;
    sim = std::make_unique<Simulation>(c.engine, std::move(particles), make_shear_box(c.box));
    sim->set_time_step(c.timestep_safety * sim->critical_time_step());
    st.stage = "consolidate";
    checkpoint();
  }
  const double dt = sim->time_step();
  sim->add_controller(make_servo(c));
  // Solid area summed in id order: the engine's storage order depends on when the run was last
  // resumed (it reorders every few neighbour builds), and the sum must not.
  double solid = 0.0;
  for (const std::int32_t q : sim->index_by_id())
    if (q >= 0) solid += std::numbers::pi * sim->particles().r[q] * sim->particles().r[q];
  const auto porosity = [&] { return 1.0 - solid / (L * platen_height(*sim)); };

  // --- consolidate -----------------------------------------------------------------------------
  const ConsolidationParams& k = c.consolidation;
  if (st.stage == "consolidate") {
    double err = 1.0, ratio = 1.0;
    bool converged = false;
    while (st.cons_steps < k.max_steps) {
      sim->run(k.check_interval);
      st.cons_steps += k.check_interval;
      err = std::fabs(sim->walls()[kTopPlaten].force.y / target - 1.0);
      ratio = sim->unbalanced_force_ratio();
      check_state(*sim, c, "consolidate");
      st.cons_passed =
          (err < k.stress_tolerance && ratio < k.equilibrium_ratio) ? st.cons_passed + 1 : 0;
      const std::string detail = fmt::format("stress error {:.4f}, unbalanced {:.2e}", err, ratio);
      const double frac = static_cast<double>(st.cons_steps) / static_cast<double>(k.max_steps);
      progress.update("consolidate", frac, sim->step_count(), detail);
      status("consolidate", frac, detail);
      if (st.cons_steps >= k.min_steps && st.cons_passed >= k.consecutive_checks) {
        converged = true;
        break;
      }
      if (checkpoint_due() && st.cons_steps < k.max_steps) checkpoint();
    }
    st.stages["consolidate"] = {
        {"steps", st.cons_steps},
        {"converged", converged},
        {"stress_error", err},
        {"unbalanced_ratio", ratio},
        {"end_condition", fmt::format("stress error < {} and unbalanced ratio < {} for {} checks "
                                      "{} steps apart, after at least {} steps (else {} steps)",
                                      k.stress_tolerance, k.equilibrium_ratio, k.consecutive_checks,
                                      k.check_interval, k.min_steps, k.max_steps)},
        {"porosity", porosity()},
        {"height_mm", 1e3 * platen_height(*sim)},
        {"coordination", coordination(*sim).z},
        {"coordination_mech", coordination(*sim).z_mech}};
    Csv circles((dir / "circles.csv").string(),
                "stage,row,col,x_mm,y_mm,radius_mm,porosity,coordination,fabric_100_160,anisotropy,"
                "contacts\n");
    Csv profile((dir / "porosity_profile.csv").string(), "stage,y_mm,porosity\n");
    Csv map((dir / "porosity_map.csv").string(), "stage,ix,iy,x_mm,y_mm,porosity\n");
    st.consolidated = write_field_measurements(*sim, c, "consolidated", circles, profile, map);
    st.circles_size = circles.size();
    st.profile_size = profile.size();
    st.map_size = map.size();
    circles.close();
    profile.close();
    map.close();
    write_snapshot((dir / "consolidated").string(), *sim, "consolidated");
    st.stage = "shear";
    st.y0 = platen_height(*sim);
    st.shear_step = 0;
    st.ts_size = -1;
    checkpoint();
  }

  // --- shear -----------------------------------------------------------------------------------
  const double v = c.shear_speed;
  const auto total = static_cast<std::int64_t>(std::ceil(c.shear_displacement / (v * dt) - 1e-9));
  const std::int64_t every = std::max<std::int64_t>(1, std::llround(c.output.interval / (v * dt)));
  if (st.stage == "shear") {
    set_upper_box_velocity(sim->walls(), v);
    Csv ts(
        (dir / "timeseries.csv").string(),
        "shear_disp_mm,shear_stress_kPa,shear_stress_corrected_kPa,normal_stress_kPa,vertical_disp_"
        "mm,"
        "coordination,coordination_mech,porosity,kinetic_J,strain_J,friction_J,rolling_J,damping_J,"
        "work_J,unbalanced_ratio,servo_error,time_s,step\n",
        st.ts_size);
    const auto record = [&](std::int64_t s) {
      const double u = shear_displacement(*sim);
      const double tau = -upper_box_force_x(sim->walls()) / L;
      const double sn = sim->walls()[kTopPlaten].force.y / L;
      const double dy = platen_height(*sim) - st.y0;
      const Coordination z = coordination(*sim);
      const EnergyBudget e = sim->energy();
      const double serr = sn / c.normal_stress - 1.0;
      fmt::print(ts.f,
                 "{:.6f},{:.5f},{:.5f},{:.5f},{:.7f},{:.5f},{:.5f},{:.7f},{:.6e},{:.6e},{:.6e},{:."
                 "6e},{:.6e},{:.6e},"
                 "{:.4e},{:.5e},{:.9g},{}\n",
                 1e3 * u, 1e-3 * tau, 1e-3 * tau * L / (L - u), 1e-3 * sn, 1e3 * dy, z.z, z.z_mech,
                 porosity(), e.kinetic, e.strain, e.friction, e.rolling, e.damping(), e.work(),
                 sim->unbalanced_force_ratio(), serr, sim->time(), sim->step_count());
      ++st.rows;
      if (s > 0) st.err_sum += serr;
      st.min_dy = std::min(st.min_dy, dy);
      if (s > 0 && tau > st.peak) {
        st.peak = tau;
        st.peak_u = u;
        write_snapshot((dir / "peak").string(), *sim, "peak",
                       {{"shear_disp", u}, {"shear_stress", tau}});
      }
    };
    if (st.shear_step == 0) record(0);
    while (st.shear_step < total) {
      // To the next row at once (run() keeps its threads between steps).
      const std::int64_t next = std::min(total, (st.shear_step / every + 1) * every);
      sim->run(next - st.shear_step);
      const std::int64_t s = st.shear_step = next;
      if (s % every == 0 || s == total) {
        check_state(*sim, c, "shear");
        record(s);
        const double frac = static_cast<double>(s) / static_cast<double>(total);
        const std::string detail =
            fmt::format("u = {:.3f}/{:.2f} mm, tau = {:.1f} kPa", 1e3 * shear_displacement(*sim),
                        1e3 * c.shear_displacement, -1e-3 * upper_box_force_x(sim->walls()) / L);
        progress.update("shear", frac, sim->step_count(), detail);
        status("shear", frac, detail);
        if (checkpoint_due() && s < total) {
          st.ts_size = ts.size();
          checkpoint();
        }
      }
    }
    ts.close();
    st.stages["shear"] = {{"steps", total},
                          {"end_condition", fmt::format("shear displacement {} m at {} m/s",
                                                        c.shear_displacement, v)}};
    Csv circles((dir / "circles.csv").string(), "", st.circles_size);
    Csv profile((dir / "porosity_profile.csv").string(), "", st.profile_size);
    Csv map((dir / "porosity_map.csv").string(), "", st.map_size);
    st.stages["final"] = write_field_measurements(*sim, c, "final", circles, profile, map);
    circles.close();
    profile.close();
    map.close();
    write_snapshot((dir / "final").string(), *sim, "final");
  } else if (st.stage != "done") {
    throw std::runtime_error(fmt::format("{}: unknown stage \"{}\"", ckpt.string(), st.stage));
  }
  const nlohmann::json final_fields = st.stages["final"];

  // --- summary ---------------------------------------------------------------------------------
  // Residual: mean over the last 10 % of the shear displacement, read back from the time series.
  double residual = 0.0, final_tau = 0.0;
  {
    std::FILE* f = std::fopen((dir / "timeseries.csv").string().c_str(), "r");
    char line[1024];
    int n = 0;
    double sum = 0.0;
    if (f && std::fgets(line, sizeof(line), f)) {
      while (std::fgets(line, sizeof(line), f)) {
        double u_mm = 0, tau = 0;
        if (std::sscanf(line, "%lf,%lf", &u_mm, &tau) == 2) {
          final_tau = tau;
          if (u_mm >= 0.9 * 1e3 * c.shear_displacement) {
            sum += tau;
            ++n;
          }
        }
      }
    }
    if (f) std::fclose(f);
    residual = n ? sum / n : final_tau;
  }
  const nlohmann::json& prep = st.stages["prepare"];
  const EnergyBudget e = sim->energy();
  const double mean_sn_error = st.rows > 1 ? st.err_sum / static_cast<double>(st.rows - 1) : 0.0;
  const double d50_m = 1e-3 * prep["d50_mm"].get<double>();
  const double gamma_dot = v / (c.box.height * 0.5);  // nominal: the upper half shears over H/2
  const double inertial = gamma_dot * d50_m * std::sqrt(c.engine.density / c.normal_stress);
  const std::int64_t prep_steps =
      prep["expansion_steps"].get<std::int64_t>() + prep["equilibrium_steps"].get<std::int64_t>();
  nlohmann::json summary = {
      {"case", c.name},
      {"sample", c.sample},
      {"rolling_friction", c.engine.contact.ball_ball.rolling_friction},
      {"particles", sim->particles().size()},
      {"peak_shear_stress_kPa", 1e-3 * st.peak},
      {"shear_disp_at_peak_mm", 1e3 * st.peak_u},
      {"residual_shear_stress_kPa", residual},
      {"final_shear_stress_kPa", final_tau},
      {"final_vertical_disp_mm", 1e3 * (platen_height(*sim) - st.y0)},
      {"largest_contraction_mm", std::max(0.0, -1e3 * st.min_dy)},
      {"coordination_initial", st.stages["consolidate"]["coordination"]},
      {"coordination_final", final_fields["coordination"]},
      {"coordination_mech_initial", st.stages["consolidate"]["coordination_mech"]},
      {"coordination_mech_final", final_fields["coordination_mech"]},
      {"porosity_shear_band", final_fields["porosity_shear_band"]},
      {"porosity_outside_band", final_fields["porosity_outside_band"]},
      {"fabric_100_160", final_fields["fabric"]["fraction_100_160"]},
      {"fabric_anisotropy", final_fields["fabric"]["anisotropy"]},
      {"porosity_generated", prep["porosity_reached"]},
      {"porosity_consolidated", st.stages["consolidate"]["porosity"]},
      {"normal_stress_mean_error", mean_sn_error},
      {"timestep_s", dt},
      {"inertial_number", inertial},
      {"steps", sim->step_count()},
      {"preparation_steps", prep_steps},
      {"energy_J",
       {{"kinetic", e.kinetic},
        {"strain", e.strain},
        {"friction", e.friction},
        {"rolling", e.rolling},
        {"damping", e.damping()},
        {"work", e.work()}}},
      {"specimen", prep},
      {"stages", st.stages},
      {"consolidated", st.consolidated}};
  write_file_atomic((dir / "summary.json").string(), summary.dump(2) + "\n");
  // Wall-clock figures differ from run to run: kept apart from the (reproducible) summary.
  if (st.stage != "done") st.wall_seconds += seconds_since(last_ckpt);
  const double particle_steps =
      static_cast<double>(sim->particles().size()) *
      static_cast<double>(sim->step_count() + (st.specimen_from_cache ? 0 : prep_steps));
  const nlohmann::json timing = {
      {"wall_seconds", st.wall_seconds},
      {"sessions", st.sessions},
      {"threads", threads},
      {"particle_steps", particle_steps},
      {"particle_steps_per_second", st.wall_seconds > 0 ? particle_steps / st.wall_seconds : 0.0},
      {"this_session_seconds", seconds_since(t_session)}};
  write_file_atomic((dir / "timing.json").string(), timing.dump(2) + "\n");
  if (st.stage != "done") {
    st.stage = "done";
    save_checkpoint(dir, hash, st, *sim);  // a finished case stays finished
  }
  progress.finish(
      fmt::format("case {}: peak {:.1f} kPa at {:.3f} mm, final dy {:.4f} mm, Z {:.3f} -> {:.3f}",
                  c.name, 1e-3 * st.peak, 1e3 * st.peak_u, 1e3 * (platen_height(*sim) - st.y0),
                  st.stages["consolidate"]["coordination"].get<double>(),
                  final_fields["coordination"].get<double>()));
  summary["wall_seconds"] = st.wall_seconds;
  return summary;
}

}  // namespace gs
