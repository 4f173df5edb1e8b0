#include "simulation.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <stdexcept>

namespace gs {
namespace {

constexpr std::int64_t kBlock = 1024;  // reduction block (contacts or particles)

std::int64_t num_blocks(std::size_t n) { return (static_cast<std::int64_t>(n) + kBlock - 1) / kBlock; }

inline double sgn(double v) { return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0); }

template <class T>
void apply_perm(std::vector<T>& v, const std::vector<std::int32_t>& perm) {
  std::vector<T> out(v.size());
  for (std::size_t k = 0; k < perm.size(); ++k) out[k] = v[perm[k]];
  v.swap(out);
}

struct Fnv {
  std::uint64_t h = 1469598103934665603ull;
  void bytes(const void* data, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(data);
    for (std::size_t k = 0; k < n; ++k) {
      h ^= c[k];
      h *= 1099511628211ull;
    }
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    bytes(v.data(), v.size() * sizeof(T));
  }
};

}  // namespace

Simulation::Simulation(const EngineParams& params, Particles particles, std::vector<Wall> walls)
    : params_(params), p_(std::move(particles)), walls_(std::move(walls)) {
  if (!(params_.density > 0.0)) throw std::invalid_argument("density must be positive");
  if (!(params_.mass_scale > 0.0)) throw std::invalid_argument("mass_scale must be positive");
  set_contact_model(params_.contact);
  update_masses();
}

void Simulation::set_contact_model(const ContactModel& m) {
  params_.contact = m;
  bb_ = ContactConstants::from(m.ball_ball);
  bw_ = ContactConstants::from(m.ball_wall);
}

void Simulation::update_masses() {
  const double rho = params_.density * params_.mass_scale;
  for (std::size_t k = 0; k < p_.size(); ++k) {
    const double m = rho * std::numbers::pi * p_.r[k] * p_.r[k];
    p_.inv_m[k] = 1.0 / m;
    p_.inv_i[k] = 2.0 / (m * p_.r[k] * p_.r[k]);
  }
  const double rmin = p_.size() ? *std::min_element(p_.r.begin(), p_.r.end()) : 0.0;
  skin_ = params_.skin_fraction * rmin;
}

void Simulation::particles_changed() {
  update_masses();
  force_rebuild_ = true;
}

double Simulation::critical_time_step() const {
  const double k_t = std::max({bb_.kn, bb_.ks, bw_.kn, bw_.ks});
  const double k_s = std::max(bb_.ks, bw_.ks);
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < p_.size(); ++k) {
    const double m = 1.0 / p_.inv_m[k], inertia = 1.0 / p_.inv_i[k];
    best = std::min(best, std::sqrt(m / k_t));
    if (k_s > 0.0) best = std::min(best, std::sqrt(inertia / (k_s * p_.r[k] * p_.r[k])));
  }
  return best;
}

void Simulation::set_time_step(double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt)) throw std::invalid_argument("time step must be positive");
  dt_ = dt;
}

bool Simulation::needs_rebuild() const {
  if (force_rebuild_) return true;
  return 2.0 * acc_.disp_bound >= skin_ || acc_.disp_bound + acc_.wall_disp_bound >= skin_;
}

void Simulation::rebuild_neighbors() {
  const std::size_t n = p_.size();
  // Reorder particles along rows of cells for memory locality.
  if (n > 0) {
    const double rmax = *std::max_element(p_.r.begin(), p_.r.end());
    const std::vector<std::int32_t> perm = spatial_order(p_, 4.0 * rmax);
    bool identity = true;
    for (std::size_t k = 0; k < n && identity; ++k) identity = perm[k] == static_cast<std::int32_t>(k);
    if (!identity) {
      for (auto* v : {&p_.x, &p_.y, &p_.vx, &p_.vy, &p_.w, &p_.theta, &p_.r, &p_.inv_m, &p_.inv_i,
                      &p_.fx, &p_.fy, &p_.t})
        apply_perm(*v, perm);
      apply_perm(p_.id, perm);
      std::vector<std::int32_t> old_to_new(n);
      for (std::size_t k = 0; k < n; ++k) old_to_new[perm[k]] = static_cast<std::int32_t>(k);
      pairs_.remap(old_to_new, n);
      wcon_.remap(old_to_new, n);
    }
  }
  pairs_.rebuild(find_pair_candidates(p_, skin_), n);
  std::vector<std::int32_t> cp, cw;
  find_wall_candidates(p_, walls_, skin_, cp, cw);
  wcon_.rebuild(cp, cw, n);
  acc_.disp_bound = 0.0;
  acc_.wall_disp_bound = 0.0;
  force_rebuild_ = false;
  ++builds_;
}

