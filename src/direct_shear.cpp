#include "direct_shear.hpp"

#include <omp.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <numbers>

#include <fmt/format.h>

#include "case_schema.hpp"
#include "contact_law.hpp"
#include "csv_columns.hpp"
#include "density_target.hpp"
#include "json_input.hpp"
#include "measurements.hpp"
#include "provenance.hpp"
#include "results_files.hpp"
#include "shear_box.hpp"
#include "snapshot.hpp"
#include "specimen.hpp"
#include "statistics.hpp"
#include "threads.hpp"
#include "trigger.hpp"
#include "version.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double platen_height(const Simulation& sim) {
  return specimen_height(sim.walls());
}

/// Throws UnphysicalState with a diagnostic if the state is not physical: non-finite, faster
/// than max_particle_speed (unless `speed` is false: the radius expansion makes fast rattlers),
/// or outside the box as the walls stand.
void check_state(const Simulation& sim, const CaseConfig& c, const std::string& stage,
                 bool speed = true) {
  const Particles& p = sim.particles();
  const std::vector<Wall>& w = sim.walls();
  const double u = upper_box_offset(w);
  const double x_lo = w[kLowerLeft].a.x - c.box.extension_length;
  const double x_hi = w[kLowerRight].a.x + c.box.extension_length + std::max(0.0, u);
  const double top = w[kUpperLeft].b.y;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double v = std::hypot(p.vx[k], p.vy[k]);
    if (!std::isfinite(p.x[k]) || !std::isfinite(p.y[k]) || !std::isfinite(v))
      throw UnphysicalState(fmt::format("{}: particle {} has a non-finite state (t = {:.6g} s)",
                                        stage, p.id[k], sim.time()));
    if (speed && v > c.max_particle_speed)
      throw UnphysicalState(fmt::format(
          "{}: particle {} moves at {:.3g} m/s > max_particle_speed {:.3g} m/s (t = {:.6g} s): {}",
          stage, p.id[k], v, c.max_particle_speed, sim.time(),
          c.max_particle_speed < CaseConfig{}.max_particle_speed
              ? fmt::format("the bound set in the case is below the default {:g} m/s, which a "
                            "physical run can exceed (a slip event); raise it and run again to "
                            "resume from the checkpoint",
                            CaseConfig{}.max_particle_speed)
              : "the time step may be too large, or a slip event at a high stress threw a disk "
                "(raising max_particle_speed and running again resumes the case, "
                "docs/case-format.md)"));
    if (p.x[k] < x_lo || p.x[k] > x_hi || p.y[k] < -p.r[k] || p.y[k] > top)
      throw UnphysicalState(
          fmt::format("{}: particle {} escaped the box at ({:.6g}, {:.6g}) m (t = {:.6g} s)", stage,
                      p.id[k], p.x[k], p.y[k], sim.time()));
  }
}

/// Solid area of the disks, summed in id order: the engine's storage order depends on when the
/// run was last resumed (it reorders every few neighbour builds), and the sum must not.
double solid_area(const Simulation& sim) {
  double solid = 0.0;
  for (const std::int32_t q : sim.index_by_id())
    if (q >= 0) solid += std::numbers::pi * sim.particles().r[q] * sim.particles().r[q];
  return solid;
}

double box_porosity(const Simulation& sim, double solid) {
  return 1.0 - solid / (box_length(sim.walls()) * platen_height(sim));
}

/// PFC's way of bounding the step, for comparison with the case's: for every disk with contacts,
/// sqrt(m / lambda_max(K)) and sqrt(I / k_rot), K = sum over its touching contacts of
/// k_n n n^T + k_s t t^T, k_rot = sum of k_s R^2 (+ k_s Rbar^2 with rolling resistance); the
/// smallest over the disks [s] (no safety factor; inf without contacts).
double summed_stiffness_timestep(const Simulation& sim, const ContactModel& m) {
  const Particles& p = sim.particles();
  const std::size_t n = p.size();
  std::vector<double> kxx(n, 0.0), kyy(n, 0.0), kxy(n, 0.0), krot(n, 0.0);
  const auto add = [&](std::size_t q, Vec2 nrm, const ContactParams& c, double rbar) {
    kxx[q] += c.normal_stiffness * nrm.x * nrm.x + c.shear_stiffness * nrm.y * nrm.y;
    kyy[q] += c.normal_stiffness * nrm.y * nrm.y + c.shear_stiffness * nrm.x * nrm.x;
    kxy[q] += (c.normal_stiffness - c.shear_stiffness) * nrm.x * nrm.y;
    krot[q] += c.shear_stiffness * p.r[q] * p.r[q] +
               (c.rolling_friction > 0.0 ? c.shear_stiffness * rbar * rbar : 0.0);
  };
  const PairContacts& pc = sim.pair_contacts();
  for (std::size_t k = 0; k < pc.size(); ++k) {
    if (!(pc.fn[k] > 0.0)) continue;
    const std::size_t i = pc.i[k], j = pc.j[k];
    const Vec2 d{p.x[j] - p.x[i], p.y[j] - p.y[i]};
    const Vec2 nrm = (1.0 / norm(d)) * d;
    const double rbar = p.r[i] * p.r[j] / (p.r[i] + p.r[j]);
    add(i, nrm, m.ball_ball, rbar);
    add(j, nrm, m.ball_ball, rbar);
  }
  const WallContacts& wc = sim.wall_contacts();
  for (std::size_t k = 0; k < wc.size(); ++k) {
    if (!(wc.fn[k] > 0.0)) continue;
    const std::size_t q = wc.p[k];
    const Wall& w = sim.walls()[wc.w[k]];
    const Vec2 x{p.x[q], p.y[q]};
    const Vec2 d = x - closest_point_on_segment(w.a, w.b, x);
    add(q, (1.0 / norm(d)) * d, m.ball_wall, p.r[q]);
  }
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t q = 0; q < n; ++q) {
    if (krot[q] == 0.0) continue;
    const double h = 0.5 * (kxx[q] + kyy[q]);
    const double lmax = h + std::hypot(0.5 * (kxx[q] - kyy[q]), kxy[q]);
    best = std::min(
        {best, std::sqrt(1.0 / (p.inv_m[q] * lmax)), std::sqrt(1.0 / (p.inv_i[q] * krot[q]))});
  }
  return best;
}

nlohmann::json fabric_json(const Fabric& f) {
  return {{"contacts", f.contacts},
          {"rose_10deg", f.rose},
          {"fraction_100_160", f.fraction_100_160},
          {"anisotropy", f.anisotropy},
          {"principal_deg", f.principal_deg},
          {"phi", {f.phi_xx, f.phi_xy, f.phi_yy}}};
}

/// Rows of the field measurements (circles.csv, porosity_profile.csv, porosity_map.csv), in the
/// units of their columns.
struct CircleRow {
  std::string stage;
  long long row, col;
  double x_mm, y_mm, radius_mm, porosity, coordination, fabric_100_160, anisotropy;
  long long contacts;
};

const std::vector<CsvColumn<CircleRow>>& circle_columns() {
  using R = CircleRow;
  static const std::vector<CsvColumn<R>> columns = {
      csv_column<R>("stage", "{}", [](const R& r) { return r.stage; }),
      csv_column<R>("row", "{}", [](const R& r) { return r.row; }),
      csv_column<R>("col", "{}", [](const R& r) { return r.col; }),
      csv_column<R>("x_mm", "{:.6f}", [](const R& r) { return r.x_mm; }),
      csv_column<R>("y_mm", "{:.6f}", [](const R& r) { return r.y_mm; }),
      csv_column<R>("radius_mm", "{:.6f}", [](const R& r) { return r.radius_mm; }),
      csv_column<R>("porosity", "{:.6f}", [](const R& r) { return r.porosity; }),
      csv_column<R>("coordination", "{:.5f}", [](const R& r) { return r.coordination; }),
      csv_column<R>("fabric_100_160", "{:.5f}", [](const R& r) { return r.fabric_100_160; }),
      csv_column<R>("anisotropy", "{:.5f}", [](const R& r) { return r.anisotropy; }),
      csv_column<R>("contacts", "{}", [](const R& r) { return r.contacts; })};
  return columns;
}

struct ProfileRow {
  std::string stage;
  double y_mm, porosity;
};

const std::vector<CsvColumn<ProfileRow>>& profile_columns() {
  using R = ProfileRow;
  static const std::vector<CsvColumn<R>> columns = {
      csv_column<R>("stage", "{}", [](const R& r) { return r.stage; }),
      csv_column<R>("y_mm", "{:.6f}", [](const R& r) { return r.y_mm; }),
      csv_column<R>("porosity", "{:.6f}", [](const R& r) { return r.porosity; })};
  return columns;
}

struct MapRow {
  std::string stage;
  int ix, iy;
  double x_mm, y_mm, porosity;
};

const std::vector<CsvColumn<MapRow>>& map_columns() {
  using R = MapRow;
  static const std::vector<CsvColumn<R>> columns = {
      csv_column<R>("stage", "{}", [](const R& r) { return r.stage; }),
      csv_column<R>("ix", "{}", [](const R& r) { return r.ix; }),
      csv_column<R>("iy", "{}", [](const R& r) { return r.iy; }),
      csv_column<R>("x_mm", "{:.6f}", [](const R& r) { return r.x_mm; }),
      csv_column<R>("y_mm", "{:.6f}", [](const R& r) { return r.y_mm; }),
      csv_column<R>("porosity", "{:.6f}", [](const R& r) { return r.porosity; })};
  return columns;
}

/// Circles, profile, map and band porosity of one state (rows of the CSV streams with `label`),
/// over the region both halves of the box cover: x from the lower-left wall + u to the
/// lower-right wall, y from the bottom to the platen.
nlohmann::json write_field_measurements(CaseRun& run, const CaseConfig& c,
                                        const std::string& label) {
  const Simulation& sim = *run.sim;
  const std::vector<Wall>& w = sim.walls();
  const double x_left = w[kLowerLeft].a.x;
  const double x0 = x_left + upper_box_offset(w), x1 = w[kLowerRight].a.x;
  const double y0 = w[kBottom].a.y, h = platen_height(sim), y1 = y0 + h;
  const auto grid = circle_grid(x0, y0, x1, y1, c.output.circle_rows, c.output.circle_cols);
  const auto meas = measure_circles(sim, grid);
  if (std::FILE* f = run.stream("circles.csv", csv_header(circle_columns())))
    for (std::size_t k = 0; k < meas.size(); ++k) {
      const auto& m = meas[k];
      write_csv_row(
          f, circle_columns(),
          CircleRow{label, static_cast<long long>(k / c.output.circle_cols),
                    static_cast<long long>(k % c.output.circle_cols), 1e3 * m.circle.center.x,
                    1e3 * m.circle.center.y, 1e3 * m.circle.radius, m.porosity, m.coordination,
                    m.fabric.fraction_100_160, m.fabric.anisotropy,
                    static_cast<long long>(m.fabric.contacts)});
    }
  const auto prof = porosity_profile(sim, x0, x1, y0, y1, c.output.profile_bins);
  if (std::FILE* f = run.stream("porosity_profile.csv", csv_header(profile_columns())))
    for (std::size_t k = 0; k < prof.size(); ++k)
      write_csv_row(f, profile_columns(),
                    ProfileRow{label,
                               1e3 * (y0 + h * (static_cast<double>(k) + 0.5) /
                                               static_cast<double>(prof.size())),
                               prof[k]});
  const int nx = c.output.map_nx, ny = c.output.map_ny;
  const auto pm = porosity_map(sim, x0, y0, x1, y1, nx, ny);
  if (std::FILE* f = run.stream("porosity_map.csv", csv_header(map_columns())))
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix)
        write_csv_row(f, map_columns(),
                      MapRow{label, ix, iy, 1e3 * (x0 + (x1 - x0) * (ix + 0.5) / nx),
                             1e3 * (y0 + h * (iy + 0.5) / ny), pm[iy * nx + ix]});
  const double yc = c.box.shear_plane_fraction * c.box.height;
  const BandPorosity band = band_porosity(sim, x0, x1, y0, y1, yc, c.output.shear_band_half_width);
  const Coordination z = coordination(sim);
  return {{"porosity_shear_band", band.inside},
          {"porosity_outside_band", band.outside},
          {"coordination", z.z},
          {"coordination_mech", z.z_mech},
          {"rattlers", z.rattlers},
          {"fabric", fabric_json(contact_fabric(sim))},
          {"region_mm", {1e3 * x0, 1e3 * y0, 1e3 * x1, 1e3 * y1}}};
}

void snapshot(CaseRun& run, const std::string& name, const std::map<std::string, double>& extra) {
  if (run.has_outputs()) write_snapshot((run.dir() / name).string(), *run.sim, name, extra);
}

/// The case's contact model with the ball-ball rolling coefficient replaced.
ContactModel with_rolling(const CaseConfig& c, double mu_r) {
  ContactModel m = c.engine.contact;
  m.ball_ball.rolling_friction = mu_r;
  return m;
}

// --- the CSV streams' columns ---------------------------------------------------------------

/// A row of consolidation.csv, as measured (SI).
struct ConsolidationRow {
  std::int64_t step;
  double time, platen_force, box_length, left_stress, right_stress, height, porosity, z, ratio;
};

