#pragma once
// The ball-ball contact loop over a range of the sorted pair list: forces and torques scattered
// onto the particles in contact order, contact history updated, dissipation summed.
//
// Two implementations give the same bits: a scalar one (any CPU, dashpots included) and an AVX-512
// one that evaluates eight contacts per instruction (particle state read from one-cache-line
// records, transposed in registers) and scatters them in the same order. Both
// evaluate exactly the operations of `evaluate_contact` (contact_law.hpp) in the same order, and
// both sum the dissipation into eight partial sums (contact k goes to partial (k - lo) mod 8,
// the partials are added in lane order at the end), so the choice never changes a result.
#include <cstdint>

#include "contact_law.hpp"

namespace gs {

/// Pointers into the engine's arrays for one call of the contact loop.
struct PairKernelData {
  // Contact list (sorted by i, then j) and its history.
  const std::int32_t* ci = nullptr;
  const std::int32_t* cj = nullptr;
  double* fs = nullptr;      ///< shear force history [N/m]
  double* moment = nullptr;  ///< rolling moment history [N m/m]
  double* fn = nullptr;      ///< normal spring force of this step (0: not touching) [N/m]
  const double* rbar = nullptr;
  const double* inv_rbar2 = nullptr;
  // Particles.
  const double* x = nullptr;
  const double* y = nullptr;
  const double* vx = nullptr;
  const double* vy = nullptr;
  const double* w = nullptr;
  const double* r = nullptr;
  const double* inv_m = nullptr;
  /// The same particle state as records, one cache line per particle, 64-byte aligned:
  /// (x, y, r, 0, v_x, v_y, omega, 0). Read by the AVX-512 loop instead of the arrays above.
  const double* rec = nullptr;
  /// Force and torque accumulators, four per particle: (F_x [N/m], F_y [N/m], T [N m/m], 0),
  /// 32-byte aligned.
  double* acc = nullptr;
  // Dashpot parts of the force and torque (only read when the constants have dashpots).
  double* dash_fx = nullptr;
  double* dash_fy = nullptr;
  double* dash_t = nullptr;
  ContactConstants c;
  double dt = 0.0;
};

/// Dissipation of one range of contacts over this step [J/m].
struct PairEnergy {
  double slip = 0.0;
  double rolling = 0.0;
};

/// Writes the records (x, y, r, 0, v_x, v_y, omega, 0) of particles [lo, hi) into rec (8 doubles
/// per particle, 64-byte aligned, so that every record is a cache line; any lo).
void pack_particle_records(double* rec, const double* x, const double* y, const double* r,
                           const double* vx, const double* vy, const double* w, std::int64_t lo,
                           std::int64_t hi);

/// Portable implementation.
PairEnergy pair_forces_scalar(const PairKernelData& d, std::int32_t lo, std::int32_t hi);

/// True when this build has the AVX-512 implementation (built with AVX-512F/DQ enabled).
bool pair_simd_available();

/// AVX-512 implementation (no dashpots); falls back to the scalar one where unavailable.
PairEnergy pair_forces_simd(const PairKernelData& d, std::int32_t lo, std::int32_t hi);

/// The implementation the engine uses: SIMD where available and no dashpots are on.
inline PairEnergy pair_forces(const PairKernelData& d, std::int32_t lo, std::int32_t hi) {
  return (pair_simd_available() && !d.c.dashpots) ? pair_forces_simd(d, lo, hi)
                                                  : pair_forces_scalar(d, lo, hi);
}

}  // namespace gs
