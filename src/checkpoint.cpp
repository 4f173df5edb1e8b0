#include "checkpoint.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace gs {
namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep)) out.push_back(item);
  return out;
}

bool all_finite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

}  // namespace

void save_simulation(H5File& f, const std::string& g, const Simulation& sim) {
  f.group(g);
  const Particles& p = sim.particles();
  f.group(g + "/particles");
  const std::string pp = g + "/particles/";
  f.write(pp + "id", p.id);
  f.write(pp + "x", p.x);
  f.write(pp + "y", p.y);
  f.write(pp + "vx", p.vx);
  f.write(pp + "vy", p.vy);
  f.write(pp + "w", p.w);
  f.write(pp + "theta", p.theta);
  f.write(pp + "r", p.r);
  f.write(pp + "fx", p.fx);
  f.write(pp + "fy", p.fy);
  f.write(pp + "t", p.t);

  const PairContacts& c = sim.pair_contacts();
  f.group(g + "/pairs");
  f.write(g + "/pairs/i", c.i);
  f.write(g + "/pairs/j", c.j);
  f.write(g + "/pairs/fs", c.fs);
  f.write(g + "/pairs/moment", c.moment);
  f.write(g + "/pairs/fn", c.fn);
  const WallContacts& wc = sim.wall_contacts();
  f.group(g + "/wall_contacts");
  f.write(g + "/wall_contacts/p", wc.p);
  f.write(g + "/wall_contacts/w", wc.w);
  f.write(g + "/wall_contacts/fs", wc.fs);
  f.write(g + "/wall_contacts/moment", wc.moment);
  f.write(g + "/wall_contacts/fn", wc.fn);

  f.group(g + "/walls");
  std::vector<double> geo, force;
  std::vector<std::int64_t> contacts;
  std::string names;
  for (const Wall& w : sim.walls()) {
    geo.insert(geo.end(), {w.a.x, w.a.y, w.b.x, w.b.y, w.velocity.x, w.velocity.y});
    force.insert(force.end(), {w.force.x, w.force.y, w.stiffness});
    contacts.push_back(w.contacts);
    names += (names.empty() ? "" : ",") + w.name;
  }
  f.write(g + "/walls/geometry", geo, 6);
  f.write(g + "/walls/force", force, 3);
  f.write(g + "/walls/contacts", contacts);
  f.attr(g + "/walls", "names", names);

  const auto& a = const_cast<Simulation&>(sim).accumulators();
  f.write(g + "/energy", std::vector<double>{a.friction, a.rolling, a.local_damping, a.dashpot,
                                             a.wall_work, a.gravity_work});
  const Simulation::NeighborState ns = sim.neighbor_state();
  f.group(g + "/neighbors");
  f.write(g + "/neighbors/x_ref", ns.x_ref);
  f.write(g + "/neighbors/y_ref", ns.y_ref);
  std::vector<double> wr;
  for (const Vec2& v : ns.wall_ref) wr.insert(wr.end(), {v.x, v.y});
  f.write(g + "/neighbors/wall_ref", wr, 2);
  f.write(g + "/neighbors/scalars", std::vector<double>{ns.max_disp2, ns.wall_particle_disp});
  f.write(g + "/neighbors/counters",
          std::vector<std::int64_t>{static_cast<std::int64_t>(ns.band), ns.builds_since_reorder,
                                    ns.builds, ns.force_rebuild ? 1 : 0});
  f.attr(g, "time", sim.time());
  f.attr(g, "step", static_cast<std::int64_t>(sim.step_count()));
  f.attr(g, "dt", sim.time_step());
}