const std::vector<CsvColumn<ConsolidationRow>>& consolidation_columns() {
  using R = ConsolidationRow;
  static const std::vector<CsvColumn<R>> columns = {
      csv_column<R>("step", "{}", [](const R& r) { return r.step; }),
      csv_column<R>("time_s", "{:.9g}", [](const R& r) { return r.time; }),
      csv_column<R>("normal_stress_kPa", "{:.5f}",
                    [](const R& r) { return 1e-3 * r.platen_force / r.box_length; }),
      csv_column<R>("lateral_stress_left_kPa", "{:.5f}",
                    [](const R& r) { return 1e-3 * r.left_stress; }),
      csv_column<R>("lateral_stress_right_kPa", "{:.5f}",
                    [](const R& r) { return 1e-3 * r.right_stress; }),
      csv_column<R>("box_length_mm", "{:.7f}", [](const R& r) { return 1e3 * r.box_length; }),
      csv_column<R>("height_mm", "{:.7f}", [](const R& r) { return 1e3 * r.height; }),
      csv_column<R>("porosity", "{:.7f}", [](const R& r) { return r.porosity; }),
      csv_column<R>("coordination", "{:.5f}", [](const R& r) { return r.z; }),
      csv_column<R>("unbalanced_ratio", "{:.4e}", [](const R& r) { return r.ratio; })};
  return columns;
}

/// A row of timeseries.csv, as measured (SI; L the loaded length L_c).
struct TimeseriesRow {
  double u, tau, tau_lower, normal_stress, lateral_stress, dy, L, z, z_mech, porosity;
  EnergyBudget e;
  double unbalanced, servo_error, time;
  std::int64_t step;
};

const std::vector<CsvColumn<TimeseriesRow>>& timeseries_columns() {
  using R = TimeseriesRow;
  static const std::vector<CsvColumn<R>> columns = {
      csv_column<R>("shear_disp_mm", "{:.6f}", [](const R& r) { return 1e3 * r.u; }),
      csv_column<R>("shear_stress_kPa", "{:.5f}", [](const R& r) { return 1e-3 * r.tau; }),
      csv_column<R>("shear_stress_corrected_kPa", "{:.5f}",
                    [](const R& r) { return 1e-3 * r.tau * r.L / (r.L - std::fabs(r.u)); }),
      csv_column<R>("shear_stress_lower_kPa", "{:.5f}",
                    [](const R& r) { return 1e-3 * r.tau_lower; }),
      csv_column<R>("normal_stress_kPa", "{:.5f}",
                    [](const R& r) { return 1e-3 * r.normal_stress; }),
      csv_column<R>("lateral_stress_kPa", "{:.5f}",
                    [](const R& r) { return 1e-3 * r.lateral_stress; }),
      csv_column<R>("vertical_disp_mm", "{:.7f}", [](const R& r) { return 1e3 * r.dy; }),
      csv_column<R>("coordination", "{:.5f}", [](const R& r) { return r.z; }),
      csv_column<R>("coordination_mech", "{:.5f}", [](const R& r) { return r.z_mech; }),
      csv_column<R>("porosity", "{:.7f}", [](const R& r) { return r.porosity; }),
      csv_column<R>("kinetic_J_per_m", "{:.6e}", [](const R& r) { return r.e.kinetic; }),
      csv_column<R>("strain_J_per_m", "{:.6e}", [](const R& r) { return r.e.strain; }),
      csv_column<R>("friction_J_per_m", "{:.6e}", [](const R& r) { return r.e.friction; }),
      csv_column<R>("rolling_J_per_m", "{:.6e}", [](const R& r) { return r.e.rolling; }),
      csv_column<R>("damping_J_per_m", "{:.6e}", [](const R& r) { return r.e.damping(); }),
      csv_column<R>("work_J_per_m", "{:.6e}", [](const R& r) { return r.e.work(); }),
      csv_column<R>("unbalanced_ratio", "{:.4e}", [](const R& r) { return r.unbalanced; }),
      csv_column<R>("servo_error", "{:.5e}", [](const R& r) { return r.servo_error; }),
      csv_column<R>("time_s", "{:.9g}", [](const R& r) { return r.time; }),
      csv_column<R>("step", "{}", [](const R& r) { return r.step; })};
  return columns;
}

// --- wall control --------------------------------------------------------------------------

/// The platen held at the normal stress over the box's length (consolidation and shear).
GroupControl platen_servo(const CaseConfig& c) {
  return platen_group(c.normal_stress, {c.servo_gain, c.servo_max_speed,
                                        c.engine.contact.ball_wall.normal_stiffness});
}

/// A side group held at the lateral stress over the specimen's height (servo confinement).
GroupControl side_servo(const CaseConfig& c, bool left) {
  return GroupControl::servo(
      left ? left_side_walls() : right_side_walls(), 0, left ? -1.0 : 1.0, lateral_stress_target(c),
      LoadedLength::specimen_height,
      {c.lateral_gain, c.lateral_max_speed, c.engine.contact.ball_wall.normal_stiffness});
}

// --- prepare ---------------------------------------------------------------------------------

class PrepareStage final : public Stage {
 public:
  explicit PrepareStage(const CaseConfig& c) : c_(c), prep_(c.specimen, c.box) {}
  std::string name() const override { return "prepare"; }
  nlohmann::json cache_inputs() const override {
    // What fixes the specimen: the keys tagged specimen (case_schema.cpp), as case_to_json
    // writes them (density_scaling_diameter only when set, so that the entries of cases without
    // it keep their keys). The ball-ball friction and the rolling coefficients, which the
    // preparation replaces by its own, are not.
    nlohmann::json k = case_keys_json(c_, key_tag::specimen, false);
    k["algorithm"] = "radius-expansion-2";
    return k;
  }
  void begin(CaseRun& run) override { run.sim = prep_.place(c_.engine); }
  void enter(CaseRun& run) override {
    run.sim->set_contact_model(prep_.engine(c_.engine).contact);
    run.sim->clear_controllers();
    BoxControl{}.enter(run.sim->walls());  // every wall stands still
  }
  bool advance(CaseRun& run) override { return prep_.advance(*run.sim); }
  double fraction(const CaseRun&) const override { return prep_.fraction(); }
  std::string detail(const CaseRun&) const override { return prep_.detail(); }
  void end(CaseRun& run) override { run.records["prepare"] = prep_.report().to_json(); }
  nlohmann::json save() const override { return prep_.save(); }
  void restore(const nlohmann::json& j) override { prep_.restore(j); }
  void check(const CaseRun& run) const override { check_state(*run.sim, c_, "prepare", false); }

 private:
  const CaseConfig& c_;
  SpecimenPreparation prep_;
};

// --- consolidate -----------------------------------------------------------------------------

class ConsolidateStage final : public Stage {
 public:
  explicit ConsolidateStage(const CaseConfig& c) : c_(c) {
    control_.groups = {platen_servo(c)};
    if (c.consolidation.lateral == LateralMode::servo)
      for (const bool left : {true, false}) control_.groups.push_back(side_servo(c, left));
  }
  std::string name() const override { return "consolidate"; }
  nlohmann::json cache_inputs() const override {
    // The keys tagged consolidation (case_schema.cpp: normal_stress, consolidation, servo, the
    // contact parameters but the ball-ball rolling coefficient), and the rolling coefficient of
    // the stage in its place: cases that differ only in the case's mu_r share the entry.
    nlohmann::json k = case_keys_json(c_, key_tag::consolidation, false);
    k["contact"]["ball_ball"]["rolling_friction"] = consolidation_rolling(c_);
    k["rolling_friction"] = consolidation_rolling(c_);
    return k;
  }
  void begin(CaseRun& run) override {
    // Time, steps and energies count from the start of consolidation.
    run.sim->accumulators() = Simulation::Accumulators{};
    run.sim->set_clock(0.0, 0);
    run.sim->set_time_step(c_.timestep_safety * run.sim->critical_time_step());
  }
  void enter(CaseRun& run) override {
    ContactModel m = with_rolling(c_, consolidation_rolling(c_));
    m.ball_ball.friction = consolidation_friction(c_);
    run.sim->set_contact_model(m);
    run.sim->clear_controllers();
    control_.enter(run.sim->walls());
    run.sim->add_controller(control_);
    solid_ = solid_area(*run.sim);
  }
  bool advance(CaseRun& run) override {
    const ConsolidationParams& k = c_.consolidation;
    Simulation& sim = *run.sim;
    sim.run(k.check_interval);
    steps_ += k.check_interval;
    const std::vector<Wall>& w = sim.walls();
    errors_.clear();
    for (const GroupControl& g : control_.groups) errors_.push_back(g.stress_error(w));
    ratio_ = sim.unbalanced_force_ratio();
    bool ok = ratio_ < k.equilibrium_ratio;
    for (double e : errors_) ok = ok && std::fabs(e) < k.stress_tolerance;
    passed_ = ok ? passed_ + 1 : 0;
    if (std::FILE* f = run.stream("consolidation.csv", csv_header(consolidation_columns())))
      write_csv_row(
          f, consolidation_columns(),
          ConsolidationRow{steps_, sim.time(), w[kTopPlaten].force.y, box_length(w),
                           side_stress(w, true), side_stress(w, false), platen_height(sim),
                           box_porosity(sim, solid_), coordination(sim).z, ratio_});
    converged_ = steps_ >= k.min_steps && passed_ >= k.consecutive_checks;
    return converged_ || steps_ >= k.max_steps;
  }
  double fraction(const CaseRun&) const override {
    return static_cast<double>(steps_) / static_cast<double>(c_.consolidation.max_steps);
  }
  std::string detail(const CaseRun&) const override {
    std::string e;
    for (double x : errors_) e += fmt::format("{}{:.4f}", e.empty() ? "" : "/", x);
    return fmt::format("stress error {}, unbalanced {:.2e}", e, ratio_);
  }
  void end(CaseRun& run) override {
    const ConsolidationParams& k = c_.consolidation;
    const Simulation& sim = *run.sim;
    const std::vector<Wall>& w = sim.walls();
    const Coordination z = coordination(sim);
    const double sv = w[kTopPlaten].force.y / box_length(w);
    const bool servo = k.lateral == LateralMode::servo;
    run.records["consolidate"] = {
        {"steps", steps_},
        {"converged", converged_},
        {"stress_error", errors_.empty() ? 0.0 : errors_[0]},
        {"lateral_stress_error",
         servo ? nlohmann::json{errors_[1], errors_[2]} : nlohmann::json(nullptr)},
        {"unbalanced_ratio", ratio_},
        {"lateral", servo ? "servo" : "fixed"},
        {"lateral_stress_target_kPa",
         servo ? nlohmann::json(1e-3 * lateral_stress_target(c_)) : nlohmann::json(nullptr)},
        {"rolling_friction", consolidation_rolling(c_)},
        {"criterion",
         fmt::format("{} stress error{} < {} and unbalanced ratio < {} for {} checks {} steps "
                     "apart, after at least {} steps (else {} steps)",
                     servo ? "every" : "the platen's", servo ? "s" : "", k.stress_tolerance,
                     k.equilibrium_ratio, k.consecutive_checks, k.check_interval, k.min_steps,
                     k.max_steps)},
        {"end_condition", outcome()},
        {"porosity", box_porosity(sim, solid_)},
        {"height_mm", 1e3 * platen_height(sim)},
        {"box_length_mm", 1e3 * box_length(w)},
        {"normal_stress_kPa", 1e-3 * sv},
        {"lateral_stress_kPa", 1e-3 * lateral_stress(w)},
        {"lateral_stress_ratio", lateral_stress(w) / sv},
        {"coordination", z.z},
        {"coordination_mech", z.z_mech},
        {"timestep_summed_stiffness_s", summed_stiffness_timestep(sim, c_.engine.contact)}};
    if (k.friction >= 0.0) run.records["consolidate"]["friction"] = k.friction;
    run.records["consolidated"] = write_field_measurements(run, c_, "consolidated");
    // The attributes of every snapshot of a case (those of the shear's first row: u = 0).
    snapshot(run, "consolidated",
             {{"shear_disp_m", 0.0},
              {"shear_stress_Pa", -upper_box_force_x(w) / box_length(w)},
              {"normal_stress_Pa", sv},
              {"vertical_disp_m", 0.0}});
  }
  nlohmann::json save() const override {
    return {{"steps", steps_},
            {"passed", passed_},
            {"errors", errors_},
            {"ratio", ratio_},
            {"converged", converged_}};
  }
  void restore(const nlohmann::json& j) override {
    steps_ = j.at("steps").get<std::int64_t>();
    passed_ = j.at("passed").get<std::int64_t>();
    errors_ = j.at("errors").get<std::vector<double>>();
    ratio_ = j.at("ratio").get<double>();
    converged_ = j.at("converged").get<bool>();
  }
  void check(const CaseRun& run) const override { check_state(*run.sim, c_, "consolidate"); }

