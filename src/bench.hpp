#pragma once
// `dem bench`: the standard workload of the engine, timed.
// A dense packing of the fine sand (0.175-0.35 mm, uniform by mass, about 15,900 disks at 15 %
// porosity) in the 45 x 20 mm shear box, consolidated to 150 kPa with the paper's contact
// parameters and mu_r = 0.3, local damping 0.7; then the upper box shears at 0.005 m/s with the
// servo holding the platen, at the automatic time step of a real case. The consolidated packing is
// prepared once and cached (build/bench-cache/); every timed step is a full step (contacts, walls,
// servo, neighbour updates, integration, energy bookkeeping).
#include <string>

namespace gs {

struct BenchOptions {
  int threads = 1;
  long long steps = 4000;
  long long warmup = 500;
  std::string cache_dir;        ///< default: <folder of the executable>/bench-cache
  std::string record_path;      ///< CSV file the row is appended to ("": printed only)
  double skin_fraction = -1.0;  ///< Verlet skin / smallest radius; < 0: the engine's default
  /// Step in three passes (contacts, walls, integration) instead of the fused band pass: a
  /// diagnostic (per-phase times, the gain of the fusion); its row is never recorded.
  bool phased = false;
  /// Skip the energy sums (EngineParams::energy_balance false): what that option saves; the row
  /// is never recorded (it is not the standard workload).
  bool no_energy_balance = false;
  /// After the timed steps, time the ball-ball contact loop alone this many times (0: not).
  int kernel_reps = 0;
  std::string command_line;
};

int run_bench(const BenchOptions& opt);

}  // namespace gs
