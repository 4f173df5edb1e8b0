#include "direct_shear.hpp"

#include <omp.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>

#include <fmt/format.h>

#include "measurements.hpp"
#include "progress.hpp"
#include "provenance.hpp"
#include "shear_box.hpp"
#include "snapshot.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// A CSV file written row by row; closing checks for write errors (full disk).
struct Csv {
  std::FILE* f = nullptr;
  std::string path;
  Csv(const std::string& p, const std::string& header) : path(p) {
    f = std::fopen(p.c_str(), "w");
    if (!f) throw std::runtime_error(p + ": cannot write");
    std::fputs(header.c_str(), f);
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

}  // namespace

nlohmann::json run_direct_shear(const CaseConfig& c, const CaseRunOptions& opt) {
  const auto t_start = Clock::now();
  fs::create_directories(opt.out_dir);
  const fs::path dir(opt.out_dir);
  const int threads = resolve_threads(opt.threads);
  write_file_atomic((dir / "config.resolved.json").string(), case_to_json(c).dump(2) + "\n");
  write_file_atomic((dir / "provenance.json").string(),
                    provenance(threads, opt.command_line).dump(2) + "\n");
  Progress progress(opt.progress);
  nlohmann::json stages;
  const double L = c.box.length;
  const double target = c.normal_stress * L;  // platen force [N/m]

  // --- prepare ---------------------------------------------------------------------------------
  auto t0 = Clock::now();
  SpecimenReport rep;
  Particles particles = generate_specimen(
      c.specimen, c.box, c.engine, rep, [&](const std::string& st, double fr, const Simulation& s) {
        progress.update(st, fr, s.step_count(), fmt::format("N = {}", s.particles().size()));
      });
  stages["prepare"] = rep.to_json();
  stages["prepare"]["wall_seconds"] = seconds_since(t0);

  // --- consolidate -----------------------------------------------------------------------------
  t0 = Clock::now();
  Simulation sim(c.engine, std::move(particles), make_shear_box(c.box));
  const double dt = c.timestep_safety * sim.critical_time_step();
  sim.set_time_step(dt);
  PlatenServo servo;
  servo.target_force = target;
  servo.gain = c.servo_gain;
  servo.max_speed = c.servo_max_speed;
  servo.contact_stiffness = c.engine.contact.ball_wall.normal_stiffness;
  sim.add_controller(servo);
  double solid = 0.0;
  for (double r : sim.particles().r) solid += std::numbers::pi * r * r;
  const auto porosity = [&] { return 1.0 - solid / (L * platen_height(sim)); };
  const ConsolidationParams& k = c.consolidation;
  std::int64_t steps = 0;
  int passed = 0;
  double err = 1.0, ratio = 1.0;
  bool converged = false;
  while (steps < k.max_steps) {
    sim.run(k.check_interval);
    steps += k.check_interval;
    err = std::fabs(sim.walls()[kTopPlaten].force.y / target - 1.0);
    ratio = sim.unbalanced_force_ratio();
    check_state(sim, c, "consolidate");
    passed = (err < k.stress_tolerance && ratio < k.equilibrium_ratio) ? passed + 1 : 0;
    progress.update("consolidate", static_cast<double>(steps) / static_cast<double>(k.max_steps),
                    steps, fmt::format("stress error {:.4f}, unbalanced {:.2e}", err, ratio));
    if (steps >= k.min_steps && passed >= k.consecutive_checks) {
      converged = true;
      break;
    }
  }
  const Coordination z0 = coordination(sim);
  stages["consolidate"] = {
      {"steps", steps},
      {"converged", converged},
      {"stress_error", err},
      {"unbalanced_ratio", ratio},
      {"end_condition", fmt::format("stress error < {} and unbalanced ratio < {} for {} checks "
                                    "{} steps apart, after at least {} steps (else {} steps)",
                                    k.stress_tolerance, k.equilibrium_ratio, k.consecutive_checks,
                                    k.check_interval, k.min_steps, k.max_steps)},
      {"porosity", porosity()},
      {"height_mm", 1e3 * platen_height(sim)},
      {"wall_seconds", seconds_since(t0)}};
  Csv circles((dir / "circles.csv").string(),
              "stage,row,col,x_mm,y_mm,radius_mm,porosity,coordination,fabric_100_160,anisotropy,"
              "contacts\n");
  Csv profile((dir / "porosity_profile.csv").string(), "stage,y_mm,porosity\n");
  Csv map((dir / "porosity_map.csv").string(), "stage,ix,iy,x_mm,y_mm,porosity\n");
  nlohmann::json consolidated =
      write_field_measurements(sim, c, "consolidated", circles, profile, map);
  write_snapshot((dir / "consolidated").string(), sim, "consolidated");

  // --- shear -----------------------------------------------------------------------------------
  t0 = Clock::now();
  const double y0 = platen_height(sim);
  const double v = c.shear_speed;
  set_upper_box_velocity(sim.walls(), v);
  const auto total = static_cast<std::int64_t>(std::ceil(c.shear_displacement / (v * dt) - 1e-9));
  const std::int64_t every = std::max<std::int64_t>(1, std::llround(c.output.interval / (v * dt)));
  Csv ts(
      (dir / "timeseries.csv").string(),
      "shear_disp_mm,shear_stress_kPa,shear_stress_corrected_kPa,normal_stress_kPa,vertical_disp_"
      "mm,"
      "coordination,coordination_mech,porosity,kinetic_J,strain_J,friction_J,rolling_J,damping_J,"
      "work_J,unbalanced_ratio,servo_error,time_s,step\n");
  double peak = -1e300, peak_u = 0.0, min_dy = 0.0, err_sum = 0.0;
  std::int64_t rows = 0;
  const auto record = [&](std::int64_t s) {
    const double u = shear_displacement(sim);
    const double tau = -upper_box_force_x(sim.walls()) / L;
    const double sn = sim.walls()[kTopPlaten].force.y / L;
    const double dy = platen_height(sim) - y0;
    const Coordination z = coordination(sim);
    const EnergyBudget e = sim.energy();
    const double serr = sn / c.normal_stress - 1.0;
    fmt::print(ts.f,
               "{:.6f},{:.5f},{:.5f},{:.5f},{:.7f},{:.5f},{:.5f},{:.7f},{:.6e},{:.6e},{:.6e},{:.6e}"
               ",{:.6e},{:.6e},{:.4e},{:.5e},{:.9g},{}\n",
               1e3 * u, 1e-3 * tau, 1e-3 * tau * L / (L - u), 1e-3 * sn, 1e3 * dy, z.z, z.z_mech,
               porosity(), e.kinetic, e.strain, e.friction, e.rolling, e.damping(), e.work(),
               sim.unbalanced_force_ratio(), serr, sim.time(), sim.step_count());
    ++rows;
    if (s > 0) err_sum += serr;
    min_dy = std::min(min_dy, dy);
    if (s > 0 && tau > peak) {
      peak = tau;
      peak_u = u;
      write_snapshot((dir / "peak").string(), sim, "peak",
                     {{"shear_disp", u}, {"shear_stress", tau}});
    }
  };
  record(0);
  for (std::int64_t s = 1; s <= total; ++s) {
    sim.step();
    if (s % every == 0 || s == total) {
      check_state(sim, c, "shear");
      record(s);
      progress.update(
          "shear", static_cast<double>(s) / static_cast<double>(total), s,
          fmt::format("u = {:.3f}/{:.2f} mm, tau = {:.1f} kPa", 1e3 * shear_displacement(sim),
                      1e3 * c.shear_displacement, -1e-3 * upper_box_force_x(sim.walls()) / L));
    }
  }
  ts.close();
  stages["shear"] = {
      {"steps", total},
      {"end_condition", fmt::format("shear displacement {} m at {} m/s", c.shear_displacement, v)},
      {"wall_seconds", seconds_since(t0)}};
  nlohmann::json final_fields = write_field_measurements(sim, c, "final", circles, profile, map);
  circles.close();
  profile.close();
  map.close();
  write_snapshot((dir / "final").string(), sim, "final");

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
  const EnergyBudget e = sim.energy();
  const double mean_sn_error = rows > 1 ? err_sum / static_cast<double>(rows - 1) : 0.0;
  const double d50_m = 1e-3 * rep.stats.d50;
  const double gamma_dot = v / (c.box.height * 0.5);  // nominal: upper half shears over H/2
  const double inertial = gamma_dot * d50_m * std::sqrt(c.engine.density / c.normal_stress);
  nlohmann::json summary = {
      {"case", c.name},
      {"sample", c.sample},
      {"rolling_friction", c.engine.contact.ball_ball.rolling_friction},
      {"particles", sim.particles().size()},
      {"peak_shear_stress_kPa", 1e-3 * peak},
      {"shear_disp_at_peak_mm", 1e3 * peak_u},
      {"residual_shear_stress_kPa", residual},
      {"final_shear_stress_kPa", final_tau},
      {"final_vertical_disp_mm", 1e3 * (platen_height(sim) - y0)},
      {"largest_contraction_mm", std::max(0.0, -1e3 * min_dy)},
      {"coordination_initial", z0.z},
      {"coordination_final", final_fields["coordination"]},
      {"coordination_mech_initial", z0.z_mech},
      {"coordination_mech_final", final_fields["coordination_mech"]},
      {"porosity_shear_band", final_fields["porosity_shear_band"]},
      {"porosity_outside_band", final_fields["porosity_outside_band"]},
      {"fabric_100_160", final_fields["fabric"]["fraction_100_160"]},
      {"fabric_anisotropy", final_fields["fabric"]["anisotropy"]},
      {"porosity_generated", rep.porosity_reached},
      {"porosity_consolidated", stages["consolidate"]["porosity"]},
      {"normal_stress_mean_error", mean_sn_error},
      {"timestep_s", dt},
      {"inertial_number", inertial},
      {"steps", sim.step_count()},
      {"threads", threads},
      {"wall_seconds", seconds_since(t_start)},
      {"particle_steps_per_second",
       static_cast<double>(sim.particles().size()) *
           static_cast<double>(sim.step_count() + rep.expansion_steps + rep.equilibrium_steps) /
           seconds_since(t_start)},
      {"energy_J",
       {{"kinetic", e.kinetic},
        {"strain", e.strain},
        {"friction", e.friction},
        {"rolling", e.rolling},
        {"damping", e.damping()},
        {"work", e.work()}}},
      {"specimen", stages["prepare"]},
      {"stages", stages},
      {"consolidated", consolidated},
      {"final", final_fields}};
  write_file_atomic((dir / "summary.json").string(), summary.dump(2) + "\n");
  progress.finish(
      fmt::format("case {}: peak {:.1f} kPa at {:.3f} mm, final dy {:.4f} mm, Z {:.3f} -> {:.3f}",
                  c.name, 1e-3 * peak, 1e3 * peak_u, 1e3 * (platen_height(sim) - y0), z0.z,
                  final_fields["coordination"].get<double>()));
  return summary;
}

}  // namespace gs