 private:
  /// What happened: converged (after how many steps, with which errors), or stopped at max_steps.
  std::string outcome() const {
    const ConsolidationParams& k = c_.consolidation;
    std::string e;
    for (double x : errors_) e += fmt::format("{}{:.2g}", e.empty() ? "" : "/", std::fabs(x));
    const std::string what = errors_.size() > 1 ? "stress errors" : "stress error";
    if (converged_)
      return fmt::format(
          "converged after {} steps: {} {} < {} and unbalanced ratio {:.2g} < {} in {} checks in "
          "a row",
          steps_, what, e, k.stress_tolerance, ratio_, k.equilibrium_ratio, k.consecutive_checks);
    return fmt::format(
        "not converged: stopped at max_steps ({} steps) with {} {} (tolerance {}) and "
        "unbalanced ratio {:.2g} (tolerance {})",
        steps_, what, e, k.stress_tolerance, ratio_, k.equilibrium_ratio);
  }

  const CaseConfig& c_;
  BoxControl control_;
  double solid_ = 0;
  std::int64_t steps_ = 0, passed_ = 0;
  std::vector<double> errors_;
  double ratio_ = 1.0;
  bool converged_ = false;
};

// --- shear -----------------------------------------------------------------------------------

/// Strips of the shear's velocity profile over the specimen's height (0.25 mm in the paper's box).
constexpr int kVelocityStrips = 80;
/// The mean-flow damping reference (shear.damping_reference "mean_flow", docs/physics.md): the
/// velocity profile is sampled every kReferenceInterval of shear displacement [m], and the
/// reference is the area-weighted mean over the last kReferenceWindow samples.
constexpr double kReferenceInterval = 1e-5;
constexpr std::size_t kReferenceWindow = 20;

/// cycles.csv of a cyclic shear (docs/cyclic.md): a row per cycle.
constexpr const char* kCyclesHeader =
    "cycle,shear_stress_max_kPa,shear_stress_min_kPa,shear_stress_end_kPa,vertical_disp_end_mm,"
    "normal_stress_end_kPa,stored_energy_change_J_per_m,dissipated_J_per_m,work_J_per_m,"
    "energy_balance_error,shear_disp_max_mm,shear_disp_min_mm\n";

/// The name of shear stage `index` of `count`: "shear" for the last (the stage whose results
/// summary.json reports as the test's), "shear_1", "shear_2", ... before it.
std::string shear_stage_name(int index, int count) {
  return index + 1 == count ? "shear" : fmt::format("shear_{}", index + 1);
}

class ShearStage final : public Stage {
 public:
  /// Stage `index` of `count` shear stages from its case (shear_stage_case); `listed`: one of
  /// shear.protocol's (else the case's one shear stage). A stage after the first measures the
  /// platen's rise from the first's start and judges its own displacement from where it starts.
  explicit ShearStage(const CaseConfig& c, int index = 0, int count = 1, bool listed = false)
      : c_(c), index_(index), count_(count), listed_(listed) {
    // Constant volume: the platen keeps its height (it moves with the upper box along x).
    const GroupControl platen = c.shear_platen == PlatenControl::fixed
                                    ? GroupControl::fixed({kTopPlaten}, 1)
                                    : platen_servo(c);
    control_.groups = {GroupControl::moving(upper_box_walls(), 0, c.shear_speed), platen};
  }
  std::string name() const override { return shear_stage_name(index_, count_); }
  void begin(CaseRun& run) override {
    y0_ = platen_height(*run.sim);
    length_ = box_length(run.sim->walls());
    if (count_ > 1 && index_ == 0) run.records["shear_start"] = {{"platen_height_m", y0_}};
    reconsolidating_ = c_.shear_reconsolidate;
    if (index_ > 0) {
      y0_ = run.records.at("shear_start").at("platen_height_m").get<double>();
      u_begin_ = upper_box_offset(run.sim->walls());
      for (int k = 0; k < index_; ++k)
        cycle_offset_ += run.records.at(shear_stage_name(k, count_)).at("cycles").get<int>();
    }
    const double dt = run.sim->time_step(), v = c_.shear_speed;
    total_ = static_cast<std::int64_t>(std::ceil(c_.shear_displacement / (v * dt) - 1e-9));
    if (!c_.reload_stresses.empty()) {
      // Multi-stage: a segment of shear_displacement at each normal stress.
      segment_ = total_;
      total_ *= static_cast<std::int64_t>(c_.reload_stresses.size() + 1);
    }
    if (c_.cyclic.amplitude > 0.0) {
      // A cycle is four legs of `quarter_` steps: to +A, back to the start, to -A, back.
      quarter_ = std::max<std::int64_t>(1, std::llround(c_.cyclic.amplitude / (v * dt)));
      total_ = 4 * quarter_ * c_.cyclic.cycles;
    }
    if (c_.cyclic.stress_amplitude > 0.0) {
      // Stress-controlled: the turns follow tau; a cycle travels at most 4 caps (the bound).
      stress_cyclic_ = true;
      total_ = 4 * c_.cyclic.cycles * std::max<std::int64_t>(1, total_);
    }
    every_ = std::max<std::int64_t>(1, std::llround(c_.output.interval / (v * dt)));
    if (c_.shear_damping_reference == DampingReference::mean_flow)
      ref_every_ = std::max<std::int64_t>(1, std::llround(kReferenceInterval / (v * dt)));
  }
  void enter(CaseRun& run) override {
    run.sim->set_contact_model(c_.engine.contact);  // the case's mu_r on every contact
    run.sim->set_local_damping(shear_local_damping(c_));
    if (index_ > 0) run.sim->clear_damping_reference();  // an earlier stage's (apply_reference)
    solid_ = solid_area(*run.sim);
    steer(run);
    apply_reference(run);
  }
  bool advance(CaseRun& run) override {
    if (reconsolidating_) return reconsolidate(run), false;
    if (rows_ == 0) {
      record(run);  // the consolidated state, before the first shear step
      if (quarter_ > 0 || stress_cyclic_) start_cycle(run);
      if (segment_ > 0) start_segment(run);
    }
    if (holding_) return hold(run), false;
    // To the next row at once (run() keeps its threads between steps); with the mean-flow
    // reference, in pieces that end at its samples; a cyclic shear stops at each turn too.
    std::int64_t next = std::min(total_, row_trigger().next_after(step_));
    if (quarter_ > 0) next = std::min(next, (step_ / quarter_ + 1) * quarter_);
    if (segment_ > 0) next = std::min(next, segment_end());
    if (ref_every_ > 0) {
      const StepTrigger reference{ref_every_};
      while (step_ < next) {
        const std::int64_t to = std::min(next, reference.next_after(step_));
        run.sim->run(to - step_);
        step_ = to;
        if (reference.fires(step_)) sample_reference(run);
      }
    } else {
      run.sim->run(next - step_);
      step_ = next;
    }
    if (quarter_ == 0 || row_trigger().fires(step_) || step_ >= total_) record(run);
    if (quarter_ > 0 && step_ % quarter_ == 0) turn(run);
    if (segment_ > 0 && (step_ == segment_end() || peak_behind())) end_segment(run);
    if (stress_cyclic_) stress_turn(run);
    return done();
  }
  double fraction(const CaseRun& run) const override {
    return (index_ + own_fraction(run)) / count_;
  }
  double own_fraction(const CaseRun&) const {
    if (stress_cyclic_)
      return capped_ ? 1.0
                     : std::min(1.0, (static_cast<double>(cycles_.size()) + phase_ / 3.0) /
                                         static_cast<double>(c_.cyclic.cycles));
    return total_ > 0 ? static_cast<double>(step_) / static_cast<double>(total_) : 1.0;
  }
  std::string detail(const CaseRun&) const override {
    if (reconsolidating_)
      return fmt::format("at rest, reconsolidating to {:.0f} kPa ({} steps)", 1e-3 * target(),
                         hold_steps_);
    if (segment_ > 0)
      return fmt::format("stage {}/{} at {:.0f} kPa{}, u = {:.3f} mm, tau = {:.1f} kPa", stage_ + 1,
                         c_.reload_stresses.size() + 1, 1e-3 * target(),
                         holding_ ? " (reloading)" : "", 1e3 * u_, 1e-3 * tau_);
    if (quarter_ > 0 || stress_cyclic_)
      return fmt::format(
          "cycle {}/{}, u = {:+.3f} mm, tau = {:.1f} kPa",
          std::min<std::int64_t>(static_cast<std::int64_t>(cycles_.size()) + 1, c_.cyclic.cycles),
          c_.cyclic.cycles, 1e3 * u_, 1e-3 * tau_);
    return fmt::format("u = {:.3f}/{:.2f} mm, tau = {:.1f} kPa", 1e3 * travel(),
                       1e3 * c_.shear_displacement, 1e-3 * tau_);
  }
  void end(CaseRun& run) override {
    run.records[name()] = {
        {"steps", step_}, {"criterion", criterion_text()}, {"end_condition", end_text()}};
    if (c_.shear_reconsolidate) {
      run.records[name()]["reconsolidation_steps"] = recons_steps_;
      run.records[name()]["reconsolidation_converged"] = recons_converged_;
    }
    if (listed_) {
      run.records[name()]["cycles"] = cycles_.size();
      run.records[name()]["frames"] = frames(run);
      run.records[name()]["results"] = stage_results(run);
    }
    if (index_ + 1 < count_) return;  // the final state's outputs: the last stage's
    run.records["final"] = write_field_measurements(run, c_, "final");
    if (std::FILE* f = run.stream("velocity_profile.csv", "y_mm,vx_over_shear_speed\n")) {
      const std::vector<double> prof = velocity_profile_ratio();
      for (int k = 0; k < kVelocityStrips; ++k)
        fmt::print(f, "{:.5f},{:.6f}\n", 1e3 * strip_height() * (k + 0.5), prof[k]);
    }
    snapshot(run, "final", snapshot_attrs(run));
  }
  nlohmann::json save() const override {
    nlohmann::json j = nlohmann::json::object();
    state_fields(*this, [&](const char* name, const char*, const auto& v, bool) { j[name] = v; });
    return j;
  }
  void restore(const nlohmann::json& j) override {
    state_fields(*this, [&](const char* name, const char* old, auto& v, bool required) {
      restore_field(j, name, old, v, required);
    });
  }
  /// The saved state, one list for save and restore: each field's name in the checkpoint (SI),
  /// the name builds before 2026-12-24 saved it under (their checkpoints still resume), and
  /// whether a checkpoint must hold it (the others came later: an older checkpoint lacks them,
  /// and they count from the resume).
  template <class Self, class F>
  static void state_fields(Self& s, F&& f) {
    f("platen_height_at_start", "y0", s.y0_, true);
    f("loaded_length", "length", s.length_, true);
    f("total_steps", "total", s.total_, true);
    f("steps_per_row", "every", s.every_, true);
    f("step", nullptr, s.step_, true);
    f("rows", nullptr, s.rows_, true);
    f("peak_shear_stress", "peak", s.peak_, true);
    f("shear_disp_at_peak", "peak_u", s.peak_u_, true);
    f("lowest_vertical_disp", "min_dy", s.min_dy_, true);
    f("servo_error_sum", "err_sum", s.err_sum_, true);
    f("residual_shear_stress_sum", "res_sum", s.res_sum_, true);
    f("residual_rows", "res_n", s.res_n_, true);
    f("shear_disp", "u", s.u_, true);
    f("shear_stress", "tau", s.tau_, true);
    f("energies_at_first_row", "e0", s.e0_, true);
    f("energies_at_last_row", "e1", s.e1_, true);
    f("box_stress_difference_sum", "diff_sum", s.diff_sum_, false);
    f("peak_lower_box_stress", "peak_lower", s.peak_lower_, false);
    f("profile_area_vx", nullptr, s.prof_avx_, false);
    f("profile_area", nullptr, s.prof_a_, false);
    f("steps_per_reference_sample", "ref_every", s.ref_every_, false);
    f("reference_samples", "ref_samples", s.ref_samples_, false);
    f("normal_stress_first", nullptr, s.sn0_, false);
    f("normal_stress_last", nullptr, s.sn_, false);
    f("normal_stress_at_peak", nullptr, s.peak_sn_, false);
    f("stress_ratio_peak", nullptr, s.ratio_peak_, false);
    f("steady_window_rows", nullptr, s.window_rows_, false);
    f("steady_reached", nullptr, s.steady_, false);
    f("steady_disp", nullptr, s.steady_u_, false);
    f("steady_ratio_change", nullptr, s.ratio_change_, false);
    f("steady_volume_change", nullptr, s.volume_change_, false);
    f("steps_per_leg", nullptr, s.quarter_, false);
    f("cycle_start_energies", nullptr, s.cycle_e0_, false);
    f("cycle_shear_stress_max", nullptr, s.cycle_tau_max_, false);
    f("cycle_shear_stress_min", nullptr, s.cycle_tau_min_, false);
    f("cycles", nullptr, s.cycles_, false);
    f("steps_per_stage", nullptr, s.segment_, false);
    f("stress_cyclic", nullptr, s.stress_cyclic_, false);
    f("cycle_direction", nullptr, s.sdir_, false);
    f("cycle_phase", nullptr, s.phase_, false);
    f("cycle_capped", nullptr, s.capped_, false);
    f("cycle_shear_disp_max", nullptr, s.cycle_u_max_, false);
    f("cycle_shear_disp_min", nullptr, s.cycle_u_min_, false);
    f("stage", nullptr, s.stage_, false);
    f("reloading", nullptr, s.holding_, false);
    f("reload_steps", nullptr, s.hold_steps_, false);
    f("reload_checks_passed", nullptr, s.hold_passed_, false);
    f("stage_start", nullptr, s.segment_start_, false);
    f("stage_rows", nullptr, s.segments_, false);
    f("stage_first_step", nullptr, s.seg_begin_, false);
    f("stage_start_disp", nullptr, s.seg_u0_, false);
    f("shear_disp_at_start", nullptr, s.u_begin_, false);
    f("cycle_number_offset", nullptr, s.cycle_offset_, false);
    f("vertical_disp_first", nullptr, s.dy0_, false);
    f("reconsolidating", nullptr, s.reconsolidating_, false);
    f("reconsolidation_steps", nullptr, s.recons_steps_, false);
    f("reconsolidation_converged", nullptr, s.recons_converged_, false);
  }
  void check(const CaseRun& run) const override { check_state(*run.sim, c_, "shear"); }

