#pragma once
// The DEM engine: disks and walls, one time step at a time (SPEC sections 1-3).
//
// One step, in order:
//   1. neighbour lists are rebuilt if some particle or wall may have moved by more than the skin
//      allows (a conservative bound from the largest speed of every step);
//   2. every candidate contact is evaluated independently (parallel, per-contact results);
//   3. wall resultants are summed serially in contact order; controllers (servo) update the wall
//      velocities from them;
//   4. per particle, in parallel: gather the contact results in a fixed order, add gravity,
//      apply local damping and the centred (leapfrog) update of PFC;
//   5. walls translate.
// Reductions (energies, largest speed) are summed over fixed blocks of contacts or particles and
// then over the blocks in order, so results are bitwise identical for any thread count.
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "contact_list.hpp"
#include "contact_params.hpp"
#include "particles.hpp"
#include "wall.hpp"

namespace gs {

struct EngineParams {
  double density = 2670.0;      ///< rho [kg/m^3]
  ContactModel contact{};       ///< ball-ball and ball-wall contact parameters
  double local_damping = 0.7;   ///< alpha, Cundall's local damping coefficient [-]
  Vec2 gravity{0.0, 0.0};       ///< g [m/s^2]
  double mass_scale = 1.0;      ///< inertial mass multiplier (1: none; explicit, recorded option)
  double skin_fraction = 0.2;   ///< Verlet skin as a fraction of the smallest radius [-]
};

/// Cumulative energy terms [J per m thickness]. `kinetic` and `strain` are states; the others are
/// accumulated from the start of the run.
struct EnergyBudget {
  double kinetic = 0.0;       ///< translational + rotational kinetic energy
  double strain = 0.0;        ///< stored in normal, shear and rolling springs
  double friction = 0.0;      ///< dissipated by Coulomb slip
  double rolling = 0.0;       ///< dissipated by rolling slip
  double local_damping = 0.0; ///< dissipated by local damping
  double dashpot = 0.0;       ///< dissipated by viscous dashpots
  double wall_work = 0.0;     ///< work done on the particles by the walls
  double gravity_work = 0.0;  ///< work done on the particles by gravity
  double damping() const { return local_damping + dashpot; }
  double work() const { return wall_work + gravity_work; }
};

class Simulation {
 public:
  using Controller = std::function<void(Simulation&)>;

  Simulation(const EngineParams& params, Particles particles, std::vector<Wall> walls);

  // --- time step -------------------------------------------------------------------------------
  /// sqrt(m/k) and sqrt(I/k_rot) minimised over all particles for one contact of the stiffest
  /// family: min_p min( sqrt(m_p / max(k_n, k_s)), sqrt(I_p / (k_s R_p^2)) ) [s]. The automatic
  /// step is `safety` times this value (inertial masses, i.e. after mass scaling).
  double critical_time_step() const;
  void set_time_step(double dt);
  double time_step() const { return dt_; }

  // --- running ---------------------------------------------------------------------------------
  void step();
  void run(std::int64_t steps);
  /// Called every step after the forces are known and before the walls move (servo control).
  void add_controller(Controller c) { controllers_.push_back(std::move(c)); }
  void clear_controllers() { controllers_.clear(); }

  // --- state -----------------------------------------------------------------------------------
  Particles& particles() { return p_; }
  const Particles& particles() const { return p_; }
  std::vector<Wall>& walls() { return walls_; }
  const std::vector<Wall>& walls() const { return walls_; }
  const PairContacts& pair_contacts() const { return pairs_; }
  const WallContacts& wall_contacts() const { return wcon_; }
  const EngineParams& params() const { return params_; }
  double time() const { return time_; }
  std::int64_t step_count() const { return step_; }
  std::int64_t neighbor_builds() const { return builds_; }
  double skin() const { return skin_; }

  /// Call after changing radii, adding particles or changing the density: recomputes masses and
  /// rebuilds the neighbour lists before the next step.
  void particles_changed();
  /// Replaces the contact parameters (takes effect at the next step; history is kept).
  void set_contact_model(const ContactModel& m);
  void set_local_damping(double alpha) { params_.local_damping = alpha; }

  EnergyBudget energy() const;
  double kinetic_energy() const;
  double strain_energy() const;
  /// Mean |net force| over particles / mean |contact force| over touching contacts.
  double unbalanced_force_ratio() const;
  /// 64-bit FNV-1a hash of positions, velocities, rotations and contact history.
  std::uint64_t state_hash() const;
  /// Particle index by id (ids are stable, indices change when the engine reorders).
  std::vector<std::int32_t> index_by_id() const;

  // --- checkpoint support: raw access to the accumulators ----------------------------------------
  struct Accumulators {
    double friction = 0, rolling = 0, local_damping = 0, dashpot = 0, wall_work = 0,
           gravity_work = 0;
    double disp_bound = 0;       ///< particle travel bound since the last neighbour build [m]
    double wall_disp_bound = 0;  ///< wall travel bound since the last build [m]
  };
  Accumulators& accumulators() { return acc_; }
  PairContacts& mutable_pair_contacts() { return pairs_; }
  WallContacts& mutable_wall_contacts() { return wcon_; }
  void set_clock(double time, std::int64_t step) {
    time_ = time;
    step_ = step;
  }
  /// Rebuilds the neighbour lists now (keeping history).
  void rebuild_neighbors();

 private:
  void update_masses();
  bool needs_rebuild() const;
  void compute_pair_forces();
  void compute_wall_forces();
  void integrate();

  EngineParams params_;
  ContactConstants bb_, bw_;
  Particles p_;
  std::vector<Wall> walls_;
  PairContacts pairs_;
  WallContacts wcon_;
  std::vector<Controller> controllers_;
  double dt_ = 0.0;
  double time_ = 0.0;
  std::int64_t step_ = 0;
  std::int64_t builds_ = 0;
  double skin_ = 0.0;
  bool force_rebuild_ = true;
  Accumulators acc_;
  std::vector<std::array<double, 3>> block_scratch_;
};

}  // namespace gs