Particles load_particles(const H5File& f, const std::string& g) {
  Particles p;
  const std::string pp = g + "/particles/";
  p.id = f.read_int64(pp + "id");
  p.x = f.read_doubles(pp + "x");
  p.y = f.read_doubles(pp + "y");
  p.vx = f.read_doubles(pp + "vx");
  p.vy = f.read_doubles(pp + "vy");
  p.w = f.read_doubles(pp + "w");
  p.theta = f.read_doubles(pp + "theta");
  p.r = f.read_doubles(pp + "r");
  p.fx = f.read_doubles(pp + "fx");
  p.fy = f.read_doubles(pp + "fy");
  p.t = f.read_doubles(pp + "t");
  // A damaged file must not make a state the engine would index out of bounds: the same count
  // everywhere, ids a permutation of 0..n-1, finite values, positive radii.
  const std::size_t n = p.id.size();
  for (const auto* v : {&p.x, &p.y, &p.vx, &p.vy, &p.w, &p.theta, &p.r, &p.fx, &p.fy, &p.t}) {
    if (v->size() != n) f.damaged(g + "/particles: datasets of different lengths");
    if (!all_finite(*v)) f.damaged(g + "/particles: a value that is not a finite number");
  }
  std::vector<char> seen(n, 0);
  for (const std::int64_t id : p.id) {
    if (id < 0 || static_cast<std::uint64_t>(id) >= n || seen[static_cast<std::size_t>(id)])
      f.damaged(g + "/particles/id: not a permutation of 0..n-1");
    seen[static_cast<std::size_t>(id)] = 1;
  }
  for (const double r : p.r)
    if (!(r > 0.0)) f.damaged(g + "/particles/r: a radius that is not > 0");
  p.inv_m.assign(p.x.size(), 0.0);
  p.inv_i.assign(p.x.size(), 0.0);
  return p;
}

std::vector<Wall> load_walls(const H5File& f, const std::string& g) {
  const std::vector<double> geo = f.read_doubles(g + "/walls/geometry");
  const std::vector<double> force = f.read_doubles(g + "/walls/force");
  const std::vector<std::int64_t> contacts = f.read_int64(g + "/walls/contacts");
  const std::vector<std::string> names = split(f.attr_string(g + "/walls", "names"), ',');
  std::vector<Wall> walls(contacts.size());
  if (geo.size() != 6 * walls.size() || force.size() != 3 * walls.size() ||
      names.size() != walls.size() || !all_finite(geo) || !all_finite(force))
    f.damaged(g + "/walls: inconsistent wall records");
  for (std::size_t k = 0; k < walls.size(); ++k) {
    Wall& w = walls[k];
    w.name = names[k];
    w.a = {geo[6 * k], geo[6 * k + 1]};
    w.b = {geo[6 * k + 2], geo[6 * k + 3]};
    w.velocity = {geo[6 * k + 4], geo[6 * k + 5]};
    w.force = {force[3 * k], force[3 * k + 1]};
    w.stiffness = force[3 * k + 2];
    w.contacts = static_cast<int>(contacts[k]);
  }
  return walls;
}

