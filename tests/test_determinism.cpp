// Determinism: the state hash after a few thousand steps of a dense, sheared packing is the same
// for 1, 2 and 4 threads and for two runs in a row (the parallel loops are race-free by
// construction; see simulation.hpp).
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <utility>

#include "neighbor_search.hpp"
#include "shear_box.hpp"
#include "specimen.hpp"

namespace gs {
namespace {

struct Packed {
  Particles p;
  ShearBoxGeometry box;
  EngineParams engine;
};

// A small dense specimen (about 2,650 disks of the fine sand in a 15 x 10 mm box: about ten
// bands, so that each parallel phase has several).
const Packed& packed() {
  static const Packed k = [] {
    Packed q;
    q.box.length = 0.015;
    q.box.height = 0.010;
    q.engine.contact.ball_ball.rolling_friction = 0.3;
    SpecimenParams sp;
    sp.gradation.diameter_mm = {0.175, 0.35};
    sp.gradation.passing_pct = {0.0, 100.0};
    sp.seed = 7;
    sp.steps_per_increment = 600;
    sp.max_equilibrium_steps = 2000;
    SpecimenReport rep;
    omp_set_num_threads(2);
    q.p = generate_specimen(sp, q.box, q.engine, rep);
    return q;
  }();
  return k;
}

struct Sheared {
  std::uint64_t hash = 0;
  double platen_force = 0.0;  // [N/m]
  EnergyBudget energy;
};

Sheared shear(int threads, std::int64_t steps, bool fused = true) {
  omp_set_num_threads(threads);
  const Packed& k = packed();
  EngineParams engine = k.engine;
  engine.fused_step = fused;
  Simulation sim(engine, k.p, make_shear_box(k.box));
  sim.set_time_step(0.3 * sim.critical_time_step());
  PlatenServo servo;
  servo.target_force = 150e3 * k.box.length;
  sim.add_controller(servo);
  // Shear 50x faster than the paper so that contacts open, close and slide within the test.
  set_upper_box_velocity(sim.walls(), 0.25);
  sim.run(steps);
  EXPECT_GT(sim.neighbor_builds(), 2) << "the test should cross several neighbour rebuilds";
  EXPECT_GT(sim.pair_contacts().touching(), k.p.size()) << "a dense packing";
  EXPECT_GE(k.p.size() / sim.band_size(), 6u) << "several bands per parallel phase";
  return {sim.state_hash(), sim.walls()[kTopPlaten].force.y, sim.energy()};
}

std::uint64_t sheared_hash(int threads, std::int64_t steps) {
  return shear(threads, steps).hash;
}

TEST(Determinism, SameBitsForOneTwoAndFourThreads) {
  ASSERT_GT(packed().p.size(), 2000u);
  const std::int64_t steps = 4000;
  const std::uint64_t h1 = sheared_hash(1, steps);
  EXPECT_EQ(sheared_hash(2, steps), h1);
  EXPECT_EQ(sheared_hash(3, steps), h1);  // runs of unequal length
  EXPECT_EQ(sheared_hash(4, steps), h1);
}

// The fused band pass (contacts, walls and integration band by band) against the three passes
// over all particles: the same operations on every particle in the same order, so the same
// trajectory and wall forces bit for bit; only the energy sums are grouped differently (by band
// instead of by block of 1,024 particles), so they agree to rounding (1e-12 relative).
TEST(Determinism, FusedBandPassGivesTheBitsOfThreePasses) {
  const std::int64_t steps = 3000;
  const Sheared three = shear(1, steps, false);
  for (const int threads : {1, 2}) {
    const Sheared fused = shear(threads, steps, true);
    EXPECT_EQ(fused.hash, three.hash) << threads << " threads";
    EXPECT_EQ(fused.platen_force, three.platen_force) << threads << " threads";
    const auto near = [](double a, double b) {
      return std::fabs(a - b) <= 1e-12 * std::max(std::fabs(a), std::fabs(b));
    };
    EXPECT_TRUE(near(fused.energy.friction, three.energy.friction))
        << fused.energy.friction << " vs " << three.energy.friction;
    EXPECT_TRUE(near(fused.energy.rolling, three.energy.rolling));
    EXPECT_TRUE(near(fused.energy.local_damping, three.energy.local_damping));
    EXPECT_TRUE(near(fused.energy.wall_work, three.energy.wall_work));
    EXPECT_GT(fused.energy.friction, 0.0);
    EXPECT_GT(fused.energy.local_damping, 0.0);
  }
}

TEST(Determinism, SameBitsForTwoRunsInARow) {
  const std::int64_t steps = 3000;
  EXPECT_EQ(sheared_hash(2, steps), sheared_hash(2, steps));
}

// An empty box (no particles yet) steps like any other: the walls move, nothing else happens,
// on one thread and on several (the band pass has no bands to sweep there).
TEST(Engine, StepsWithoutParticles) {
  for (const int threads : {1, 2}) {
    omp_set_num_threads(threads);
    Wall w;
    w.name = "platen";
    w.a = {0.0, 0.01};
    w.b = {0.02, 0.01};
    w.velocity = {0.0, -0.5};
    Simulation sim(EngineParams{}, Particles{}, {w});
    sim.set_time_step(1e-6);
    sim.run(10);
    sim.step();
    EXPECT_EQ(sim.step_count(), 11) << threads << " threads";
    EXPECT_NEAR(sim.walls()[0].a.y, 0.01 - 11 * 0.5e-6, 1e-15) << threads << " threads";
    EXPECT_EQ(sim.walls()[0].force.y, 0.0);
    EXPECT_EQ(sim.energy().work(), 0.0);
  }
}

TEST(NeighborLists, NoTouchingPairOrWallContactIsEverMissing) {
  // The Verlet criteria (half the skin for pairs, particle + wall travel for the wall list) must
  // keep every touching pair and every touching ball-wall contact in the lists: checked against a
  // brute-force search every 25 steps of a fast shear with the servo on.
  omp_set_num_threads(2);
  const Packed& k = packed();
  EngineParams e = k.engine;
  e.skin_fraction = 0.05;  // a thin skin: many rebuilds of both lists
  Simulation sim(e, k.p, make_shear_box(k.box));
  sim.set_time_step(0.3 * sim.critical_time_step());
  PlatenServo servo;
  servo.target_force = 150e3 * k.box.length;
  sim.add_controller(servo);
  set_upper_box_velocity(sim.walls(), 0.25);
  std::size_t checked_pairs = 0, checked_walls = 0;
  for (int round = 0; round < 120; ++round) {
    sim.run(25);
    const Particles& p = sim.particles();
    const PairCandidates touching = find_pair_candidates_brute_force(p, 0.0);
    const PairContacts& pc = sim.pair_contacts();
    std::set<std::pair<std::int32_t, std::int32_t>> listed;
    for (std::size_t q = 0; q < pc.size(); ++q) listed.insert({pc.i[q], pc.j[q]});
    for (std::size_t q = 0; q < touching.i.size(); ++q) {
      ASSERT_TRUE(listed.count({touching.i[q], touching.j[q]}))
          << "pair missing at step " << sim.step_count();
      ++checked_pairs;
    }
    std::vector<std::int32_t> wp, ww;
    find_wall_candidates(p, sim.walls(), 0.0, wp, ww);
    const WallContacts& wc = sim.wall_contacts();
    std::set<std::pair<std::int32_t, std::int32_t>> wlisted;
    for (std::size_t q = 0; q < wc.size(); ++q) wlisted.insert({wc.p[q], wc.w[q]});
    for (std::size_t q = 0; q < wp.size(); ++q) {
      ASSERT_TRUE(wlisted.count({wp[q], ww[q]}))
          << "wall contact missing at step " << sim.step_count();
      ++checked_walls;
    }
  }
  EXPECT_GT(sim.neighbor_builds(), 5);
  EXPECT_GT(checked_pairs, 100000u);
  EXPECT_GT(checked_walls, 5000u);
}

TEST(Determinism, SpecimenSameSeedSameBitsDifferentSeedDiffers) {
  SpecimenParams sp;
  sp.gradation.diameter_mm = {0.35, 0.7};
  sp.gradation.passing_pct = {0.0, 100.0};
  ShearBoxGeometry box;
  box.length = 0.01;
  box.height = 0.006;
  SpecimenReport r1, r2, r3;
  std::vector<double> f1, f2, f3;
  sp.seed = 3;
  const Particles a = place_disks(sp, box, r1, f1);
  const Particles b = place_disks(sp, box, r2, f2);
  sp.seed = 4;
  const Particles c = place_disks(sp, box, r3, f3);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(f1, f2);
  EXPECT_NE(a.x, c.x);
}

}  // namespace
}  // namespace gs