  // For the summary.
  const CaseConfig& config() const { return c_; }
  /// The upper box's offset where this stage began [m] (0 for the first).
  double u_begin() const { return u_begin_; }
  /// The shear displacement from the stage's start [m]: what its displacement, residual, steady
  /// window and stress-cyclic cap count (u itself for the first stage).
  double travel() const { return u_ - u_begin_; }
  double y0() const { return y0_; }
  double length() const { return length_; }
  double peak() const { return peak_; }
  double peak_u() const { return peak_u_; }
  /// The normal stress on the platen at the first row, the last row and the peak of tau [Pa],
  /// and the largest tau / sigma_n over the rows after the first [-].
  double normal_stress_first() const { return sn0_; }
  double normal_stress_last() const { return sn_; }
  double normal_stress_at_peak() const { return peak_sn_; }
  double stress_ratio_peak() const { return ratio_peak_; }
  double min_dy() const { return min_dy_; }
  double tau() const { return tau_; }
  double u() const { return u_; }
  /// The residual shear stress [Pa]: the mean tau over the rows with u >= 0.9 x the shear
  /// displacement; of a shear to the critical state, over the rows of the last window.
  double residual() const {
    if (c_.shear_end == ShearEnd::critical_state) return window_mean(3);
    return res_n_ ? res_sum_ / static_cast<double>(res_n_) : tau_;
  }
  /// Of a shear to the critical state: whether the steady state held (the stage ended on it),
  /// the shear displacement where it did [m], the mean tau / sigma_n over the last window [-],
  /// and the last window's changes of the stress ratio and of the volume (SteadyStateParams;
  /// -1: none, before a whole window).
  bool steady() const { return steady_; }
  double steady_disp() const { return steady_u_; }
  double window_stress_ratio() const { return window_mean(1); }
  double window_ratio_change() const { return ratio_change_; }
  double window_volume_change() const { return volume_change_; }
  /// Of a cyclic shear: a row per finished cycle (cycles.csv's values, SI).
  const std::vector<std::array<double, 12>>& cycles() const { return cycles_; }
  /// A stress-controlled cyclic shear that reached the cap on |u| before its cycles.
  bool capped() const { return capped_; }
  /// Of a multi-stage test: a row per stage (its normal stress target, the peak tau and its u,
  /// tau at its end, the platen's rise over it, the reload's steps before it and whether the
  /// reload converged (1) or ran to consolidation.max_steps (0); SI).
  const std::vector<std::array<double, 7>>& stages() const { return segments_; }
  /// Each stage's u at its start [m] (empty after a resume from a checkpoint of an older build).
  const std::vector<double>& stage_starts() const { return seg_u0_; }
  double mean_servo_error() const {
    return rows_ > 1 ? err_sum_ / static_cast<double>(rows_ - 1) : 0.0;
  }
  /// Mean over the rows of the shear of tau (the push on the upper box) minus the lower box's
  /// reaction [Pa]: the horizontal force on the disks that no box takes (damping, inertia) / L.
  double mean_box_difference() const {
    return rows_ > 1 ? diff_sum_ / static_cast<double>(rows_ - 1) : 0.0;
  }
  double peak_lower() const { return peak_lower_; }
  /// The area-weighted mean v_x of each strip over the rows, divided by the shear speed [-].
  std::vector<double> velocity_profile_ratio() const {
    std::vector<double> f(kVelocityStrips);
    for (int k = 0; k < kVelocityStrips; ++k)
      f[k] = prof_a_[k] > 0.0 ? prof_avx_[k] / (prof_a_[k] * c_.shear_speed)
                              : std::numeric_limits<double>::quiet_NaN();
    return f;
  }
  /// Height of a strip of the velocity profile [m].
  double strip_height() const { return y0_ / kVelocityStrips; }
  /// The shear band of the mean velocity profile (shear_band).
  ShearBand band() const { return shear_band(velocity_profile_ratio(), strip_height()); }
  /// Energy balance over the shear stage: (work - stored - dissipated) / dissipated, each as the
  /// change from the first row to the last [-].
  double energy_balance_error() const {
    const double stored = e1_[0] - e0_[0], lost = e1_[1] - e0_[1], work = e1_[2] - e0_[2];
    return lost != 0.0 ? (work - stored - lost) / lost : 0.0;
  }

 private:
  void record(CaseRun& run) {
    const Simulation& sim = *run.sim;
    const std::vector<Wall>& w = sim.walls();
    const double L = length_;
    u_ = upper_box_offset(w);
    tau_ = -upper_box_force_x(w) / L;
    const double tau_lower = lower_box_force_x(w) / L;
    const double sn = w[kTopPlaten].force.y / L;
    const double dy = platen_height(sim) - y0_;
    const Coordination z = coordination(sim);
    const EnergyBudget e = sim.energy();
    const double serr = sn / target() - 1.0;
    const bool first = rows_ == 0;
    // A later stage's first row is the state the stage before it ended at (its last row).
    // (After a rest, reconsolidate, it is a new state and has its row.)
    std::FILE* f = first && index_ > 0 && recons_steps_ < 0
                       ? nullptr
                       : run.stream("timeseries.csv", csv_header(timeseries_columns()));
    if (f != nullptr)
      write_csv_row(f, timeseries_columns(),
                    TimeseriesRow{u_, tau_, tau_lower, sn, lateral_stress(w), dy, L, z.z, z.z_mech,
                                  box_porosity(sim, solid_), e, sim.unbalanced_force_ratio(), serr,
                                  sim.time(), sim.step_count()});
    if (first) sn0_ = sn;
    if (first) dy0_ = dy;
    sn_ = sn;
    if (!first && sn > 0.0) ratio_peak_ = std::max(ratio_peak_, tau_ / sn);
    if (first) e0_ = {e.kinetic + e.strain, e.friction + e.rolling + e.damping(), e.work()};
    e1_ = {e.kinetic + e.strain, e.friction + e.rolling + e.damping(), e.work()};
    ++rows_;
    if (!first) {
      err_sum_ += serr;
      diff_sum_ += tau_ - tau_lower;
      peak_lower_ = std::max(peak_lower_, tau_lower);
      // The velocity profile over the height of the box at the start of shear (a platen risen by
      // dilation puts the top disks in the last strip), summed over the rows.
      const double y_bottom = w[kBottom].a.y;
      const VelocityProfile vp = velocity_profile(sim, y_bottom, y_bottom + y0_, kVelocityStrips);
      // A cyclic shear's rows count in the direction of the leg that ended at them.
      const double sign = quarter_ > 0 || stress_cyclic_ ? direction(step_ - 1) : 1.0;
      for (int k = 0; k < kVelocityStrips; ++k) {
        prof_avx_[k] += sign * vp.area_vx[k];
        prof_a_[k] += vp.area[k];
      }
    }
    min_dy_ = std::min(min_dy_, dy);
    if ((quarter_ > 0 || stress_cyclic_) && !first) {
      cycle_tau_max_ = std::max(cycle_tau_max_, tau_);
      cycle_tau_min_ = std::min(cycle_tau_min_, tau_);
      cycle_u_max_ = std::max(cycle_u_max_, u_);
      cycle_u_min_ = std::min(cycle_u_min_, u_);
    }
    if (segment_ > 0 && !first && !holding_ && tau_ > segment_start_[1]) {
      segment_start_[1] = tau_;  // the stage's peak so far, and its u
      segment_start_[2] = u_;
    }
    if (!first && c_.shear_end == ShearEnd::critical_state) judge_steady_state(sn, dy);
    if (travel() >= 0.9 * c_.shear_displacement) {
      res_sum_ += tau_;
      ++res_n_;
    }
    if (!first && tau_ > peak_) {
      peak_ = tau_;
      peak_u_ = u_;
      peak_sn_ = sn;
      snapshot(run, index_ + 1 < count_ ? name() + "_peak" : "peak", snapshot_attrs(run));
    }
    // The series of snapshots every output.snapshot_interval of shear displacement (a multiple
    // of the rows' spacing), from the first row, and at the last row.
    if (run.has_outputs() && c_.output.snapshot_interval > 0) {
      const StepTrigger frames = frame_trigger(run);
      if (frames.fires(step_) || done()) {
        fs::create_directories(run.dir() / "snapshots");
        snapshot(run, fmt::format("snapshots/{}_{:04d}", name(), frames.index_at(step_)),
                 snapshot_attrs(run));
        write_series(run);
      }
    }
  }

  /// A cyclic shear's direction of the step that starts at `step`: +1 on the legs to +A and from
  /// -A back to the start, -1 on the two legs between.
  double direction(std::int64_t step) const {
    if (stress_cyclic_) return sdir_;  // the leg's, turned by stress_turn
    if (quarter_ == 0) return 1.0;
    const std::int64_t phase = step % (4 * quarter_);
    return phase < quarter_ || phase >= 3 * quarter_ ? 1.0 : -1.0;
  }
  /// Sets the walls' control for the step that starts now (on entering, and at each turn of a
  /// cyclic shear): the upper box at the shear speed in the direction of the leg.
  void steer(CaseRun& run) {
    control_.groups[0].velocity =
        holding_ || reconsolidating_ ? 0.0 : direction(step_) * c_.shear_speed;
    if (c_.shear_platen == PlatenControl::servo) control_.groups[1].target_stress = target();
    run.sim->clear_controllers();
    control_.enter(run.sim->walls());
    run.sim->add_controller(control_);
  }
  /// A cyclic shear at the end of a leg: a finished cycle gets its row (cycles.csv), and the
  /// upper box turns at +-A.
  void turn(CaseRun& run) {
    if (step_ % (4 * quarter_) == 0) {
      end_cycle(run);
      if (step_ < total_) start_cycle(run);
    }
    if (step_ < total_) steer(run);
  }
  void start_cycle(const CaseRun& run) {
    const EnergyBudget e = run.sim->energy();
    cycle_e0_ = {e.kinetic + e.strain, e.friction + e.rolling + e.damping(), e.work()};
    cycle_tau_max_ = cycle_tau_min_ = tau_;
    cycle_u_max_ = cycle_u_min_ = u_;
  }
  /// A stress-controlled cyclic shear after each row: the box turns down where tau reaches
  /// +amplitude (phase 0), up where it reaches -amplitude (phase 1), and the cycle ends where tau
  /// is back at 0 or above on the way up (phase 2), the next one going on up; |u| at the cap
  /// (shear_displacement) ends the shear.
  void stress_turn(CaseRun& run) {
    const double a = c_.cyclic.stress_amplitude;
    if (std::fabs(travel()) >= c_.shear_displacement) {
      capped_ = true;
      return;
    }
    if (phase_ == 0 && tau_ >= a) {
      phase_ = 1;
      sdir_ = -1.0;
      steer(run);
    } else if (phase_ == 1 && tau_ <= -a) {
      phase_ = 2;
      sdir_ = 1.0;
      steer(run);
    } else if (phase_ == 2 && tau_ >= 0.0) {
      end_cycle(run);
      phase_ = 0;
      if (!done()) start_cycle(run);
    }
  }
  /// The cycle's row: its number, the largest and smallest tau over its rows, tau, dy and
  /// sigma_n at its end, and the change of stored energy, the dissipation and the work over it,
  /// and the balance's error (work - stored - dissipated) / dissipated.
  void end_cycle(CaseRun& run) {
    const std::vector<Wall>& w = run.sim->walls();
    const double tau = -upper_box_force_x(w) / length_, sn = w[kTopPlaten].force.y / length_;
    const EnergyBudget e = run.sim->energy();
    const double stored = e.kinetic + e.strain - cycle_e0_[0];
    const double lost = e.friction + e.rolling + e.damping() - cycle_e0_[1];
    const double work = e.work() - cycle_e0_[2];
    const double u = upper_box_offset(w);
    cycles_.push_back({static_cast<double>(cycle_offset_ + static_cast<int>(cycles_.size()) + 1),
                       std::max(cycle_tau_max_, tau), std::min(cycle_tau_min_, tau), tau,
                       platen_height(*run.sim) - y0_, sn, stored, lost, work,
                       lost != 0.0 ? (work - stored - lost) / lost : 0.0, std::max(cycle_u_max_, u),
                       std::min(cycle_u_min_, u)});
    if (std::FILE* f = run.stream("cycles.csv", kCyclesHeader)) {
      const auto& r = cycles_.back();
      fmt::print(f,
                 "{:.0f},{:.5f},{:.5f},{:.5f},{:.6f},{:.5f},{:.8e},{:.8e},{:.8e},{:.6e},{:.6f},"
                 "{:.6f}\n",
                 r[0], 1e-3 * r[1], 1e-3 * r[2], 1e-3 * r[3], 1e3 * r[4], 1e-3 * r[5], r[6], r[7],
                 r[8], r[9], 1e3 * r[10], 1e3 * r[11]);
    }
  }

