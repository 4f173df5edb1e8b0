#include "specimen.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <stdexcept>

#include <fmt/format.h>

#include "rng.hpp"

namespace gs {

nlohmann::json SpecimenReport::to_json() const {
  return {{"count", count},
          {"expected_count", expected_count},
          {"d_min_mm", stats.d_min},
          {"d_max_mm", stats.d_max},
          {"d10_mm", stats.d10},
          {"d50_mm", stats.d50},
          {"d60_mm", stats.d60},
          {"cu", stats.cu},
          {"porosity_target", porosity_target},
          {"porosity_reached", porosity_reached},
          {"radius_scale", area_scale},
          {"seed", seed},
          {"expansion_steps", expansion_steps},
          {"equilibrium_steps", equilibrium_steps},
          {"equilibrium_ratio_reached", equilibrium_ratio_reached},
          {"mean_wall_stress_kPa", mean_stress_kpa}};
}

Particles place_disks(const SpecimenParams& sp, const ShearBoxGeometry& box, SpecimenReport& rep,
                      std::vector<double>& final_radius) {
  sp.gradation.validate();
  if (!(sp.porosity > 0.0 && sp.porosity < 1.0))
    throw std::invalid_argument("porosity must be in (0, 1)");
  const double L = box.length, H = box.height;
  const double solid = (1.0 - sp.porosity) * L * H;  // [m^2]
  Rng rng(sp.seed);
  std::vector<double> r;
  double area = 0.0;
  while (area < solid) {
    const double d = 1e-3 * sp.gradation.sample_diameter_mm(rng);
    r.push_back(0.5 * d);
    area += std::numbers::pi * 0.25 * d * d;
  }
  const double scale = std::sqrt(solid / area);
  for (double& x : r) x *= scale;
  std::sort(r.begin(), r.end(), std::greater<>());  // largest first: easier to place

  const double s0 = sp.placement_radius_factor;
  const double rmax = r.front() * s0;
  const double h = 2.0 * rmax;
  const int nx = std::max(1, static_cast<int>(L / h)), ny = std::max(1, static_cast<int>(H / h));
  const double hx = L / nx, hy = H / ny;
  std::vector<std::vector<std::int32_t>> cells(static_cast<std::size_t>(nx) * ny);
  Particles p;
  const int max_attempts = 200000;
  for (std::size_t k = 0; k < r.size(); ++k) {
    const double rk = r[k] * s0;
    bool placed = false;
    for (int a = 0; a < max_attempts && !placed; ++a) {
      const double x = rng.uniform(rk, L - rk), y = rng.uniform(rk, H - rk);
      const int cx = std::min(nx - 1, static_cast<int>(x / hx)),
                cy = std::min(ny - 1, static_cast<int>(y / hy));
      bool ok = true;
      for (int gy = std::max(0, cy - 1); gy <= std::min(ny - 1, cy + 1) && ok; ++gy)
        for (int gx = std::max(0, cx - 1); gx <= std::min(nx - 1, cx + 1) && ok; ++gx)
          for (std::int32_t q : cells[gy * nx + gx]) {
            const double dx = p.x[q] - x, dy = p.y[q] - y, rs = p.r[q] + rk;
            if (dx * dx + dy * dy < rs * rs) {
              ok = false;
              break;
            }
          }
      if (ok) {
        cells[cy * nx + cx].push_back(static_cast<std::int32_t>(p.size()));
        p.push_back(x, y, rk);
        placed = true;
      }
    }
    if (!placed)
      throw std::runtime_error(
          fmt::format("specimen: could not place disk {} of {} without overlap; "
                      "lower placement_radius_factor",
                      k + 1, r.size()));
  }
  final_radius = r;
  std::vector<double> dmm(r.size());
  for (std::size_t k = 0; k < r.size(); ++k) dmm[k] = 2e3 * r[k];
  rep.count = r.size();
  rep.expected_count = sp.gradation.expected_count((1.0 - sp.porosity) * L * H * 1e6);
  rep.stats = gradation_stats(dmm);
  rep.porosity_target = sp.porosity;
  rep.area_scale = scale;
  rep.seed = sp.seed;
  return p;
}

double mean_wall_stress(const std::vector<Wall>& walls) {
  double f = 0.0, len = 0.0;
  for (const auto& w : walls) {
    if (w.contacts == 0) continue;
    f += norm(w.force);
    len += norm(w.b - w.a);
  }
  return len > 0.0 ? f / len : 0.0;
}

Particles generate_specimen(const SpecimenParams& sp, const ShearBoxGeometry& box,
                            const EngineParams& engine, SpecimenReport& rep,
                            const StageCallback& progress) {
  std::vector<double> final_r;
  Particles p = place_disks(sp, box, rep, final_r);
  EngineParams prep = engine;
  prep.contact.ball_ball.friction = sp.preparation_friction;
  prep.contact.ball_ball.rolling_friction = 0.0;
  prep.contact.ball_wall.rolling_friction = 0.0;
  Simulation sim(prep, std::move(p), make_shear_box(box));

  // Expansion: K equal factors; ids are placement indices, so final radii are looked up by id.
  const int K = std::max(1, sp.expansion_increments);
  const double f = std::pow(1.0 / sp.placement_radius_factor, 1.0 / K);
  for (int inc = 1; inc <= K; ++inc) {
    Particles& q = sim.particles();
    for (std::size_t k = 0; k < q.size(); ++k) q.r[k] = inc == K ? final_r[q.id[k]] : q.r[k] * f;
    sim.particles_changed();
    sim.set_time_step(sp.timestep_safety * sim.critical_time_step());
    // In chunks of 1024 steps (run() keeps its threads between steps), progress after each.
    for (std::int64_t s = 0; s < sp.steps_per_increment; s += 1024) {
      sim.run(std::min<std::int64_t>(1024, sp.steps_per_increment - s));
      if (progress)
        progress(
            "expand",
            (inc - 1 + static_cast<double>(s) / static_cast<double>(sp.steps_per_increment)) / K,
            sim);
    }
    rep.expansion_steps += sp.steps_per_increment;
  }
  double solid = 0.0;
  for (double x : sim.particles().r) solid += std::numbers::pi * x * x;
  rep.porosity_reached = 1.0 - solid / (box.length * box.height);

  // Equilibrium.
  std::int64_t s = 0;
  double ratio = sim.unbalanced_force_ratio();
  const std::int64_t check = 500;
  while (s < sp.max_equilibrium_steps) {
    sim.run(check);
    s += check;
    ratio = sim.unbalanced_force_ratio();
    if (progress)
      progress("equilibrate",
               static_cast<double>(s) / static_cast<double>(sp.max_equilibrium_steps), sim);
    if (ratio < sp.equilibrium_ratio) break;
  }
  rep.equilibrium_steps = s;
  rep.equilibrium_ratio_reached = ratio;
  rep.mean_stress_kpa = 1e-3 * mean_wall_stress(sim.walls());
  return sim.particles();
}

}  // namespace gs