void Simulation::compute_pair_forces() {
  const std::size_t nc = pairs_.size();
  const std::int64_t nb = num_blocks(nc);
  block_scratch_.assign(nb, {0.0, 0.0, 0.0});
  const double dt = dt_;
  const ContactConstants c = bb_;
  const std::int32_t* ci = pairs_.i.data();
  const std::int32_t* cj = pairs_.j.data();
  double* fs = pairs_.fs.data();
  double* mom = pairs_.moment.data();
  double* fn = pairs_.fn.data();
  double* cfx = pairs_.fx.data();
  double* cfy = pairs_.fy.data();
  double* cti = pairs_.ti.data();
  double* ctj = pairs_.tj.data();
  const double* x = p_.x.data();
  const double* y = p_.y.data();
  const double* vx = p_.vx.data();
  const double* vy = p_.vy.data();
  const double* w = p_.w.data();
  const double* r = p_.r.data();
  const double* inv_m = p_.inv_m.data();
#pragma omp parallel for schedule(static)
  for (std::int64_t b = 0; b < nb; ++b) {
    const std::int64_t lo = b * kBlock, hi = std::min<std::int64_t>(lo + kBlock, nc);
    double e_slip = 0.0, e_roll = 0.0, e_dash = 0.0;
    for (std::int64_t k = lo; k < hi; ++k) {
      const std::int32_t i = ci[k], j = cj[k];
      const double dx = x[j] - x[i], dy = y[j] - y[i];
      const double rsum = r[i] + r[j];
      const double d2 = dx * dx + dy * dy;
      if (d2 > rsum * rsum || d2 == 0.0) {
        fs[k] = 0.0;
        mom[k] = 0.0;
        fn[k] = 0.0;
        cfx[k] = 0.0;
        cfy[k] = 0.0;
        cti[k] = 0.0;
        ctj[k] = 0.0;
        continue;
      }
      const double dist = std::sqrt(d2);
      const double inv = 1.0 / dist;
      const Vec2 nrm{dx * inv, dy * inv};
      const double rbar = r[i] * r[j] / rsum;
      const double m_eff = c.dashpots ? 1.0 / (inv_m[i] + inv_m[j]) : 0.0;
      ContactHistory h{fs[k], mom[k]};
      const ContactResult res =
          evaluate_contact(c, nrm, rsum - dist, Vec2{vx[j] - vx[i], vy[j] - vy[i]}, w[i], w[j],
                           r[i], r[j], rbar, m_eff, dt, h);
      fs[k] = h.shear_force;
      mom[k] = h.moment;
      fn[k] = res.normal_force;
      cfx[k] = res.force_on_j.x;
      cfy[k] = res.force_on_j.y;
      cti[k] = res.torque_i;
      ctj[k] = res.torque_j;
      e_slip += res.slip_energy;
      e_roll += res.rolling_energy;
      e_dash += res.dashpot_energy;
    }
    block_scratch_[b] = {e_slip, e_roll, e_dash};
  }
  for (const auto& e : block_scratch_) {
    acc_.friction += e[0];
    acc_.rolling += e[1];
    acc_.dashpot += e[2];
  }
}

void Simulation::compute_wall_forces() {
  // Few contacts (the specimen's boundary): a serial loop in contact order.
  const ContactConstants c = bw_;
  const double dt = dt_;
  for (auto& wl : walls_) {
    wl.force = {0.0, 0.0};
    wl.contacts = 0;
    wl.stiffness = 0.0;
  }
  for (std::size_t k = 0; k < wcon_.size(); ++k) {
    const std::int32_t q = wcon_.p[k];
    Wall& wl = walls_[wcon_.w[k]];
    const Vec2 xq{p_.x[q], p_.y[q]};
    const Vec2 cp = closest_point_on_segment(wl.a, wl.b, xq);
    const Vec2 d = xq - cp;
    const double d2 = norm2(d);
    const double rq = p_.r[q];
    if (d2 > rq * rq || d2 == 0.0) {
      wcon_.fs[k] = wcon_.moment[k] = wcon_.fn[k] = 0.0;
      wcon_.fx[k] = wcon_.fy[k] = wcon_.t[k] = 0.0;
      continue;
    }
    const double dist = std::sqrt(d2);
    const Vec2 nrm = (1.0 / dist) * d;
    ContactHistory h{wcon_.fs[k], wcon_.moment[k]};
    const double m_eff = 1.0 / p_.inv_m[q];
    const ContactResult res = evaluate_contact(c, nrm, rq - dist, p_.velocity(q) - wl.velocity, 0.0,
                                               p_.w[q], 0.0, rq, rq, m_eff, dt, h);
    wcon_.fs[k] = h.shear_force;
    wcon_.moment[k] = h.moment;
    wcon_.fn[k] = res.normal_force;
    wcon_.fx[k] = res.force_on_j.x;
    wcon_.fy[k] = res.force_on_j.y;
    wcon_.t[k] = res.torque_j;
    acc_.friction += res.slip_energy;
    acc_.rolling += res.rolling_energy;
    acc_.dashpot += res.dashpot_energy;
    wl.force = wl.force - res.force_on_j;
    if (res.normal_force > 0.0) {
      ++wl.contacts;
      wl.stiffness += c.kn;
    }
  }
}

