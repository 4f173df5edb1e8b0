#include "shear_box.hpp"

#include <algorithm>
#include <cmath>

namespace gs {

std::vector<Wall> make_shear_box(const ShearBoxGeometry& g) {
  const double L = g.length, H = g.height, hs = g.shear_plane_fraction * H;
  const double top = (1.0 + g.upper_wall_extra) * H, e = g.extension_length;
  std::vector<Wall> w(kNumShearWalls);
  w[kBottom] = {"bottom", {0.0, 0.0}, {L, 0.0}};
  w[kLowerLeft] = {"lower_left", {0.0, 0.0}, {0.0, hs}};
  w[kLowerRight] = {"lower_right", {L, 0.0}, {L, hs}};
  w[kTopPlaten] = {"top_platen", {0.0, H}, {L, H}};
  w[kUpperLeft] = {"upper_left", {0.0, hs}, {0.0, top}};
  w[kUpperRight] = {"upper_right", {L, hs}, {L, top}};
  w[kExtensionLeading] = {"extension_leading", {L, hs}, {L + e, hs}};
  w[kExtensionTrailing] = {"extension_trailing", {-e, hs}, {0.0, hs}};
  return w;
}

void set_upper_box_velocity(std::vector<Wall>& walls, double vx) {
  for (int k : {kTopPlaten, kUpperLeft, kUpperRight, kExtensionTrailing}) walls[k].velocity.x = vx;
}

double upper_box_force_x(const std::vector<Wall>& walls) {
  double f = 0.0;
  for (int k : {kTopPlaten, kUpperLeft, kUpperRight, kExtensionTrailing}) f += walls[k].force.x;
  return f;
}

double lower_box_force_x(const std::vector<Wall>& walls) {
  double f = 0.0;
  for (int k : {kBottom, kLowerLeft, kLowerRight, kExtensionLeading}) f += walls[k].force.x;
  return f;
}

void PlatenServo::operator()(Simulation& sim) const {
  Wall& p = sim.walls()[kTopPlaten];
  const double force = p.force.y;  // upward push of the particles
  const double kc = p.stiffness > 0.0 ? p.stiffness : contact_stiffness;
  const double g = gain / (kc * sim.time_step());
  p.velocity.y = std::clamp(g * (force - target_force), -max_speed, max_speed);
}

}  // namespace gs