  /// The normal stress the platen's servo holds now [Pa]: normal_stress, then each of a
  /// multi-stage test's reload_stresses in turn.
  double target() const {
    return stage_ == 0 ? c_.normal_stress
                       : c_.reload_stresses.at(static_cast<std::size_t>(stage_ - 1));
  }
  /// A multi-stage test at the start of a stage's shear: its platen height, peak and u so far.
  void start_segment(const CaseRun& run) {
    segment_start_ = {platen_height(*run.sim) - y0_, -1e300, u_, 0.0, 1.0};
    seg_begin_ = step_;
    seg_u0_.push_back(u_);
  }
  /// The step a stage's shear began at (a checkpoint of a build before stage_end_after_peak:
  /// every stage of shear_displacement), and the latest it ends at.
  std::int64_t segment_begin() const { return seg_begin_ >= 0 ? seg_begin_ : stage_ * segment_; }
  std::int64_t segment_end() const { return segment_begin() + segment_; }
  /// shear.stage_end_after_peak: the stage's peak lies that far behind the present row.
  bool peak_behind() const {
    return c_.stage_end_after_peak > 0.0 && segment_start_[1] > -1e299 &&
           u_ - segment_start_[2] >= c_.stage_end_after_peak;
  }
  /// A multi-stage test at the end of a stage's shear: its row, and (before the last) the reload
  /// to the next normal stress with the box at rest.
  void end_segment(CaseRun& run) {
    const double dy = platen_height(*run.sim) - y0_;
    segments_.push_back({target(), segment_start_[1], segment_start_[2], tau_,
                         dy - segment_start_[0], segment_start_[3], segment_start_[4]});
    // Ended after its peak before its cap: the later stages start (and the test ends) earlier.
    total_ -= segment_end() - step_;
    if (step_ >= total_) return;
    ++stage_;
    holding_ = true;
    hold_steps_ = 0;
    hold_passed_ = 0;
    steer(run);
  }
  /// One check of a reload (the consolidation's criterion, consolidation.*): the platen's stress
  /// within stress_tolerance of the new target and the unbalanced-force ratio below
  /// equilibrium_ratio for consecutive_checks checks, at least min_steps; at most max_steps (the
  /// stage row records whether it converged). Then a row of the reloaded state, and the shear
  /// goes on.
  void hold(CaseRun& run) {
    bool converged = false;
    if (!hold_check(run, converged)) return;
    holding_ = false;
    record(run);  // the reloaded state, at the same u
    start_segment(run);
    segment_start_[3] = static_cast<double>(hold_steps_);
    segment_start_[4] = converged ? 1.0 : 0.0;
    steer(run);
  }

  /// One check of a rest at the servo's target (hold, reconsolidate): true when the rest ends,
  /// with `converged` whether the criterion held (else max_steps ended it).
  bool hold_check(CaseRun& run, bool& converged) {
    const ConsolidationParams& k = c_.consolidation;
    run.sim->run(k.check_interval);
    hold_steps_ += k.check_interval;
    const double err = run.sim->walls()[kTopPlaten].force.y / length_ / target() - 1.0;
    const bool ok = std::fabs(err) < k.stress_tolerance &&
                    run.sim->unbalanced_force_ratio() < k.equilibrium_ratio;
    hold_passed_ = ok ? hold_passed_ + 1 : 0;
    converged = hold_steps_ >= k.min_steps && hold_passed_ >= k.consecutive_checks;
    return converged || hold_steps_ >= k.max_steps;
  }
  /// shear.reconsolidate: the box at rest until the platen holds normal_stress (hold_check),
  /// before the stage's first row; then the stage starts from the reconsolidated state.
  void reconsolidate(CaseRun& run) {
    bool converged = false;
    if (!hold_check(run, converged)) return;
    reconsolidating_ = false;
    recons_steps_ = hold_steps_;
    recons_converged_ = converged;
    hold_steps_ = 0;
    hold_passed_ = 0;
    steer(run);
  }

  /// The stage record's criterion: what ends the shear of this test type.
  std::string criterion_text() const {
    const double v = c_.shear_speed;
    if (segment_ > 0 && c_.stage_end_after_peak > 0.0)
      return fmt::format(
          "{} stages at {} m/s, each ending once its peak lies {} m behind (at most {} m), "
          "reloaded between them to {} Pa",
          c_.reload_stresses.size() + 1, v, c_.stage_end_after_peak, c_.shear_displacement,
          fmt::join(c_.reload_stresses, ", "));
    if (segment_ > 0)
      return fmt::format("{} stages of {} m at {} m/s, reloaded between them to {} Pa",
                         c_.reload_stresses.size() + 1, c_.shear_displacement, v,
                         fmt::join(c_.reload_stresses, ", "));
    if (stress_cyclic_)
      return fmt::format("{} cycles of tau +-{} Pa at {} m/s, |u| at most {} m", c_.cyclic.cycles,
                         c_.cyclic.stress_amplitude, v, c_.shear_displacement);
    if (quarter_ > 0)
      return fmt::format("{} cycles of +-{} m at {} m/s", c_.cyclic.cycles, c_.cyclic.amplitude, v);
    if (c_.shear_end == ShearEnd::critical_state)
      return fmt::format(
          "the steady state over {} m of shear displacement (stress ratio change <= {}, volume "
          "change <= {}), at most {} m at {} m/s",
          c_.steady.window, c_.steady.ratio_change, c_.steady.volume_change, c_.shear_displacement,
          v);
    return fmt::format("shear displacement {} m at {} m/s", c_.shear_displacement, v);
  }
  /// The stage record's end condition: how the shear ended.
  std::string end_text() const {
    const double v = c_.shear_speed;
    if (stress_cyclic_)
      return fmt::format("{} cycles of tau +-{:g} kPa in {} steps at {} m/s{}", cycles_.size(),
                         1e-3 * c_.cyclic.stress_amplitude, step_, v,
                         capped_ ? fmt::format(", stopped in cycle {} at |u| = {:g} mm (the cap)",
                                               cycles_.size() + 1, 1e3 * c_.shear_displacement)
                                 : "");
    if (quarter_ > 0)
      return fmt::format("{} cycles of +-{:.4f} mm ({} steps a leg) in {} steps at {} m/s",
                         cycles_.size(), 1e3 * c_.cyclic.amplitude, quarter_, step_, v);
    const char* how = c_.shear_end != ShearEnd::critical_state ? "sheared to"
                      : steady_                                ? "the steady state held at"
                                                               : "no steady state by the cap:";
    return fmt::format("{} u = {:.4f} mm in {} steps at {} m/s", how, 1e3 * u_, step_, v);
  }

  /// The stage's end: the shear displacement (the cap of a shear to the critical state) or the
  /// steady state.
  bool done() const {
    return step_ >= total_ || steady_ || capped_ ||
           (stress_cyclic_ && static_cast<int>(cycles_.size()) >= c_.cyclic.cycles);
  }

  /// A shear to the critical state: the row joins the window (the rows of the last
  /// steady.window of u) and, from u = 2 windows on, the lines through it say whether the steady
  /// state holds (docs/critical-state.md).
  void judge_steady_state(double sn, double dy) {
    const SteadyStateParams& p = c_.steady;
    const bool servo = c_.shear_platen == PlatenControl::servo;
    const double volume = servo ? dy : (sn0_ != 0.0 ? sn / sn0_ : 0.0);
    const double u = travel();
    window_rows_.push_back({u, sn != 0.0 ? tau_ / sn : 0.0, volume, tau_});
    std::size_t drop = 0;
    while (drop < window_rows_.size() && window_rows_[drop][0] < u - p.window) ++drop;
    window_rows_.erase(window_rows_.begin(), window_rows_.begin() + static_cast<long>(drop));
    if (u < 2.0 * p.window || window_rows_.size() < 3) return;
    ratio_change_ = std::fabs(window_slope(1)) * p.window;
    volume_change_ = std::fabs(window_slope(2)) * (servo ? 1.0 : p.window);
    if (ratio_change_ <= p.ratio_change && volume_change_ <= p.volume_change) {
      steady_ = true;
      steady_u_ = u;
    }
  }
  /// The least-squares slope against u of column `k` of the window's rows.
  double window_slope(int k) const {
    std::vector<double> u, v;
    for (const auto& r : window_rows_) {
      u.push_back(r[0]);
      v.push_back(r[k]);
    }
    return least_squares_line(u, v).slope;
  }
  /// The mean of column `k` of the window's rows (NaN: none).
  double window_mean(int k) const {
    if (window_rows_.empty()) return std::numeric_limits<double>::quiet_NaN();
    double sum = 0;
    for (const auto& r : window_rows_) sum += r[k];
    return sum / static_cast<double>(window_rows_.size());
  }

  /// A sample of the velocity profile for the mean-flow damping reference (the last
  /// kReferenceWindow kept), and the reference from them.
  void sample_reference(CaseRun& run) {
    const double y_bottom = run.sim->walls()[kBottom].a.y;
    const VelocityProfile vp =
        velocity_profile(*run.sim, y_bottom, y_bottom + y0_, kVelocityStrips);
    std::vector<double> s;
    s.reserve(4 * kVelocityStrips);
    for (const auto* v : {&vp.area_vx, &vp.area_vy, &vp.area_w, &vp.area})
      s.insert(s.end(), v->begin(), v->end());
    ref_samples_.push_back(std::move(s));
    if (ref_samples_.size() > kReferenceWindow) ref_samples_.erase(ref_samples_.begin());
    apply_reference(run);
  }
  /// Sets the damping reference of the simulation from the samples (none yet: none, the damping
  /// of the velocities themselves): per strip the area-weighted means over the samples; a strip
  /// without disks takes the values of the nearest strip with disks below it (above it, for
  /// the strips below the lowest one with disks).
  void apply_reference(CaseRun& run) const {
    if (ref_samples_.empty()) return;
    const int n = kVelocityStrips;
    std::vector<double> sum(4 * n, 0.0);
    for (const auto& s : ref_samples_)
      for (int k = 0; k < 4 * n; ++k) sum[k] += s[k];
    std::vector<double> table(3 * n, 0.0);
    int last = -1;
    for (int k = 0; k < n; ++k) {
      const double a = sum[3 * n + k];
      if (!(a > 0.0)) continue;
      for (int c = 0; c < 3; ++c) table[3 * k + c] = sum[c * n + k] / a;
      for (int e = last + 1; e < k; ++e)
        for (int c = 0; c < 3; ++c) table[3 * e + c] = table[3 * (last >= 0 ? last : k) + c];
      last = k;
    }
    if (last < 0) return;
    for (int e = last + 1; e < n; ++e)
      for (int c = 0; c < 3; ++c) table[3 * e + c] = table[3 * last + c];
    run.sim->set_damping_reference(run.sim->walls()[kBottom].a.y, y0_ / n, std::move(table));
  }

  /// Root attributes of a snapshot of the current state (the same on every snapshot of a case).
  std::map<std::string, double> snapshot_attrs(const CaseRun& run) const {
    const std::vector<Wall>& w = run.sim->walls();
    return {{"shear_disp_m", upper_box_offset(w)},
            {"shear_stress_Pa", -upper_box_force_x(w) / length_},
            {"normal_stress_Pa", w[kTopPlaten].force.y / length_},
            {"vertical_disp_m", platen_height(*run.sim) - y0_}};
  }
  /// The rows of the time series: every `every_` steps from the first shear step.
  StepTrigger row_trigger() const { return {every_}; }
  /// The frames of the snapshot series: every whole number of rows closest to
  /// output.snapshot_interval (at least one), from the first row; the last row is a frame too.
  StepTrigger frame_trigger(const CaseRun& run) const {
    const double row = static_cast<double>(every_) * c_.shear_speed * run.sim->time_step();
    return {every_ * std::max<std::int64_t>(1, std::llround(c_.output.snapshot_interval / row))};
  }
  /// snapshots.xdmf: the temporal collection of the series' frames so far.
  void write_series(const CaseRun& run) const {
    if (!run.has_outputs() || c_.output.snapshot_interval <= 0) return;
    std::vector<std::string> files;
    for (int j = 0; j <= index_; ++j) {  // the frames of the stages before this one, then its own
      const std::string stage = shear_stage_name(j, count_);
      const std::int64_t n =
          j < index_ ? run.records.at(stage).at("frames").get<std::int64_t>() : frames(run);
      for (std::int64_t k = 0; k < n; ++k)
        files.push_back(fmt::format("snapshots/{}_{:04d}.h5", stage, k));
    }
    write_snapshot_series((run.dir() / "snapshots.xdmf").string(), files);
  }