void Simulation::integrate() {
  const std::size_t n = p_.size();
  const std::int64_t nb = num_blocks(n);
  block_scratch_.assign(nb, {0.0, 0.0, 0.0});
  const double dt = dt_;
  const double alpha = params_.local_damping;
  const Vec2 g = params_.gravity;
  const bool gravity = g.x != 0.0 || g.y != 0.0;
  const double grav_density = params_.density * std::numbers::pi;  // gravitational mass / R^2
  const std::int32_t* i_start = pairs_.i_start.data();
  const std::int32_t* j_start = pairs_.j_start.data();
  const std::int32_t* j_index = pairs_.j_index.data();
  const std::int32_t* p_start = wcon_.p_start.data();
  const double* cfx = pairs_.fx.data();
  const double* cfy = pairs_.fy.data();
  const double* cti = pairs_.ti.data();
  const double* ctj = pairs_.tj.data();
  const double* wfx = wcon_.fx.data();
  const double* wfy = wcon_.fy.data();
  const double* wt = wcon_.t.data();
  Particles& p = p_;
#pragma omp parallel for schedule(static)
  for (std::int64_t b = 0; b < nb; ++b) {
    const std::int64_t lo = b * kBlock, hi = std::min<std::int64_t>(lo + kBlock, n);
    double e_damp = 0.0, e_grav = 0.0, v2max = 0.0;
    for (std::int64_t q = lo; q < hi; ++q) {
      double fx = 0.0, fy = 0.0, tq = 0.0;
      for (std::int32_t k = i_start[q]; k < i_start[q + 1]; ++k) {
        fx -= cfx[k];
        fy -= cfy[k];
        tq += cti[k];
      }
      for (std::int32_t s = j_start[q]; s < j_start[q + 1]; ++s) {
        const std::int32_t k = j_index[s];
        fx += cfx[k];
        fy += cfy[k];
        tq += ctj[k];
      }
      for (std::int32_t k = p_start[q]; k < p_start[q + 1]; ++k) {
        fx += wfx[k];
        fy += wfy[k];
        tq += wt[k];
      }
      double gx = 0.0, gy = 0.0;
      if (gravity) {
        const double mg = grav_density * p.r[q] * p.r[q];
        gx = mg * g.x;
        gy = mg * g.y;
        fx += gx;
        fy += gy;
      }
      p.fx[q] = fx;
      p.fy[q] = fy;
      p.t[q] = tq;
      const double vx0 = p.vx[q], vy0 = p.vy[q], w0 = p.w[q];
      const double dfx = -alpha * std::fabs(fx) * sgn(vx0);
      const double dfy = -alpha * std::fabs(fy) * sgn(vy0);
      const double dtq = -alpha * std::fabs(tq) * sgn(w0);
      const double vx1 = vx0 + (fx + dfx) * p.inv_m[q] * dt;
      const double vy1 = vy0 + (fy + dfy) * p.inv_m[q] * dt;
      const double w1 = w0 + (tq + dtq) * p.inv_i[q] * dt;
      // Work of the damping and gravity forces over the step with the mean velocity, which
      // makes the kinetic-energy balance of the centred scheme exact.
      e_damp -= (dfx * (vx0 + vx1) + dfy * (vy0 + vy1) + dtq * (w0 + w1)) * 0.5 * dt;
      e_grav += (gx * (vx0 + vx1) + gy * (vy0 + vy1)) * 0.5 * dt;
      p.vx[q] = vx1;
      p.vy[q] = vy1;
      p.w[q] = w1;
      p.x[q] += vx1 * dt;
      p.y[q] += vy1 * dt;
      p.theta[q] += w1 * dt;
      v2max = std::max(v2max, vx1 * vx1 + vy1 * vy1);
    }
    block_scratch_[b] = {e_damp, e_grav, v2max};
  }
  double v2max = 0.0;
  for (const auto& e : block_scratch_) {
    acc_.local_damping += e[0];
    acc_.gravity_work += e[1];
    v2max = std::max(v2max, e[2]);
  }
  acc_.disp_bound += std::sqrt(v2max) * dt;
}

