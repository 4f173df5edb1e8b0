#pragma once
// The DEM engine: disks and walls, one time step at a time (SPEC sections 1-3).
//
// One step, in order:
//   1. the ball-ball list is rebuilt if some particle moved by more than half the skin since the
//      last build; the ball-wall list (wider skin) if a particle and a wall together moved by
//      more than its skin;
//   2. ball-ball contacts are evaluated band by band and their forces added to both particles'
//      accumulators (one set for the even bands, one for the odd);
//   3. ball-wall contacts likewise, per block of particles, into the even set; the wall resultants
//      are summed and the controllers (servo) set the wall velocities from them;
//   4. per particle, in parallel: the two accumulator sets added (and cleared), gravity, local
//      damping and the centred (leapfrog) update of PFC;
//   5. walls translate.
//
// Race-free and deterministic by construction. Particles are kept in a spatial order and cut into
// bands of B consecutive indices, B chosen at each rebuild (from the data, never from the thread
// count) so that every contact joins a particle of band b (its i) to one of band b or b + 1.
// Contacts are handed out by the band of their i; even bands write one set of accumulators, odd
// bands the other, so no two bands running at once touch the same sum, and every particle
// receives its contributions in an order fixed by the bands alone (contacts in list order within
// a band, the two sets added in a fixed order): no atomics, and 1, 2 or 4 threads give the same
// bits. Reductions (energies, displacements) are summed per band or fixed block and then over
// blocks in order.
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "aligned.hpp"
#include "contact_list.hpp"
#include "contact_params.hpp"
#include "pair_kernel.hpp"
#include "particles.hpp"
#include "wall.hpp"

namespace gs {

struct EngineParams {
  double density = 2670.0;     ///< rho [kg/m^3]
  ContactModel contact{};      ///< ball-ball and ball-wall contact parameters
  double local_damping = 0.7;  ///< alpha, Cundall's local damping coefficient [-]
  Vec2 gravity{0.0, 0.0};      ///< g [m/s^2]
  double mass_scale = 1.0;     ///< inertial mass multiplier (1: none; explicit, recorded option)
  double skin_fraction = 0.1;  ///< Verlet skin as a fraction of the smallest radius [-]
};

/// Cumulative energy terms [J per m thickness]. `kinetic` and `strain` are states; the others are
/// accumulated from the start of the run.
struct EnergyBudget {
  double kinetic = 0.0;        ///< translational + rotational, with inertial (mass-scaled) masses
  double strain = 0.0;         ///< stored in normal, shear and rolling springs
  double friction = 0.0;       ///< dissipated by Coulomb slip
  double rolling = 0.0;        ///< dissipated by rolling slip
  double local_damping = 0.0;  ///< dissipated by local damping
  double dashpot = 0.0;        ///< dissipated by viscous dashpots
  double wall_work = 0.0;      ///< work done on the particles by the walls
  double gravity_work = 0.0;   ///< work done on the particles by gravity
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
  /// Mutable access marks the particle records (see rec_) stale: they are rebuilt before the
  /// next force evaluation.
  Particles& particles() {
    records_stale_ = true;
    return p_;
  }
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

  /// Particle band size B of the current neighbour list (see above).
  std::size_t band_size() const { return band_; }
  /// Wall-clock seconds spent per phase since construction (when enabled): rebuild, pairs,
  /// walls (and controllers), integration.
  void enable_timers(bool on) { timers_on_ = on; }
  const std::array<double, 4>& timers() const { return timers_; }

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

  /// Everything of the neighbour bookkeeping that decides when the lists are rebuilt and how
  /// particles are ordered: restoring it (with the contact lists) makes a resumed run take the
  /// same steps, bit for bit, as one that never stopped.
  struct NeighborState {
    std::size_t band = 1;
    std::vector<double> x_ref, y_ref;
    std::vector<Vec2> wall_ref;
    double max_disp2 = 0.0, wall_particle_disp = 0.0;
    std::int64_t builds_since_reorder = 0, builds = 0;
    bool force_rebuild = true;
  };
  NeighborState neighbor_state() const;
  /// Restores the bookkeeping; the contact lists must have been restored first (their derived
  /// indices are rebuilt here).
  void restore_neighbor_state(const NeighborState& s);

 private:
  void update_masses();
  bool needs_rebuild() const;
  bool needs_wall_rebuild() const;
  void rebuild_wall_list();
  void compute_pair_forces();
  void pair_band(const PairKernelData& base, std::size_t band, std::array<double, 3>& energy);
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
  double skin_ = 0.0;       ///< Verlet skin of ball-ball candidates [m]
  double wall_skin_ = 0.0;  ///< skin of ball-wall candidates [m]
  bool force_rebuild_ = true;
  Accumulators acc_;
  std::size_t band_ = 1;
  std::vector<double> x_ref_, y_ref_;  ///< positions at the last neighbour build
  std::vector<Vec2> wall_ref_;         ///< wall end point `a` at the last build
  double max_disp2_ = 0.0;             ///< largest squared particle displacement since the build
  double wall_particle_disp_ = 0.0;    ///< particle travel bound since the wall build, before the
                                       ///< last pair build [m]
  std::int64_t builds_since_reorder_ = 0;
  std::vector<std::array<double, 3>> block_scratch_;
  struct WallPartial {
    Vec2 force{};
    int contacts = 0;
    double stiffness = 0.0;
  };
  std::vector<WallPartial> wall_scratch_;  ///< per particle block and wall (compute_wall_forces)
  bool dashpots_ = false;                  ///< viscous dashpots active this step
  std::vector<double> dash_fx_, dash_fy_, dash_t_;  ///< dashpot force and torque per particle
  /// Contact force and torque sums of the even and of the odd bands, (F_x, F_y, T, 0) per
  /// particle (see compute_pair_forces).
  AlignedDoubles acc_even_, acc_odd_;
  /// The contact loop's copy of the particle state, one cache line per particle:
  /// (x, y, r, 0, v_x, v_y, omega, 0). Written by the integration after each update, and whole
  /// (pack_records) after a reordering or any mutable access to the particles.
  AlignedDoubles rec_;
  bool records_stale_ = true;
  void pack_records();
  std::vector<double> odd_dash_fx_, odd_dash_fy_, odd_dash_t_;
  std::vector<double> vx_old_, vy_old_, w_old_;  ///< velocities before the update (dashpots)
  bool timers_on_ = false;
  std::array<double, 4> timers_{};
};

}  // namespace gs
