// Neighbour search against the brute-force N^2 search on random polydisperse packings, and
// contact-history bookkeeping across rebuilds and reorders.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "contact_list.hpp"
#include "neighbor_search.hpp"
#include "simulation.hpp"

namespace gs {
namespace {

Particles random_disks(std::size_t n, double rmin, double rmax, double w, double h, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(0.0, w), uy(0.0, h), ur(rmin, rmax);
  Particles p;
  for (std::size_t k = 0; k < n; ++k) p.push_back(ux(rng), uy(rng), ur(rng));
  return p;
}

TEST(NeighborSearch, MatchesBruteForceOnPolydisperseRandomPackings) {
  // Size ratios 1 (mono), 2 (the fine and coarse sands) and 7.5 (sample 3), dense and loose.
  struct Case {
    double rmin, rmax, w, h, skin;
    std::size_t n;
  };
  const Case cases[] = {{1e-4, 1e-4, 0.01, 0.01, 1e-5, 1500},
                        {0.875e-4, 1.75e-4, 0.01, 0.005, 2e-5, 2500},
                        {0.335e-4, 2.5e-4, 0.01, 0.01, 5e-6, 3000},
                        {1e-4, 2e-4, 0.05, 0.002, 0.0, 800}};
  unsigned seed = 1;
  for (const auto& c : cases) {
    const Particles p = random_disks(c.n, c.rmin, c.rmax, c.w, c.h, seed++);
    const PairCandidates grid = find_pair_candidates(p, c.skin);
    const PairCandidates brute = find_pair_candidates_brute_force(p, c.skin);
    ASSERT_GT(brute.i.size(), c.n / 4) << "the packing should have many candidate pairs";
    EXPECT_EQ(grid.i, brute.i);
    EXPECT_EQ(grid.j, brute.j);
  }
}

TEST(NeighborSearch, SpatialOrderIsAPermutation) {
  const Particles p = random_disks(2000, 1e-4, 2e-4, 0.02, 0.01, 7);
  std::vector<std::int32_t> perm = spatial_order(p, 8e-4);
  std::sort(perm.begin(), perm.end());
  for (std::size_t k = 0; k < perm.size(); ++k) ASSERT_EQ(perm[k], static_cast<std::int32_t>(k));
}

TEST(ContactList, HistorySurvivesRebuildAndReorder) {
  Particles p = random_disks(600, 1e-4, 2e-4, 0.006, 0.006, 11);
  PairContacts pc;
  pc.rebuild(find_pair_candidates(p, 5e-5), p.size());
  ASSERT_GT(pc.size(), 100u);
  // Tag each pair's history with a function of the (stable) particle ids.
  auto tag = [&](std::int64_t a, std::int64_t b) { return static_cast<double>(a * 100000 + b); };
  for (std::size_t k = 0; k < pc.size(); ++k) {
    pc.fs[k] = tag(p.id[pc.i[k]], p.id[pc.j[k]]);
    pc.moment[k] = 1.0;  // +M on the lower id
  }
  // Reorder by a random permutation, then rebuild with a smaller skin.
  std::vector<std::int32_t> perm(p.size());
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), std::mt19937(3));
  Particles q = p;
  for (std::size_t k = 0; k < p.size(); ++k) {
    q.x[k] = p.x[perm[k]];
    q.y[k] = p.y[perm[k]];
    q.r[k] = p.r[perm[k]];
    q.id[k] = p.id[perm[k]];
  }
  std::vector<std::int32_t> old_to_new(p.size());
  for (std::size_t k = 0; k < p.size(); ++k) old_to_new[perm[k]] = static_cast<std::int32_t>(k);
  pc.remap(old_to_new, q.size());
  pc.rebuild(find_pair_candidates(q, 2e-5), q.size());
  std::size_t checked = 0;
  for (std::size_t k = 0; k < pc.size(); ++k) {
    const std::int64_t a = q.id[pc.i[k]], b = q.id[pc.j[k]];
    ASSERT_LT(pc.i[k], pc.j[k]);
    EXPECT_EQ(pc.fs[k], tag(std::min(a, b), std::max(a, b)));
    EXPECT_EQ(pc.moment[k], a < b ? 1.0 : -1.0);
    ++checked;
  }
  EXPECT_GT(checked, 50u);
  // Band index: the contacts of particle r as i are [i_start[r], i_start[r+1]).
  for (std::size_t r = 0; r < q.size(); ++r)
    for (auto k = pc.i_start[r]; k < pc.i_start[r + 1]; ++k)
      ASSERT_EQ(pc.i[k], static_cast<std::int32_t>(r));
  EXPECT_EQ(pc.i_start.back(), static_cast<std::int32_t>(pc.size()));
}

}  // namespace
}  // namespace gs
