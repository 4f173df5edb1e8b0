#pragma once
// Candidate contacts and their history, in structure-of-arrays form.
//
// Ball-ball pairs are kept sorted by (i, j), i < j, so that
//  - the history of a pair is carried over a rebuild by a linear merge of two sorted lists,
//  - the contacts in which particle p is `i` form one contiguous range [i_start[p], i_start[p+1]),
//    which lets the engine hand out contacts by bands of particles (see simulation.hpp).
#include <cstdint>
#include <vector>

#include "contact_law.hpp"
#include "neighbor_search.hpp"

namespace gs {

struct PairContacts {
  std::vector<std::int32_t> i, j;  ///< particle indices, i < j, sorted (see partition_touching)
  std::vector<double> fs, moment;  ///< history: shear force [N/m], rolling moment [N m/m]
  std::vector<double> fn;          ///< normal spring force of the last step (0: not touching)
  // Derived from the radii at each rebuild (radii only change with a rebuild):
  std::vector<double> rbar;           ///< rolling radius R_i R_j / (R_i + R_j) [m]
  std::vector<double> inv_rbar2;      ///< 1 / rbar^2 [1/m^2]
  std::vector<std::int32_t> i_start;  ///< contacts with i == p: [i_start[p], i_start[p+1])

  std::size_t size() const { return i.size(); }

  /// Replaces the list by `cand`, keeping the history of pairs present in both.
  void rebuild(const PairCandidates& cand, std::size_t num_particles);

  /// Renames particles after a reorder (old_to_new[old] = new) and restores the (i, j) order.
  void remap(const std::vector<std::int32_t>& old_to_new, std::size_t num_particles);

  /// Rebuilds the band index after the arrays were set directly (checkpoint restore).
  void reindex(std::size_t num_particles) { index(num_particles); }

  /// Puts, within each band of `band` particles, the contacts that touched in the last step
  /// (fn > 0) before the open ones (the contact loop then skips groups of open contacts early).
  /// The list is no longer in (i, j) order; rebuild and remap restore it first.
  void partition_touching(std::size_t band, std::size_t num_particles);

  /// Recomputes rbar and inv_rbar2 from the particle radii.
  void update_radii(const std::vector<double>& r);

  /// Number of pairs touching in the last step.
  std::size_t touching() const;

 private:
  void index(std::size_t num_particles);
  void restore_order(std::size_t num_particles);
  void apply(const std::vector<std::size_t>& order);
  bool in_pair_order() const;
};

struct WallContacts {
  std::vector<std::int32_t> p, w;  ///< particle and wall, sorted by (p, w)
  std::vector<double> fs, moment;  ///< history
  std::vector<double> fn;          ///< normal spring force of the last step

  std::size_t size() const { return p.size(); }
  void rebuild(const std::vector<std::int32_t>& cp, const std::vector<std::int32_t>& cw);
  void remap(const std::vector<std::int32_t>& old_to_new);
};

}  // namespace gs
