// The bounds of a case before work (input_bounds.hpp): the disks its box and gradation imply,
// the steps of each stage, the rows and bytes of its outputs; and the values of a valid case
// that are unusual for a direct shear test. Beside the case's parser, which calls them.
#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "case_config.hpp"
#include "input_bounds.hpp"
#include "json_input.hpp"

namespace gs {
namespace {

std::string where(const std::string& file, const std::string& path) {
  return fmt::format("{}: {}", file, path.empty() ? "/" : path);
}

}  // namespace

std::vector<std::string> unusual_case_values(const CaseConfig& c) {
  std::vector<std::string> out;
  const auto stress = [&](const char* key, double pa) {
    if (pa >= 1e3 && pa <= 1e8) return;
    out.push_back(fmt::format(
        "note: {} {:g} Pa ({:g} kPa) is far {} the stresses of soil tests (1 kPa to 100 MPa): the "
        "key is in Pa{}",
        key, pa, 1e-3 * pa, pa < 1e3 ? "below" : "above",
        pa < 1e3 ? fmt::format("; for {:g} kPa write {:g}", pa, 1e3 * pa) : ""));
  };
  stress("normal_stress", c.normal_stress);
  if (c.consolidation.lateral_stress >= 0.0)
    stress("consolidation.lateral_stress", c.consolidation.lateral_stress);
  const double mu_r = c.engine.contact.ball_ball.rolling_friction;
  if (mu_r > 1.0)
    out.push_back(fmt::format(
        "note: contact.ball_ball.rolling_friction {:g} is unusual: rolling coefficients of sands "
        "in the rrlinear model are about 0 to 0.5 (the paper's 0 to 0.4); it is a ratio (the "
        "moment's cap over Rbar F_n), not a percentage",
        mu_r));
  // The shear's inertial number, nominal (the upper half shearing over H/2), with the inertial
  // density, from the gradation's d50 (by mass).
  const double d50 = 1e-3 * c.specimen.gradation.diameter_at_mm(50.0);
  const double inertial = c.shear_speed / (0.5 * c.box.height) * d50 *
                          std::sqrt(c.engine.density * c.engine.mass_scale / c.normal_stress);
  if (inertial > 1e-3)
    out.push_back(fmt::format(
        "note: the shear's inertial number is about {:.2g}, above the quasi-static bound of 1e-3 "
        "(speed {:g} m/s over half the box's height {:g} m, d50 {:.3g} mm): the strength then "
        "depends on the speed (docs/quasistatic.md)",
        inertial, c.shear_speed, 0.5 * c.box.height, 1e3 * d50));
  return out;
}

/// The smallest box that holds a sample's grains: Dmax times these (docs/case-format.md, box).
constexpr int kGrainsPerHalf = 2, kGrainsLong = 4;

double estimated_case_time_step(const CaseConfig& c) {
  const double r_min = 0.5e-3 * c.specimen.gradation.diameter_mm.front();
  return c.timestep_safety * Simulation::critical_step(c.engine, r_min, true);
}

void check_case_bounds(const CaseConfig& c, const std::string& file, const std::string& path) {
  const std::string at = file + ": " + path;  // + "/key"
  const SpecimenParams& sp = c.specimen;
  const double L = c.box.length, H = c.box.height;
  // The box must hold the sample's grains: two of the largest in the height of each half of the
  // box, four along its length (with fewer there is no specimen to shear, and the generator
  // scales a handful of disks to fill the box: one disk larger than the box, or three disks
  // carrying MPa).
  const double dmax = 1e-3 * sp.gradation.diameter_mm.back();
  const double f = c.box.shear_plane_fraction;
  const double h_min = std::max(kGrainsPerHalf * dmax / std::min(f, 1.0 - f), kGrainsLong * dmax);
  const double l_min = kGrainsLong * dmax;
  if (H < h_min || L < l_min)
    throw InputError(fmt::format(
        "{}/box: the box ({:.3g} x {:.3g} mm) cannot hold the sample's grains (Dmax {:.3g} mm): a "
        "direct shear specimen needs at least {} of its largest grains in the height of each half "
        "and {} along its length; the smallest box that can is {:.3g} x {:.3g} mm (length x "
        "height; the paper's is 45 x 20 mm, {:.0f} x {:.0f} Dmax of its coarse sand)",
        at, 1e3 * L, 1e3 * H, 1e3 * dmax, kGrainsPerHalf, kGrainsLong, 1e3 * l_min, 1e3 * h_min,
        45.0 / 0.7, 20.0 / 0.7));
  // Disks: what the generator draws to fill the solid area (1 - n) L H.
  const double disks = sp.gradation.expected_count((1.0 - sp.porosity) * L * H * 1e6);
  check_particles(
      disks, fmt::format("{}: the box ({:.3g} m x {:.3g} m, porosity {}) filled with "
                         "the gradation ({}-{} mm)",
                         where(file, path), L, H, sp.porosity, sp.gradation.diameter_mm.front(),
                         sp.gradation.diameter_mm.back()));
  // The placement grid: cells of twice the largest placed radius.
  const double h = sp.placement_radius_factor * 1e-3 * sp.gradation.diameter_mm.back();
  const double cells = std::max(1.0, std::floor(L / h)) * std::max(1.0, std::floor(H / h));
  if (!within_limit(cells, 16.0 * input_limits().max_particles))
    throw InputError(fmt::format(
        "{}: the placement grid of the box (cells of {:.3g} m: placement_radius_factor x Dmax) "
        "has about {:.3g} cells, more than 16 x the limit of {:.3g} disks",
        where(file, path), h, cells, input_limits().max_particles));
  // Steps of each stage.
  check_steps(
      static_cast<double>(sp.expansion_increments) * static_cast<double>(sp.steps_per_increment),
      at + "/preparation: expansion_increments x steps_per_increment");
  check_steps(static_cast<double>(sp.max_equilibrium_steps),
              at + "/preparation/max_equilibrium_steps");
  check_steps(static_cast<double>(c.consolidation.max_steps), at + "/consolidation/max_steps");
  const double dt = estimated_case_time_step(c);
  const double v = c.shear_speed;
  const bool cyclic = c.cyclic.any();
  const double stages = static_cast<double>(c.reload_stresses.size() + 1);  // multi-stage
  // A stress-controlled cycle travels at most 4 caps.
  const double reach = c.cyclic.amplitude > 0.0 ? c.cyclic.amplitude : c.shear_displacement;
  const double shear_steps =
      cyclic ? 4.0 * c.cyclic.cycles * std::max(1.0, std::round(reach / (v * dt)))
             : stages * std::ceil(c.shear_displacement / (v * dt));
  if (stages > 1.0)
    check_steps((stages - 1.0) * static_cast<double>(c.consolidation.max_steps),
                at + "/shear/reload_stresses: the reloads, each up to consolidation.max_steps");
  check_steps(shear_steps,
              cyclic ? fmt::format("{}/shear: {} cycles of {:.3g} m at {:.3g} m/s with a time "
                                   "step of about {:.3g} s",
                                   at, c.cyclic.cycles, reach, v, dt)
                     : fmt::format("{}/shear: displacement {:.3g} m at {:.3g} m/s with a time "
                                   "step of about {:.3g} s",
                                   at, c.shear_displacement, v, dt));
  // Rows of the outputs: the time series (one row per output interval of shear), the field
  // measurements (consolidated and final states).
  const double every = std::max(1.0, std::round(c.output.interval / (v * dt)));
  const double ts_rows = std::floor(shear_steps / every) + 2.0;
  check_rows(ts_rows, at + "/output/interval: timeseries.csv (shear displacement / interval)");
  const OutputParams& o = c.output;
  check_rows(2.0 * o.circle_rows * o.circle_cols,
             at + "/output: circles.csv (2 states x circle_rows x circle_cols)");
  check_rows(2.0 * o.map_nx * o.map_ny,
             at + "/output: porosity_map.csv (2 states x map_nx x map_ny)");
  check_rows(2.0 * o.profile_bins, at + "/output/profile_bins: porosity_profile.csv");
  // The peak snapshot is rewritten whenever the shear stress reaches a new peak: at most once per
  // time-series row.
  check_bytes(ts_rows * disks * kSnapshotBytesPerDisk,
              at + "/output/interval: peak.h5, rewritten at each new peak (rows x disks)");
  // The series of snapshots: one per snapshot_interval of shear (at least a row apart), plus the
  // first and the last.
  if (o.snapshot_interval > 0) {
    const double spacing = std::max(o.snapshot_interval, every * v * dt);
    check_bytes((std::floor(c.shear_displacement / spacing) + 2.0) * disks * kSnapshotBytesPerDisk,
                at + "/output/snapshot_interval: snapshots/ (frames x disks)");
  }
}

}  // namespace gs
