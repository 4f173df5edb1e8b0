#include "specimen.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <stdexcept>

#include <fmt/format.h>

#include "rng.hpp"

namespace gs {

SpecimenReport SpecimenReport::from_json(const nlohmann::json& j) {
  SpecimenReport r;
  r.count = j.at("count").get<std::size_t>();
  r.expected_count = j.at("expected_count").get<double>();
  r.stats.d_min = j.at("d_min_mm").get<double>();
  r.stats.d_max = j.at("d_max_mm").get<double>();
  r.stats.d10 = j.at("d10_mm").get<double>();
  r.stats.d50 = j.at("d50_mm").get<double>();
  r.stats.d60 = j.at("d60_mm").get<double>();
  r.stats.cu = j.at("cu").get<double>();
  r.stats.count = r.count;
  r.porosity_target = j.at("porosity_target").get<double>();
  r.porosity_reached = j.at("porosity_reached").get<double>();
  r.area_scale = j.at("radius_scale").get<double>();
  r.seed = j.at("seed").get<std::uint64_t>();
  r.expansion_steps = j.at("expansion_steps").get<std::int64_t>();
  r.equilibrium_steps = j.at("equilibrium_steps").get<std::int64_t>();
  r.equilibrium_ratio_reached = j.at("equilibrium_ratio_reached").get<double>();
  r.mean_stress_kpa = j.at("mean_wall_stress_kPa").get<double>();
  return r;
}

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

EngineParams SpecimenPreparation::engine(const EngineParams& engine) const {
  EngineParams prep = engine;
  prep.contact.ball_ball.friction = sp_.preparation_friction;
  prep.contact.ball_ball.rolling_friction = 0.0;
  prep.contact.ball_wall.rolling_friction = 0.0;
  return prep;
}

std::unique_ptr<Simulation> SpecimenPreparation::place(const EngineParams& e) {
  report_ = SpecimenReport{};
  Particles p = place_disks(sp_, box_, report_, final_r_);
  applied_ = 0;
  in_increment_ = 0;
  expanded_ = done_ = false;
  auto sim = std::make_unique<Simulation>(engine(e), std::move(p), make_shear_box(box_));
  sim->set_time_step(sp_.timestep_safety * sim->critical_time_step());  // reset at increment 1
  return sim;
}

bool SpecimenPreparation::advance(Simulation& sim) {
  if (done_) return true;
  const int K = std::max(1, sp_.expansion_increments);
  if (!expanded_) {
    // Expansion: K equal factors; ids are placement indices, so final radii are looked up by id.
    if (applied_ == 0 || in_increment_ >= sp_.steps_per_increment) {
      if (final_r_.empty()) {  // resumed: the placement is deterministic
        SpecimenReport again;
        place_disks(sp_, box_, again, final_r_);
      }
      const double f = std::pow(1.0 / sp_.placement_radius_factor, 1.0 / K);
      ++applied_;
      Particles& q = sim.particles();
      for (std::size_t k = 0; k < q.size(); ++k)
        q.r[k] = applied_ == K ? final_r_[q.id[k]] : q.r[k] * f;
      sim.particles_changed();
      sim.set_time_step(sp_.timestep_safety * sim.critical_time_step());
      in_increment_ = 0;
    }
    const std::int64_t n = std::min<std::int64_t>(1024, sp_.steps_per_increment - in_increment_);
    sim.run(n);
    in_increment_ += n;
    if (in_increment_ >= sp_.steps_per_increment) {
      report_.expansion_steps += sp_.steps_per_increment;
      if (applied_ == K) {
        double solid = 0.0;
        for (double x : sim.particles().r) solid += std::numbers::pi * x * x;
        report_.porosity_reached = 1.0 - solid / (box_.length * box_.height);
        report_.equilibrium_ratio_reached = sim.unbalanced_force_ratio();
        expanded_ = true;
      }
    }
    return false;
  }
  // Equilibrium: checked every 500 steps.
  if (report_.equilibrium_steps < sp_.max_equilibrium_steps) {
    sim.run(500);
    report_.equilibrium_steps += 500;
    report_.equilibrium_ratio_reached = sim.unbalanced_force_ratio();
    if (report_.equilibrium_ratio_reached >= sp_.equilibrium_ratio &&
        report_.equilibrium_steps < sp_.max_equilibrium_steps)
      return false;
  }
  report_.mean_stress_kpa = 1e-3 * mean_wall_stress(sim.walls());
  done_ = true;
  return true;
}

double SpecimenPreparation::fraction() const {
  if (done_) return 1.0;
  const int K = std::max(1, sp_.expansion_increments);
  if (!expanded_)
    return 0.6 *
           (std::max(0, applied_ - 1) +
            static_cast<double>(in_increment_) / static_cast<double>(sp_.steps_per_increment)) /
           K;
  return 0.6 + 0.4 * static_cast<double>(report_.equilibrium_steps) /
                   static_cast<double>(std::max<std::int64_t>(1, sp_.max_equilibrium_steps));
}

std::string SpecimenPreparation::detail() const {
  if (!expanded_)
    return fmt::format("expand {}/{}, N = {}", applied_, sp_.expansion_increments, report_.count);
  return fmt::format("equilibrate, unbalanced {:.2e}, N = {}", report_.equilibrium_ratio_reached,
                     report_.count);
}

nlohmann::json SpecimenPreparation::save() const {
  return {{"report", report_.to_json()},
          {"applied", applied_},
          {"in_increment", in_increment_},
          {"expanded", expanded_},
          {"done", done_}};
}

void SpecimenPreparation::restore(const nlohmann::json& j) {
  report_ = SpecimenReport::from_json(j.at("report"));
  applied_ = j.at("applied").get<int>();
  in_increment_ = j.at("in_increment").get<std::int64_t>();
  expanded_ = j.at("expanded").get<bool>();
  done_ = j.at("done").get<bool>();
  final_r_.clear();
}

Particles generate_specimen(const SpecimenParams& sp, const ShearBoxGeometry& box,
                            const EngineParams& engine, SpecimenReport& rep,
                            const StageCallback& progress) {
  SpecimenPreparation prep(sp, box);
  std::unique_ptr<Simulation> sim = prep.place(engine);
  while (!prep.advance(*sim))
    if (progress) progress(prep.expanded() ? "equilibrate" : "expand", prep.fraction(), *sim);
  rep = prep.report();
  return sim->particles();
}

}  // namespace gs
