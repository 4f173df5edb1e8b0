#pragma once
// Candidate contact pairs by a uniform cell grid (O(N) for bounded size ratios) with a Verlet
// skin: a pair (i, j) is a candidate when |x_j - x_i| < R_i + R_j + skin. The engine rebuilds the
// list only when particles (or walls) may have moved far enough to bring a non-candidate into
// contact. The output is sorted by (i, j) with i < j and does not depend on the thread count: each
// particle's candidates are collected independently, then concatenated in particle order.
#include <cstdint>
#include <vector>

#include "particles.hpp"
#include "wall.hpp"

namespace gs {

struct PairCandidates {
  std::vector<std::int32_t> i, j;  ///< sorted by (i, j), i < j
};

/// Grid search; `skin` [m] >= 0.
PairCandidates find_pair_candidates(const Particles& p, double skin);

/// Reference O(N^2) search with the same criterion (tests).
PairCandidates find_pair_candidates_brute_force(const Particles& p, double skin);

/// Ball-wall candidates: (particle, wall) with closest distance < R + skin, sorted by (p, w).
void find_wall_candidates(const Particles& p, const std::vector<Wall>& walls, double skin,
                          std::vector<std::int32_t>& out_p, std::vector<std::int32_t>& out_w);

/// A permutation that orders particles along rows of cells of size `cell` [m] (a space-filling
/// order that keeps neighbours close in memory). perm[new] = old.
std::vector<std::int32_t> spatial_order(const Particles& p, double cell);

}  // namespace gs
