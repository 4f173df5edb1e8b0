#pragma once
// `dem simulate`: runs a scene and writes its time series and final snapshot into a folder.
//   particles.csv  t,id,x,y,vx,vy,omega,theta    (one row per particle per output time, by id)
//   walls.csv      t,wall,fx,fy                  (force the particles exert on each wall)
//   energy.csv     t,kinetic,strain,friction,rolling,damping,work
//   final.h5 + final.xdmf, config.resolved.json, provenance.json
// Units SI (m, m/s, rad, N/m, J/m: per metre of thickness). Velocities are those of the centred
// scheme at t - dt/2.
#include <string>

#include "scene.hpp"

namespace gs {

struct SceneRunOptions {
  std::string out_dir;
  int threads = 0;
  bool progress = true;
  std::string command_line;
};

struct SceneRunSummary {
  double dt = 0.0;
  std::int64_t steps = 0;
  double wall_seconds = 0.0;
};

SceneRunSummary run_scene(const Scene& scene, const SceneRunOptions& opt);

}  // namespace gs
