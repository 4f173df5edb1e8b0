#pragma once
// State snapshots for viewing and post-processing: one HDF5 file with particles (in id order),
// contacts (end points = the two centres, the contact point, normal/shear force, rolling moment)
// and walls, plus an XDMF file beside it so that ParaView opens particles as points (glyph them
// by `radius`) and contacts as line cells (colour/width by `normal_force`).
// Layout (SI units):
//   /particles/{id, position (N x 3, z = 0), radius, velocity (N x 3), omega, theta, force (N x 3)}
//   /contacts/{id1, id2, points (2M x 3), lines (M x 2), contact_point (M x 3), normal (M x 3),
//              normal_force, shear_force, rolling_moment}   (ball-ball contacts carrying force)
//   /wall_contacts/{particle_id, wall, contact_point (K x 3), normal_force, shear_force}
//   /walls/{a (W x 2), b (W x 2), velocity (W x 2), force (W x 2)}, names in attribute `names`
//   attributes on /: time [s], step, dt [s], label, and any extra numbers the caller passes.
#include <map>
#include <string>

#include "simulation.hpp"

namespace gs {

/// Writes `<base>.h5` and `<base>.xdmf` atomically (temporary file, then rename).
void write_snapshot(const std::string& base, const Simulation& sim, const std::string& label,
                    const std::map<std::string, double>& extra = {});

}  // namespace gs