void Simulation::step() {
  if (!(dt_ > 0.0)) throw std::logic_error("time step not set");
  if (needs_rebuild()) rebuild_neighbors();
  compute_pair_forces();
  compute_wall_forces();
  for (auto& ctl : controllers_) ctl(*this);
  integrate();
  double wv2max = 0.0;
  for (auto& wl : walls_) {
    acc_.wall_work -= dot(wl.force, wl.velocity) * dt_;
    wl.a = wl.a + dt_ * wl.velocity;
    wl.b = wl.b + dt_ * wl.velocity;
    wv2max = std::max(wv2max, norm2(wl.velocity));
  }
  acc_.wall_disp_bound += std::sqrt(wv2max) * dt_;
  time_ += dt_;
  ++step_;
}

void Simulation::run(std::int64_t steps) {
  for (std::int64_t s = 0; s < steps; ++s) step();
}

double Simulation::kinetic_energy() const {
  double e = 0.0;
  for (std::size_t k = 0; k < p_.size(); ++k) {
    e += 0.5 * (p_.vx[k] * p_.vx[k] + p_.vy[k] * p_.vy[k]) / p_.inv_m[k] +
         0.5 * p_.w[k] * p_.w[k] / p_.inv_i[k];
  }
  return e / params_.mass_scale;  // physical (unscaled) kinetic energy
}

double Simulation::strain_energy() const {
  double e = 0.0;
  const auto spring = [](const ContactConstants& c, double fn, double fs, double m, double rbar) {
    double s = 0.5 * fn * fn / c.kn + 0.5 * fs * fs / c.ks;
    if (c.rolling && rbar > 0.0) s += 0.5 * m * m / (c.ks * rbar * rbar);
    return s;
  };
  for (std::size_t k = 0; k < pairs_.size(); ++k) {
    if (pairs_.fn[k] <= 0.0) continue;
    const double ri = p_.r[pairs_.i[k]], rj = p_.r[pairs_.j[k]];
    e += spring(bb_, pairs_.fn[k], pairs_.fs[k], pairs_.moment[k], ri * rj / (ri + rj));
  }
  for (std::size_t k = 0; k < wcon_.size(); ++k) {
    if (wcon_.fn[k] <= 0.0) continue;
    e += spring(bw_, wcon_.fn[k], wcon_.fs[k], wcon_.moment[k], p_.r[wcon_.p[k]]);
  }
  return e;
}

EnergyBudget Simulation::energy() const {
  EnergyBudget e;
  e.kinetic = kinetic_energy();
  e.strain = strain_energy();
  e.friction = acc_.friction;
  e.rolling = acc_.rolling;
  e.local_damping = acc_.local_damping;
  e.dashpot = acc_.dashpot;
  e.wall_work = acc_.wall_work;
  e.gravity_work = acc_.gravity_work;
  return e;
}

double Simulation::unbalanced_force_ratio() const {
  double fsum = 0.0, csum = 0.0;
  std::size_t nc = 0;
  for (std::size_t k = 0; k < p_.size(); ++k) fsum += std::hypot(p_.fx[k], p_.fy[k]);
  for (std::size_t k = 0; k < pairs_.size(); ++k) {
    if (pairs_.fn[k] <= 0.0) continue;
    csum += std::hypot(pairs_.fx[k], pairs_.fy[k]);
    ++nc;
  }
  for (std::size_t k = 0; k < wcon_.size(); ++k) {
    if (wcon_.fn[k] <= 0.0) continue;
    csum += std::hypot(wcon_.fx[k], wcon_.fy[k]);
    ++nc;
  }
  if (nc == 0 || p_.size() == 0) return 0.0;
  return (fsum / static_cast<double>(p_.size())) / (csum / static_cast<double>(nc));
}

std::uint64_t Simulation::state_hash() const {
  Fnv f;
  for (const auto* v : {&p_.x, &p_.y, &p_.vx, &p_.vy, &p_.w, &p_.theta, &p_.r}) f.vec(*v);
  f.vec(p_.id);
  f.vec(pairs_.i);
  f.vec(pairs_.j);
  f.vec(pairs_.fs);
  f.vec(pairs_.moment);
  f.vec(wcon_.p);
  f.vec(wcon_.w);
  f.vec(wcon_.fs);
  f.vec(wcon_.moment);
  for (const auto& wl : walls_) {
    f.bytes(&wl.a, sizeof(Vec2));
    f.bytes(&wl.b, sizeof(Vec2));
    f.bytes(&wl.velocity, sizeof(Vec2));
  }
  f.bytes(&time_, sizeof(time_));
  return f.h;
}

std::vector<std::int32_t> Simulation::index_by_id() const {
  std::int64_t max_id = -1;
  for (auto i : p_.id) max_id = std::max(max_id, i);
  std::vector<std::int32_t> out(static_cast<std::size_t>(max_id + 1), -1);
  for (std::size_t k = 0; k < p_.size(); ++k) out[p_.id[k]] = static_cast<std::int32_t>(k);
  return out;
}

}  // namespace gs
