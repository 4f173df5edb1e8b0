#pragma once
// `dem densities CASE.json`: the densest and the loosest porosity of a case's gradation in its box
// under its normal stress (docs/densities.md): each seed's specimen generated loose (no contacts,
// at a porosity looser than any packing), then confined by the case's servo protocol with one
// inter-particle friction during both stages: frictionless for the densest, a high friction for
// the loosest. Replicates over seeds, with 95 % intervals; the void ratios e_min and e_max that a
// relative density Dr = (e_max - e) / (e_max - e_min) needs.
#include <string>

namespace gs {

struct DensitiesOptions {
  std::string case_file;
  std::string out;               ///< folder of densities.csv and densities_summary.csv
  int seeds = 5;                 ///< seeds 1..seeds of each procedure
  double loose_porosity = 0.30;  ///< the porosity the specimens are generated at [-]
  double dense_friction = 0.0;   ///< ball-ball friction of the densest procedure [-]
  double loose_friction = 1.0;   ///< ball-ball friction of the loosest procedure [-]
  std::string cache_dir;         ///< stage cache ("": none)
  bool quiet = false;
  std::string command_line;
};

/// Runs the procedures and writes the tables; the exit code.
int densities_command(const DensitiesOptions& o);

}  // namespace gs
