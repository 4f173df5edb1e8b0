#pragma once
// The direct shear box of SPEC section 6: eight segments and the servo on the top platen.
//
//            upper-left |<-------- top platen -------->| upper-right        (upper box, moves +x)
//   ext. trailing ======|                              |
//   (moves with upper)  |- - - - - shear plane - - - - |====== ext. leading (fixed, lower box)
//             lower-left|                              |lower-right
//                       |____________bottom____________|                   (lower box, fixed)
//
// The extension walls lie on the shear plane outside the box and are longer than the largest
// shear displacement, so the gaps that open between the two halves stay closed. The upper side
// walls reach above the specimen so the platen can rise with dilation.
#include <vector>

#include "simulation.hpp"
#include "wall.hpp"

namespace gs {

enum ShearWall : int {
  kBottom = 0,
  kLowerLeft,
  kLowerRight,
  kTopPlaten,
  kUpperLeft,
  kUpperRight,
  kExtensionLeading,
  kExtensionTrailing,
  kNumShearWalls
};

struct ShearBoxGeometry {
  double length = 0.045;              ///< L, inner length of the box [m]
  double height = 0.020;              ///< H, specimen height at generation [m]
  double shear_plane_fraction = 0.5;  ///< height of the shear plane / H [-]
  double extension_length = 0.0025;   ///< length of each extension wall [m] (> max shear)
  double upper_wall_extra = 0.5;      ///< upper side walls reach (1 + extra) H [-]
};

std::vector<Wall> make_shear_box(const ShearBoxGeometry& g);

/// Sets the horizontal velocity of everything attached to the upper box [m/s].
void set_upper_box_velocity(std::vector<Wall>& walls, double vx);

/// Sum of the horizontal forces the particles exert on the upper box [N/m].
double upper_box_force_x(const std::vector<Wall>& walls);
/// Same for the lower box (the reaction: opposite in equilibrium) [N/m].
double lower_box_force_x(const std::vector<Wall>& walls);

/// PFC-style servo on the top platen: v_y = G (F - F_target), G = alpha_s / (K_c dt), with F the
/// upward force of the particles on the platen, K_c the sum of its contact normal stiffnesses
/// (one contact's stiffness when it has none) and |v_y| <= max_speed.
struct PlatenServo {
  double target_force = 6750.0;      ///< sigma_n * L [N/m]
  double gain = 0.8;                 ///< alpha_s [-], <= 1
  double max_speed = 0.05;           ///< speed cap [m/s]
  double contact_stiffness = 1.5e8;  ///< k_n of one ball-wall contact (fallback K_c) [N/m]

  void operator()(Simulation& sim) const;
};

}  // namespace gs
