#pragma once
// State snapshots for viewing and post-processing: one HDF5 file with particles (in id order),
// contacts (end points = the two centres, the contact point, normal/shear force, rolling moment)
// and walls, plus an XDMF file beside it so that ParaView opens, as one time step, the particles
// as points (glyph them by `radius`), the contacts and the walls as line cells (colour/width
// contacts by `normal_force`). A series of snapshots gets one more XDMF file, a temporal
// collection of them, which ParaView plays as an animation.
// Layout (SI units; every dataset has a `units` attribute, "1" for dimensionless values, ids and
// indices; strings in UTF-8):
//   /particles/{id, position (N x 3, z = 0), radius, velocity (N x 3), omega, theta, force (N x 3)}
//   /contacts/{id1, id2, points (2M x 3), lines (M x 2), contact_point (M x 3), normal (M x 3),
//              normal_force, shear_force, rolling_moment}   (ball-ball contacts carrying force)
//   /wall_contacts/{particle_id, wall, contact_point (K x 3), normal_force, shear_force}
//   /walls/{a (W x 2), b (W x 2), velocity (W x 2), force (W x 2), points (2W x 3), lines (W x 2)},
//          names in attribute `names`
//   attributes on /: time_s, step, dt_s, label, and any extra numbers the caller passes (named
//   with their unit, e.g. shear_disp_m).
#include <map>
#include <string>
#include <vector>

#include "simulation.hpp"

namespace gs {

/// Writes `<base>.h5` and `<base>.xdmf` atomically (temporary file, then rename).
void write_snapshot(const std::string& base, const Simulation& sim, const std::string& label,
                    const std::map<std::string, double>& extra = {});

/// Writes `xdmf_path` (atomically): a temporal collection of the snapshots `h5_files` (paths
/// relative to the folder of `xdmf_path`, in time order), each as written by write_snapshot.
void write_snapshot_series(const std::string& xdmf_path, const std::vector<std::string>& h5_files);

}  // namespace gs