void restore_simulation(const H5File& f, const std::string& g, Simulation& sim) {
  PairContacts& c = sim.mutable_pair_contacts();
  c.i = f.read_int32(g + "/pairs/i");
  c.j = f.read_int32(g + "/pairs/j");
  c.fs = f.read_doubles(g + "/pairs/fs");
  c.moment = f.read_doubles(g + "/pairs/moment");
  c.fn = f.read_doubles(g + "/pairs/fn");
  WallContacts& wc = sim.mutable_wall_contacts();
  wc.p = f.read_int32(g + "/wall_contacts/p");
  wc.w = f.read_int32(g + "/wall_contacts/w");
  wc.fs = f.read_doubles(g + "/wall_contacts/fs");
  wc.moment = f.read_doubles(g + "/wall_contacts/moment");
  wc.fn = f.read_doubles(g + "/wall_contacts/fn");
  const std::vector<double> e = f.read_doubles(g + "/energy");
  // Contacts name particles and walls by index: all in range, pairs i < j within a band of each
  // other and grouped by band, as the engine lays them out (see contact_list.hpp).
  const std::size_t n = sim.particles().size(), nw = sim.walls().size();
  const std::vector<std::int64_t> cn = f.read_int64(g + "/neighbors/counters");
  if (cn.size() != 4 || cn[0] < 1) f.damaged(g + "/neighbors/counters: bad neighbour record");
  const auto band = static_cast<std::uint64_t>(cn[0]);
  const std::size_t m = c.i.size();
  if (c.j.size() != m || c.fs.size() != m || c.moment.size() != m || c.fn.size() != m ||
      !all_finite(c.fs) || !all_finite(c.moment) || !all_finite(c.fn))
    f.damaged(g + "/pairs: inconsistent contact records");
  for (std::size_t k = 0; k < m; ++k) {
    const std::int64_t i = c.i[k], j = c.j[k];
    if (i < 0 || j <= i || static_cast<std::uint64_t>(j) >= n ||
        static_cast<std::uint64_t>(j - i) >= band ||
        (k > 0 &&
         static_cast<std::uint64_t>(i) / band < static_cast<std::uint64_t>(c.i[k - 1]) / band))
      f.damaged(g + "/pairs: a contact between particles that do not exist or out of its band");
  }
  const std::size_t mw = wc.p.size();
  if (wc.w.size() != mw || wc.fs.size() != mw || wc.moment.size() != mw || wc.fn.size() != mw ||
      !all_finite(wc.fs) || !all_finite(wc.moment) || !all_finite(wc.fn))
    f.damaged(g + "/wall_contacts: inconsistent contact records");
  for (std::size_t k = 0; k < mw; ++k)
    if (wc.p[k] < 0 || static_cast<std::size_t>(wc.p[k]) >= n || wc.w[k] < 0 ||
        static_cast<std::size_t>(wc.w[k]) >= nw)
      f.damaged(g + "/wall_contacts: a contact with a particle or wall that does not exist");
  if (e.size() != 6 || !all_finite(e)) f.damaged(g + "/energy: bad energy record");
  auto& a = sim.accumulators();
  a.friction = e[0];
  a.rolling = e[1];
  a.local_damping = e[2];
  a.dashpot = e[3];
  a.wall_work = e[4];
  a.gravity_work = e[5];
  Simulation::NeighborState ns;
  ns.x_ref = f.read_doubles(g + "/neighbors/x_ref");
  ns.y_ref = f.read_doubles(g + "/neighbors/y_ref");
  const std::vector<double> wr = f.read_doubles(g + "/neighbors/wall_ref");
  for (std::size_t k = 0; k + 1 < wr.size(); k += 2) ns.wall_ref.push_back({wr[k], wr[k + 1]});
  const std::vector<double> sc = f.read_doubles(g + "/neighbors/scalars");
  // Reference positions of every particle, or none before the first build (which a forced
  // rebuild then makes, before anything reads them).
  const bool refs = (ns.x_ref.size() == n && ns.y_ref.size() == n) ||
                    (ns.x_ref.empty() && ns.y_ref.empty() && cn[3] != 0);
  if (sc.size() != 2 || !all_finite(sc) || !refs || !all_finite(ns.x_ref) ||
      !all_finite(ns.y_ref) || wr.size() % 2 != 0 || !all_finite(wr))
    f.damaged(g + "/neighbors: bad neighbour record");
  ns.max_disp2 = sc[0];
  ns.wall_particle_disp = sc[1];
  ns.band = static_cast<std::size_t>(cn[0]);
  ns.builds_since_reorder = cn[1];
  ns.builds = cn[2];
  ns.force_rebuild = cn[3] != 0;
  sim.restore_neighbor_state(ns);
  const double dt = f.attr_double(g, "dt");
  if (!(dt > 0.0) || !std::isfinite(dt)) f.damaged(g + "@dt: not a time step");
  sim.set_time_step(dt);
  sim.set_clock(f.attr_double(g, "time"), f.attr_int(g, "step"));
}

}  // namespace gs
