// Determinism: the state hash after a few thousand steps of a dense, sheared packing is the same
// for 1, 2 and 4 threads and for two runs in a row (the parallel loops are race-free by
// construction; see simulation.hpp).
#include <gtest/gtest.h>
#include <omp.h>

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

std::uint64_t sheared_hash(int threads, std::int64_t steps) {
  omp_set_num_threads(threads);
  const Packed& k = packed();
  Simulation sim(k.engine, k.p, make_shear_box(k.box));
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
  return sim.state_hash();
}

TEST(Determinism, SameBitsForOneTwoAndFourThreads) {
  ASSERT_GT(packed().p.size(), 2000u);
  const std::int64_t steps = 4000;
  const std::uint64_t h1 = sheared_hash(1, steps);
  EXPECT_EQ(sheared_hash(2, steps), h1);
  EXPECT_EQ(sheared_hash(4, steps), h1);
}

TEST(Determinism, SameBitsForTwoRunsInARow) {
  const std::int64_t steps = 3000;
  EXPECT_EQ(sheared_hash(2, steps), sheared_hash(2, steps));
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