  /// The frames of the snapshot series so far (0: none).
  std::int64_t frames(const CaseRun& run) const {
    if (!run.has_outputs() || c_.output.snapshot_interval <= 0) return 0;
    return frame_trigger(run).index_at(step_) + 1;
  }
  /// A stage's row of summary.json's protocol_stages (docs/protocol.md).
  nlohmann::json stage_results(const CaseRun& run) const {
    const char* test = stress_cyclic_                             ? "cyclic_stress"
                       : quarter_ > 0                             ? "cyclic"
                       : segment_ > 0                             ? "multi_stage"
                       : c_.shear_end == ShearEnd::critical_state ? "critical_state"
                                                                  : "monotonic";
    const bool servo = c_.shear_platen == PlatenControl::servo;
    nlohmann::json r = {{"stage", index_ + 1},
                        {"name", name()},
                        {"test", test},
                        {"platen", servo ? "servo" : "fixed"},
                        {"shear_disp_start_mm", 1e3 * u_begin_},
                        {"shear_disp_end_mm", 1e3 * u_},
                        {"peak_shear_stress_kPa", 1e-3 * peak_},
                        {"shear_disp_at_peak_mm", 1e3 * peak_u_},
                        {"final_shear_stress_kPa", 1e-3 * tau_},
                        {"vertical_disp_start_mm", 1e3 * dy0_},
                        {"vertical_disp_end_mm", 1e3 * (platen_height(*run.sim) - y0_)},
                        {"normal_stress_start_kPa", 1e-3 * sn0_},
                        {"normal_stress_end_kPa", 1e-3 * sn_},
                        {"normal_stress_mean_error",
                         servo ? nlohmann::json(mean_servo_error()) : nlohmann::json(nullptr)},
                        {"energy_balance_error", energy_balance_error()},
                        {"cycles", cycles_.size()},
                        {"steps", step_}};
    if (c_.shear_end == ShearEnd::critical_state) r["critical_state_reached"] = steady_;
    if (c_.shear_reconsolidate) {
      r["reconsolidation_steps"] = recons_steps_;
      r["reconsolidation_converged"] = recons_converged_;
    }
    return r;
  }

  const CaseConfig c_;  ///< the stage's case (a copy: shear_stage_case makes it)
  int index_ = 0, count_ = 1;
  bool listed_ = false;   ///< one of shear.protocol's stages (its row in protocol_stages)
  double u_begin_ = 0.0;  ///< the upper box's offset at the stage's start [m]
  int cycle_offset_ = 0;  ///< the cycles of the stages before this one
  double dy0_ = 0.0;      ///< the platen's rise at the stage's first row [m]
  /// shear.reconsolidate: resting now, the steps the rest took (-1: none) and whether it held.
  bool reconsolidating_ = false;
  std::int64_t recons_steps_ = -1;
  bool recons_converged_ = false;
  BoxControl control_;
  double solid_ = 0;
  double y0_ = 0, length_ = 0;
  std::int64_t total_ = 0, every_ = 1, step_ = 0, rows_ = 0;
  double peak_ = -1e300, peak_u_ = 0, min_dy_ = 0, err_sum_ = 0, res_sum_ = 0;
  double sn0_ = 0, sn_ = 0, peak_sn_ = 0, ratio_peak_ = 0;
  std::int64_t res_n_ = 0;
  double u_ = 0, tau_ = 0;
  std::array<double, 3> e0_{}, e1_{};  ///< (kinetic + strain, dissipated, work) at the first and
                                       ///< the last row
  double diff_sum_ = 0, peak_lower_ = -1e300;
  std::vector<double> prof_avx_ = std::vector<double>(kVelocityStrips, 0.0);
  std::vector<double> prof_a_ = std::vector<double>(kVelocityStrips, 0.0);
  /// Of a shear to the critical state: the rows of the last window (u, tau / sigma_n, the
  /// volume's measure, tau), whether the steady state held and where, the last changes judged.
  std::vector<std::array<double, 4>> window_rows_;
  bool steady_ = false;
  /// -1: none (not NaN: the checkpoint's JSON holds no NaN).
  double steady_u_ = -1.0, ratio_change_ = -1.0, volume_change_ = -1.0;
  /// Of a cyclic shear: the steps of a leg (0: a monotonic shear), the energies at the start of
  /// the cycle, the extremes of tau over its rows, and the finished cycles' rows.
  std::int64_t quarter_ = 0;
  std::array<double, 3> cycle_e0_{};
  double cycle_tau_max_ = 0, cycle_tau_min_ = 0;
  std::vector<std::array<double, 12>> cycles_;
  double cycle_u_max_ = 0, cycle_u_min_ = 0;  ///< the extremes of u over the cycle's rows
  /// Of a stress-controlled cyclic shear: the leg's direction, its phase (0: up to +amplitude, 1:
  /// down to -amplitude, 2: up to tau = 0), and whether the cap on |u| ended the shear.
  bool stress_cyclic_ = false, capped_ = false;
  double sdir_ = 1.0;
  int phase_ = 0;
  /// Of a multi-stage test: the steps of a stage's shear (0: one stage), the stage (0: at
  /// normal_stress), whether the platen is being reloaded (the box at rest) and for how many
  /// steps, checks passed in a row; the present stage's start (platen rise, peak tau, its u,
  /// reload steps, converged) and the finished stages' rows (stages()).
  std::int64_t segment_ = 0, stage_ = 0, hold_steps_ = 0, hold_passed_ = 0;
  bool holding_ = false;
  std::array<double, 5> segment_start_{};
  std::vector<std::array<double, 7>> segments_;
  std::int64_t seg_begin_ = -1;  ///< the present stage's first step (-1: an older checkpoint's)
  std::vector<double> seg_u0_;   ///< each stage's u at its start [m]
  std::int64_t ref_every_ = 0;   ///< steps between samples of the damping reference (0: none)
  std::vector<std::vector<double>> ref_samples_;  ///< the window: per sample the strips' sums of
                                                  ///< area v_x, area v_y, area omega, area
};

/// The values of the case that define its test, with their units in their names (summary.json's
/// "protocol"; config.resolved.json has every value, in SI without units in the names).
nlohmann::json protocol_json(const CaseConfig& c) {
  const bool servo = c.consolidation.lateral == LateralMode::servo;
  const ContactModel& m = c.engine.contact;
  return {{"normal_stress_kPa", 1e-3 * c.normal_stress},
          {"lateral", servo ? "servo" : "fixed"},
          {"lateral_stress_kPa",
           servo ? nlohmann::json(1e-3 * lateral_stress_target(c)) : nlohmann::json(nullptr)},
          {"consolidation_rolling_friction", consolidation_rolling(c)},
          {"rolling_friction", m.ball_ball.rolling_friction},
          {"friction", m.ball_ball.friction},
          {"wall_friction", m.ball_wall.friction},
          {"normal_stiffness_N_per_m_per_m", m.ball_ball.normal_stiffness},
          {"shear_stiffness_N_per_m_per_m", m.ball_ball.shear_stiffness},
          {"density_kg_per_m3", c.engine.density},
          {"local_damping", c.engine.local_damping},
          {"shear_local_damping", shear_local_damping(c)},
          {"damping_reference",
           c.shear_damping_reference == DampingReference::mean_flow ? "mean_flow" : "absolute"},
          {"mass_scale", c.engine.mass_scale},
          {"density_scaling_diameter_mm", 1e3 * c.engine.density_scaling_diameter},
          {"porosity_target", c.specimen.porosity},
          {"box_length_mm", 1e3 * c.box.length},
          {"box_height_mm", 1e3 * c.box.height},
          {"shear_speed_mm_per_s", 1e3 * c.shear_speed},
          {"shear_displacement_mm", 1e3 * c.shear_displacement},
          {"timestep_safety", c.timestep_safety},
          {"output_interval_mm", 1e3 * c.output.interval},
          {"snapshot_interval_mm", 1e3 * c.output.snapshot_interval}};
}

/// The checks of shear.protocol's stages before the last (docs/protocol.md): each servo stage
/// holds its normal stress, each closes its energy balance, each shear to the critical state
/// reaches it.
void add_protocol_reasons(const nlohmann::json& stages, std::vector<std::string>& out) {
  for (std::size_t k = 0; k + 1 < stages.size(); ++k) {
    const nlohmann::json& st = stages[k];
    const int i = st["stage"].get<int>();
    if (st["normal_stress_mean_error"].is_number() &&
        std::fabs(st["normal_stress_mean_error"].get<double>()) > kQuality.normal_stress_error)
      out.push_back(
          fmt::format("stage {}: normal stress error {:.3g} % (the servo is to hold {:g} %)", i,
                      100.0 * st["normal_stress_mean_error"].get<double>(),
                      100.0 * kQuality.normal_stress_error));
    if (std::fabs(st["energy_balance_error"].get<double>()) > kQuality.energy_balance)
      out.push_back(fmt::format("stage {}: energy balance off by {:.2g} (bound {:g})", i,
                                st["energy_balance_error"].get<double>(), kQuality.energy_balance));
    if (st.contains("critical_state_reached") && !st["critical_state_reached"].get<bool>())
      out.push_back(fmt::format("stage {}: no steady state by its cap", i));
  }
  for (const nlohmann::json& st : stages)  // the last stage's rest too
    if (st.contains("reconsolidation_converged") && !st["reconsolidation_converged"].get<bool>())
      out.push_back(fmt::format(
          "stage {}: the rest before it ran to consolidation.max_steps without holding the stress",
          st["stage"].get<int>()));
}

}  // namespace

std::vector<std::string> quality_reasons(const CaseConfig& whole, const nlohmann::json& summary) {
  // The test's checks are its last shear stage's (shear.protocol: the others' below).
  const std::size_t n = whole.shear_protocol.size();
  const CaseConfig c = shear_stage_case(whole, n > 0 ? n - 1 : 0);
  std::vector<std::string> out;
  const auto num = [&](const char* key) {
    const auto it = summary.find(key);
    return it != summary.end() && it->is_number() ? it->get<double>()
                                                  : std::numeric_limits<double>::quiet_NaN();
  };
  const nlohmann::json& cons = summary["stages"]["consolidate"];
  if (!cons.value("converged", true))
    out.push_back("consolidation " + cons.value("end_condition", std::string("not converged")));
  const double err = num("normal_stress_mean_error");
  // Under constant volume the normal stress is the response, not held: no servo to judge.
  if (c.shear_platen == PlatenControl::servo && std::fabs(err) > kQuality.normal_stress_error)
    out.push_back(fmt::format(
        "normal stress error {:.3g} % (the mean over the shear of sigma_n / target - 1; the servo "
        "is to hold {:g} %)",
        100.0 * err, 100.0 * kQuality.normal_stress_error));
  const double inertial = num("inertial_number");
  if (inertial > kQuality.inertial_number)
    out.push_back(fmt::format("inertial number {:.2g} above the quasi-static bound {:g}", inertial,
                              kQuality.inertial_number));
  const double peak = num("peak_shear_stress_kPa"), drag = num("box_stress_difference_mean_kPa");
  if (peak > 0.0 && drag > kQuality.drag_share * peak)
    out.push_back(fmt::format(
        "the upper box pushes {:.2g} kPa more than the lower box takes ({:.0f} % of the peak): "
        "the local damping brakes the disks it carries, and tau is rate-inflated "
        "(docs/quasistatic.md)",
        drag, 100.0 * drag / peak));
  // A drained test should reach its peak before the end. Under constant volume a dilative
  // specimen's tau climbs along its stress path to the end: no peak to reach.
  const double u_peak = num("shear_disp_at_peak_mm") - summary.value("shear_disp_start_mm", 0.0);
  if (c.shear_platen == PlatenControl::servo && !c.cyclic.any() && c.reload_stresses.empty() &&
      u_peak >= kQuality.peak_fraction * 1e3 * c.shear_displacement)
    out.push_back(fmt::format(
        "the peak at u = {:.3f} mm lies in the last {:.0f} % of the shear ({:g} mm): the test may "
        "not have reached it",
        u_peak, 100.0 * (1.0 - kQuality.peak_fraction), 1e3 * c.shear_displacement));
  if (c.shear_end == ShearEnd::critical_state && !summary.value("critical_state_reached", false))
    out.push_back(fmt::format(
        "no steady state by the cap u = {:g} mm: over the last {:g} mm the stress ratio changed "
        "by {:.3g} (bound {:g}) and the volume by {:.3g} (bound {:g}); the residual is not the "
        "critical state (docs/critical-state.md)",
        1e3 * c.shear_displacement, 1e3 * c.steady.window, num("critical_state_ratio_change"),
        c.steady.ratio_change, num("critical_state_volume_change"), c.steady.volume_change));
  const double energy = num("shear_energy_balance_error");
  // A multi-stage test: each stage should reach its peak before the next reload, and each
  // reload hold its stress.
  if (summary.contains("multi_stage"))
    for (const auto& st : summary["multi_stage"]) {
      const double start = st.value("shear_disp_start_mm",
                                    1e3 * c.shear_displacement * (st["stage"].get<double>() - 1.0));
      if (!st.value("ended_after_peak", false) &&
          st["shear_disp_at_peak_mm"].get<double>() - start >=
              kQuality.peak_fraction * 1e3 * c.shear_displacement)
        out.push_back(
            fmt::format("stage {} (at {:g} kPa): its peak lies in the last {:.0f} % of "
                        "its {:g} mm: it may not have reached it",
                        st["stage"].get<int>(), st["normal_stress_kPa"].get<double>(),
                        100.0 * (1.0 - kQuality.peak_fraction), 1e3 * c.shear_displacement));
      if (!st["reload_converged"].get<bool>())
        out.push_back(
            fmt::format("stage {}: the reload to {:g} kPa ran to consolidation.max_steps "
                        "without holding the stress",
                        st["stage"].get<int>(), st["normal_stress_kPa"].get<double>()));
    }
  if (summary.contains("preparation_target") && !summary["preparation_target"]["reached"])
    out.push_back(fmt::format(
        "preparation target missed: porosity {:.4f} after confinement against {:.4f} +- {:g} "
        "(this seed reaches {:.4f} to {:.4f}; docs/densities.md)",
        summary["preparation_target"]["porosity_reached"].get<double>(),
        summary["preparation_target"]["porosity_target"].get<double>(), c.target.tolerance,
        summary["preparation_target"]["reach"][0].get<double>(),
        summary["preparation_target"]["reach"][1].get<double>()));
  const double cycle_energy = num("cycle_energy_balance_error_max");
  if (cycle_energy > kQuality.energy_balance)
    out.push_back(fmt::format("energy balance over a cycle off by up to {:.2g} (bound {:g})",
                              cycle_energy, kQuality.energy_balance));
  if (std::fabs(energy) > kQuality.energy_balance)
    out.push_back(fmt::format("energy balance over the shear off by {:.2g} (bound {:g})", energy,
                              kQuality.energy_balance));
  if (summary.contains("protocol_stages")) add_protocol_reasons(summary["protocol_stages"], out);
  return out;
}

