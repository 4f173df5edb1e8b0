#pragma once
// The full engine state in HDF5: particles (in the engine's current order), both contact lists
// with their shear and rolling history, walls, energy accumulators, clock and the neighbour
// bookkeeping. Restoring it into a Simulation built with the same parameters continues the run
// bit for bit. Used by the case checkpoints (checkpoint.h5) and the specimen cache.
#include <string>

#include "h5file.hpp"
#include "simulation.hpp"

namespace gs {

/// Writes the state under `group` (created).
void save_simulation(H5File& f, const std::string& group, const Simulation& sim);

/// Particles and walls of a saved state, to construct the Simulation with.
Particles load_particles(const H5File& f, const std::string& group);
std::vector<Wall> load_walls(const H5File& f, const std::string& group);

/// Restores contacts, accumulators, clock, time step and neighbour state into `sim`, which was
/// constructed from load_particles / load_walls of the same group and the same parameters.
void restore_simulation(const H5File& f, const std::string& group, Simulation& sim);

}  // namespace gs