namespace {

template <class S>
std::unique_ptr<Stage> make_stage(const CaseConfig& c) {
  return std::make_unique<S>(c);
}

StageRunOptions runner_options(const CaseConfig& c) {
  StageRunOptions o;
  o.engine = c.engine;
  o.protocol = direct_shear_protocol(c);
  o.config_hash = json_hash(case_identity_json(c));
  o.cache_prefix = fmt::format("{}-seed{}", c.sample, c.specimen.seed);
  o.cache_base = {{"program", "granshear"}, {"engine", kVersion}};
  return o;
}

}  // namespace

std::vector<std::string> timeseries_column_names() {
  return csv_names(timeseries_columns());
}

std::vector<std::string> consolidation_column_names() {
  return csv_names(consolidation_columns());
}

std::vector<std::string> field_column_names(const std::string& file) {
  if (file == "circles.csv") return csv_names(circle_columns());
  if (file == "porosity_profile.csv") return csv_names(profile_columns());
  if (file == "porosity_map.csv") return csv_names(map_columns());
  return {};
}

const std::vector<StageInfo>& direct_shear_stage_table() {
  // The consolidation's own fraction (the stress and balance checks) reaches 1 late: a quarter of
  // it counts as the whole share.
  static const std::vector<StageInfo> table = {
      {"prepare", 0.15, 1.0, true, make_stage<PrepareStage>},
      {"consolidate", 0.10, 4.0, true, make_stage<ConsolidateStage>},
      {"shear", 0.75, 1.0, false, make_stage<ShearStage>}};
  return table;
}

StageList direct_shear_stages(const CaseConfig& c) {
  StageList s;
  for (const StageInfo& info : direct_shear_stage_table()) {
    if (info.name == "shear" && !c.shear_protocol.empty()) {
      // shear.protocol (docs/protocol.md): its stages in order, each from its own case.
      const int n = static_cast<int>(c.shear_protocol.size());
      for (int k = 0; k < n; ++k)
        s.push_back(std::make_unique<ShearStage>(shear_stage_case(c, k), k, n, true));
      continue;
    }
    s.push_back(info.make(c));
    if (s.back()->name() != info.name)
      throw std::logic_error(fmt::format("stage table: {} makes {}", info.name, s.back()->name()));
  }
  return s;
}

std::string direct_shear_protocol(const CaseConfig& c) {
  std::string out;
  const int n = static_cast<int>(c.shear_protocol.size());
  for (const StageInfo& info : direct_shear_stage_table()) {
    if (!out.empty()) out += ',';
    if (info.name != "shear" || n == 0) {
      out += info.name;
      continue;
    }
    for (int k = 0; k < n; ++k) {
      if (k > 0) out += ',';
      out += shear_stage_name(k, n);
    }
  }
  return out;
}

std::string direct_shear_protocol() {
  return direct_shear_protocol(CaseConfig{});
}

const StageInfo* find_stage_info(std::string_view name) {
  // The stages of shear.protocol before the last ("shear_1", ...) are shear stages too.
  if (name.starts_with("shear_")) name = "shear";
  for (const StageInfo& info : direct_shear_stage_table())
    if (info.name == name) return &info;
  return nullptr;
}

ConfinedSpecimen confined_specimen(
    const CaseConfig& c, const std::string& cache_dir, bool progress,
    const std::function<void(const std::string&, double, const std::string&)>& on_status) {
  StageList stages;  // the stages that make the shared specimen (prepare, consolidate)
  for (const StageInfo& info : direct_shear_stage_table())
    if (info.forms_specimen) stages.push_back(info.make(c));
  CaseRun run("");
  StageRunOptions o = runner_options(c);
  o.checkpoints = false;
  o.progress = progress;
  o.cache_dir = cache_dir;
  o.on_status = on_status;
  run_stages(stages, run, o);
  return {std::move(run.sim), std::move(run.records)};
}

std::unique_ptr<Simulation> consolidated_specimen(const CaseConfig& c, const std::string& cache_dir,
                                                  bool progress) {
  return confined_specimen(c, cache_dir, progress).sim;
}

namespace {

/// Refuses to resume a case whose max_particle_speed was lowered since its checkpoint: the
/// states already passed were checked against the higher bound.
void refuse_lowered_bound(const fs::path& dir, const CaseConfig& c) {
  // A raised max_particle_speed resumes (case_identity_json); a lowered one is refused.
  if (fs::exists(dir / "checkpoint.h5"))
    if (const std::string why =
            lowered_bound_reason(read_json_or_null(dir / "config.resolved.json"), c);
        !why.empty())
      throw InputError(fmt::format("{}: {}, or run in a new folder",
                                   (dir / "config.resolved.json").string(), why));
}

/// The stage runner's options for a case run into `dir` (which, with `resolved` and `opt`,
/// outlives the run): the case's own, the caller's, and the files written once the checkpoint is
/// read.
StageRunOptions case_stage_options(const CaseConfig& c, const CaseRunOptions& opt,
                                   const fs::path& dir, const nlohmann::json& resolved,
                                   int threads) {
  StageRunOptions o = runner_options(c);
  o.cache_dir = opt.specimen_cache_dir;
  o.checkpoint_interval_s = opt.checkpoint_interval_s;
  o.progress = opt.progress;
  o.handle_signals = opt.handle_signals;
  o.on_status = opt.on_status;
  o.stop_stage = opt.stop_stage;
  o.stop_advances = opt.stop_advances;
  // The resolved case and the provenance once the runner has read the checkpoint (with the
  // session count): a damaged checkpoint leaves the folder as it was. On a resume under a raised
  // speed bound, config.resolved.json records the bound checked from now on.
  o.on_start = [&dir, &resolved, &opt, threads](const StageRunStats& st) {
    write_file_atomic((dir / "config.resolved.json").string(), resolved.dump(2) + "\n");
    nlohmann::json prov = provenance(threads, opt.command_line);
    prov["sessions"] = st.sessions;
    write_file_atomic((dir / "provenance.json").string(), prov.dump(2) + "\n");
  };
  return o;
}

/// The inertial density [kg/m^3]: the disks' inertial mass over their area (mass_scale and the
/// density scaling included), for the inertial numbers.
double inertial_density(const Simulation& sim, const CaseConfig& c) {
  double mass = 0.0, area = 0.0;
  for (const std::int32_t q : sim.index_by_id()) {
    if (q < 0) continue;
    const double a = std::numbers::pi * sim.particles().r[q] * sim.particles().r[q];
    mass += 1.0 / sim.particles().inv_m[q];
    area += a;
  }
  return area > 0.0 ? mass / area : c.engine.density * c.engine.mass_scale;
}

/// The platen's vertical displacement over the shear [m] (> 0: dilation), for the summary and
/// the closing line alike.
double final_vertical_disp(const Simulation& sim, const ShearStage& shear) {
  return platen_height(sim) - shear.y0();
}

/// A multi-stage test's summary.json keys (docs/multi-stage.md): a row per stage and the
/// Mohr-Coulomb line through the stages' peaks (least squares; no interval: one specimen).
void add_multi_stage_results(nlohmann::json& summary, const CaseConfig& c,
                             const ShearStage& shear) {
  summary["protocol"]["reload_stresses_kPa"] = nlohmann::json::array();
  for (double s : c.reload_stresses) summary["protocol"]["reload_stresses_kPa"].push_back(1e-3 * s);
  nlohmann::json rows = nlohmann::json::array();
  std::vector<double> x, y;
  const std::vector<double>& u0 = shear.stage_starts();
  const bool starts = u0.size() == shear.stages().size();
  for (std::size_t k = 0; k < shear.stages().size(); ++k) {
    const auto& r = shear.stages()[k];
    rows.push_back({{"stage", k + 1},
                    {"normal_stress_kPa", 1e-3 * r[0]},
                    {"peak_shear_stress_kPa", 1e-3 * r[1]},
                    {"shear_disp_at_peak_mm", 1e3 * r[2]},
                    {"final_shear_stress_kPa", 1e-3 * r[3]},
                    {"vertical_disp_change_mm", 1e3 * r[4]},
                    {"reload_steps", static_cast<std::int64_t>(r[5])},
                    {"reload_converged", r[6] != 0.0}});
    if (!starts) continue;
    // The stage's start and end (the next stage's start: the box rests while reloading).
    const double end = k + 1 < u0.size() ? u0[k + 1] : shear.u();
    rows.back()["shear_disp_start_mm"] = 1e3 * u0[k];
    rows.back()["shear_disp_end_mm"] = 1e3 * end;
    if (c.stage_end_after_peak > 0.0)
      rows.back()["ended_after_peak"] = end - r[2] >= c.stage_end_after_peak;
    x.push_back(1e-3 * r[0]);
    y.push_back(1e-3 * r[1]);
  }
  summary["multi_stage"] = rows;
  const Line line = least_squares_line(x, y);
  const bool fit = x.size() >= 2 && x.front() != x.back();
  summary["multi_stage_phi_deg"] =
      fit ? nlohmann::json(std::atan(line.slope) * 180.0 / std::numbers::pi) : nullptr;
  summary["multi_stage_c_kPa"] = fit ? nlohmann::json(line.intercept) : nullptr;
}

/// summary.json's keys of the other test types than the paper's drained, monotonic shear:
/// constant volume (docs/constant-volume.md), cyclic (docs/cyclic.md), to the critical state
/// (docs/critical-state.md).
void add_test_type_results(nlohmann::json& summary, const CaseConfig& c, const ShearStage& shear) {
  if (c.shear_platen == PlatenControl::fixed) {
    // Constant volume: the normal stress is the response; its change is the equivalent pore
    // pressure's opposite (docs/case-format.md, summary.json).
    const double first = shear.normal_stress_first(), last = shear.normal_stress_last();
    summary["normal_stress_initial_kPa"] = 1e-3 * first;
    summary["normal_stress_final_kPa"] = 1e-3 * last;
    summary["normal_stress_at_peak_kPa"] = 1e-3 * shear.normal_stress_at_peak();
    summary["normal_stress_change_kPa"] = 1e-3 * (last - first);
    summary["stress_ratio_peak"] = shear.stress_ratio_peak();
  }
  if (c.cyclic.any()) {
    if (c.cyclic.amplitude > 0.0)
      summary["protocol"]["cyclic_amplitude_mm"] = 1e3 * c.cyclic.amplitude;
    else
      summary["protocol"]["cyclic_stress_amplitude_kPa"] = 1e-3 * c.cyclic.stress_amplitude;
    summary["protocol"]["cycles"] = c.cyclic.cycles;
  }
  if (c.shear_end == ShearEnd::critical_state) summary["protocol"]["until"] = "critical_state";
  if (!c.reload_stresses.empty()) add_multi_stage_results(summary, c, shear);
  if (c.cyclic.any()) {
    // docs/cyclic.md: a row per cycle (cycles.csv's values, in its units); no residual (the
    // shear never runs on at large displacement).
    summary["residual_shear_stress_kPa"] = nullptr;
    nlohmann::json cycles = nlohmann::json::array();
    double worst = 0.0;
    for (const auto& r : shear.cycles()) {
      cycles.push_back({{"cycle", static_cast<int>(r[0])},
                        {"shear_stress_max_kPa", 1e-3 * r[1]},
                        {"shear_stress_min_kPa", 1e-3 * r[2]},
                        {"shear_stress_end_kPa", 1e-3 * r[3]},
                        {"vertical_disp_end_mm", 1e3 * r[4]},
                        {"normal_stress_end_kPa", 1e-3 * r[5]},
                        {"stored_energy_change_J_per_m", r[6]},
                        {"dissipated_J_per_m", r[7]},
                        {"work_J_per_m", r[8]},
                        {"energy_balance_error", r[9]},
                        {"shear_disp_max_mm", 1e3 * r[10]},
                        {"shear_disp_min_mm", 1e3 * r[11]}});
      worst = std::max(worst, std::fabs(r[9]));
    }
    summary["cycles"] = cycles;
    if (c.cyclic.stress_amplitude > 0.0) {
      // A stress-controlled shear that ran to the cap failed in its next cycle (docs/cyclic.md).
      summary["cyclic_capped"] = shear.capped();
      summary["cycles_done"] = shear.cycles().size();
    }
    summary["cycle_energy_balance_error_max"] = worst;
    if (!shear.cycles().empty()) {
      summary["cycle_dissipated_first_J_per_m"] = shear.cycles().front()[7];
      summary["cycle_dissipated_last_J_per_m"] = shear.cycles().back()[7];
      summary["cycle_shear_stress_max_first_kPa"] = 1e-3 * shear.cycles().front()[1];
      summary["cycle_shear_stress_max_last_kPa"] = 1e-3 * shear.cycles().back()[1];
    }
  }
  if (c.shear_end == ShearEnd::critical_state) {
    // docs/critical-state.md: the residual columns then mean the critical state.
    const auto number = [](double x) {
      return std::isfinite(x) && x >= 0.0 ? nlohmann::json(x) : nlohmann::json(nullptr);
    };
    summary["critical_state_reached"] = shear.steady();
    summary["critical_state_disp_mm"] = number(1e3 * shear.steady_disp());
    summary["critical_state_stress_ratio"] = number(shear.window_stress_ratio());
    summary["critical_state_ratio_change"] = number(shear.window_ratio_change());
    summary["critical_state_volume_change"] = number(shear.window_volume_change());
  }
}

/// summary.json of a finished case, before its quality verdict: the results, from the final
/// state, the shear stage and the stages' records.
nlohmann::json case_summary(const CaseConfig& c, const Simulation& sim, const ShearStage& shear,
                            const nlohmann::json& rec) {
  const nlohmann::json& prep = rec["prepare"];
  const nlohmann::json& cons = rec["consolidate"];
  const nlohmann::json& final_fields = rec["final"];
  const EnergyBudget e = sim.energy();
  const double dt = sim.time_step(), v = c.shear_speed;
  const double d50_m = 1e-3 * prep["d50_mm"].get<double>();
  // I = gamma_dot d50 sqrt(rho_inertial / sigma_n), with the inertial density (mass scale
  // included): nominal, the upper half shearing over H/2, and from the band's width.
  const double rho_inertial = inertial_density(sim, c);
  const double gamma_dot = v / (c.box.height * 0.5);
  const double inertial = gamma_dot * d50_m * std::sqrt(rho_inertial / c.normal_stress);
  const ShearBand band = shear.band();
  const double inertial_band =
      band.jump * v / band.width * d50_m * std::sqrt(rho_inertial / c.normal_stress);
  const std::int64_t prep_steps =
      prep["expansion_steps"].get<std::int64_t>() + prep["equilibrium_steps"].get<std::int64_t>();
  const double final_dy = final_vertical_disp(sim, shear);
  nlohmann::json summary = {{"case", c.name},
                            {"version", kVersion},
                            {"commit", kGitCommit},
                            {"sample", c.sample},
                            {"seed", c.specimen.seed},
                            {"rolling_friction", c.engine.contact.ball_ball.rolling_friction},
                            {"normal_stress_kPa", 1e-3 * c.normal_stress},
                            {"protocol", protocol_json(c)},
                            {"lateral", cons["lateral"]},
                            {"consolidation_rolling_friction", cons["rolling_friction"]},
                            {"particles", sim.particles().size()},
                            {"peak_shear_stress_kPa", 1e-3 * shear.peak()},
                            {"shear_disp_at_peak_mm", 1e3 * shear.peak_u()},
                            {"residual_shear_stress_kPa", 1e-3 * shear.residual()},
                            {"final_shear_stress_kPa", 1e-3 * shear.tau()},
                            {"final_vertical_disp_mm", 1e3 * final_dy},
                            {"largest_contraction_mm", std::max(0.0, -1e3 * shear.min_dy())},
                            {"coordination_initial", cons["coordination"]},
                            {"coordination_final", final_fields["coordination"]},
                            {"coordination_mech_initial", cons["coordination_mech"]},
                            {"coordination_mech_final", final_fields["coordination_mech"]},
                            {"porosity_shear_band", final_fields["porosity_shear_band"]},
                            {"porosity_outside_band", final_fields["porosity_outside_band"]},
                            {"fabric_100_160", final_fields["fabric"]["fraction_100_160"]},
                            {"fabric_anisotropy", final_fields["fabric"]["anisotropy"]},
                            {"porosity_generated", prep["porosity_reached"]},
                            {"porosity_consolidated", cons["porosity"]},
                            {"box_length_consolidated_mm", cons["box_length_mm"]},
                            {"height_consolidated_mm", cons["height_mm"]},
                            {"lateral_stress_ratio_initial", cons["lateral_stress_ratio"]},
                            {"consolidation_converged", cons["converged"]},
                            {"normal_stress_mean_error", shear.mean_servo_error()},
                            {"shear_energy_balance_error", shear.energy_balance_error()},
                            {"timestep_s", dt},
                            {"timestep_summed_stiffness_s", cons["timestep_summed_stiffness_s"]},
                            {"inertial_number", inertial},
                            {"inertial_density_kg_per_m3", rho_inertial},
                            {"inertial_number_band", inertial_band},
                            {"shear_band_width_mm", 1e3 * band.width},
                            {"shear_band_velocity_jump", band.jump},
                            {"peak_shear_stress_lower_kPa", 1e-3 * shear.peak_lower()},
                            {"box_stress_difference_mean_kPa", 1e-3 * shear.mean_box_difference()},
                            {"steps", sim.step_count()},
                            {"preparation_steps", prep_steps},
                            {"energy_J_per_m",
                             {{"kinetic", e.kinetic},
                              {"strain", e.strain},
                              {"friction", e.friction},
                              {"rolling", e.rolling},
                              {"damping", e.damping()},
                              {"work", e.work()}}},
                            {"specimen", prep},
                            {"stages",
                             {{"prepare", prep},
                              {"consolidate", cons},
                              {"shear", rec["shear"]},
                              {"final", final_fields}}},
                            {"consolidated", rec["consolidated"]}};
  add_test_type_results(summary, c, shear);
  return summary;
}

/// timing.json: wall-clock figures differ from run to run, so they are kept apart from the
/// (reproducible) summary.
/// A case with its target's friction (docs/densities.md), or the case itself without one.
struct TargetRun {
  CaseConfig c;
  std::string cache_dir;  ///< of the case's stages: the search's when it made one
  TargetSearch search;
  double seconds = 0.0;  ///< of the search, this session [s]
};

/// The search of the case's target after confinement (none: the case as it is): each confinement
/// through the stage cache (the run's, else the case folder's target-cache/), so that a rerun or
/// a resume replays it from there and the case's own stages start from the specimen it kept.
TargetRun find_target_friction(const CaseConfig& c, const CaseRunOptions& opt,
                               const fs::path& dir) {
  TargetRun r{c, opt.specimen_cache_dir, {}, 0.0};
  if (!c.target.any()) return r;
  const auto t0 = Clock::now();
  if (r.cache_dir.empty()) r.cache_dir = (dir / "target-cache").string();
  int k = 0;
  r.search = search_target_friction(c.target, [&](double f) {
    ++k;
    const std::string what = fmt::format("target search: confinement {} at friction {:.4g}", k, f);
    if (opt.progress) std::fprintf(stderr, "case %s: %s\n", c.name.c_str(), what.c_str());
    auto status = [&](const std::string& stage, double fraction, const std::string& detail) {
      if (opt.on_status) opt.on_status(stage, fraction, what + "; " + detail);
    };
    const ConfinedSpecimen s =
        confined_specimen(with_target_friction(c, f), r.cache_dir, opt.progress, status);
    return s.records.at("consolidate").at("porosity").get<double>();
  });
  r.c = with_target_friction(c, r.search.friction);
  r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  if (opt.progress)
    std::fprintf(stderr, "case %s: %s\n", c.name.c_str(), target_text(c.target, r.search).c_str());
  return r;
}

/// shear.protocol's summary.json keys (docs/protocol.md): a row per stage (protocol_stages), the
/// records of the stages before the last, and where the last began.
void add_protocol_results(nlohmann::json& summary, const CaseConfig& c, const nlohmann::json& rec,
                          const ShearStage& last) {
  if (c.shear_protocol.empty()) return;
  const int n = static_cast<int>(c.shear_protocol.size());
  nlohmann::json rows = nlohmann::json::array();
  for (int k = 0; k < n; ++k) {
    const std::string name = shear_stage_name(k, n);
    rows.push_back(rec.at(name).at("results"));
    if (k + 1 < n) summary["stages"][name] = rec.at(name);
  }
  summary["protocol_stages"] = rows;
  summary["shear_disp_start_mm"] = 1e3 * last.u_begin();
}

/// The density at the start of shear against the gradation's limits (sample.void_ratio_limits),
/// and the target's search.
void add_density_results(nlohmann::json& summary, const CaseConfig& c, const TargetRun& t) {
  if (!c.target.has_limits()) return;
  const double n = summary["porosity_consolidated"].get<double>();
  summary["void_ratio_consolidated"] = n / (1.0 - n);
  summary["relative_density_consolidated"] = relative_density_of(c.target, n);
  summary["void_ratio_limits"] = {c.target.e_min, c.target.e_max};
  if (!c.target.any()) return;
  summary["preparation_target"] = target_record(c.target, t.search);
  summary["target_friction"] = t.search.friction;
}

void write_timing(const fs::path& dir, const StageRunStats& stats, int threads,
                  Clock::time_point t_session, double target_seconds) {
  nlohmann::json timing = {
      {"wall_seconds", stats.wall_seconds},
      {"sessions", stats.sessions},
      {"threads", threads},
      {"particle_steps", stats.particle_steps},
      {"particle_steps_per_second",
       stats.wall_seconds > 0 ? stats.particle_steps / stats.wall_seconds : 0.0},
      {"stages_from_cache", stats.from_cache},
      {"this_session_seconds", std::chrono::duration<double>(Clock::now() - t_session).count()}};
  if (target_seconds > 0.0) timing["target_search_seconds"] = target_seconds;  // before the stages
  write_file_atomic((dir / "timing.json").string(), timing.dump(2) + "\n");
}

/// The case's result in one line on stderr (with progress), and why it is questionable if it is.
void print_case_result(const CaseConfig& c, const Simulation& sim, const ShearStage& shear,
                       const nlohmann::json& rec, const std::vector<std::string>& reasons,
                       bool progress) {
  const nlohmann::json& cons = rec["consolidate"];
  const nlohmann::json& final_fields = rec["final"];
  const double final_dy = final_vertical_disp(sim, shear);
  if (progress)
    std::fprintf(
        stderr, "%s\n",
        fmt::format("case {}: peak {:.1f} kPa at {:.3f} mm, final dy {:.4f} mm, Z {:.3f} "
                    "-> {:.3f}, K0 {:.3f}",
                    c.name, 1e-3 * shear.peak(), 1e3 * shear.peak_u(), 1e3 * final_dy,
                    cons["coordination"].get<double>(), final_fields["coordination"].get<double>(),
                    cons["lateral_stress_ratio"].get<double>())
            .c_str());
  if (!reasons.empty())
    std::fprintf(stderr, "case %s: done, questionable: %s\n", c.name.c_str(),
                 fmt::format("{}", fmt::join(reasons, "; ")).c_str());
}

}  // namespace

nlohmann::json run_direct_shear(const CaseConfig& c, const CaseRunOptions& opt) {
  const auto t_session = Clock::now();
  fs::create_directories(opt.out_dir);
  const fs::path dir(opt.out_dir);
  const int threads = engine_threads(opt.threads);
  const nlohmann::json resolved = case_to_json(c);
  refuse_lowered_bound(dir, c);

  // A target after confinement: the friction searched first (its confinements in the stage
  // cache), then the case run with it (its specimen from the cache).
  const TargetRun target = find_target_friction(c, opt, dir);
  const CaseConfig& run_c = target.c;
  StageList stages = direct_shear_stages(run_c);
  CaseRun run(dir);
  StageRunOptions o = case_stage_options(run_c, opt, dir, resolved, threads);
  o.config_hash = json_hash(case_identity_json(c));  // the case as given, target and all
  o.cache_dir = target.cache_dir;
  const StageRunStats stats = run_stages(stages, run, o);
  if (!stats.finished) return nullptr;

  const Simulation& sim = *run.sim;
  const auto& shear = dynamic_cast<const ShearStage&>(*stages.back());
  nlohmann::json summary = case_summary(shear.config(), sim, shear, run.records);
  add_protocol_results(summary, run_c, run.records, shear);
  add_density_results(summary, c, target);
  const std::vector<std::string> reasons = quality_reasons(c, summary);
  summary["questionable"] = !reasons.empty();
  summary["quality_reasons"] = reasons;
  if (c.target.any())
    write_file_atomic((dir / "target_search.csv").string(),
                      target_search_csv(c.target, target.search));
  write_file_atomic((dir / "summary.json").string(), summary.dump(2) + "\n");
  write_timing(dir, stats, threads, t_session, target.seconds);
  print_case_result(run_c, sim, shear, run.records, reasons, opt.progress);
  summary["wall_seconds"] = stats.wall_seconds;
  return summary;
}

}  // namespace gs
