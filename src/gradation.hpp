#pragma once
// Gradation curves: a table of (diameter [mm], percent passing by mass), linear between points.
// In 2D "by mass" means by area (unit thickness, one density). Radii are drawn by number: within a
// segment [d_a, d_b] carrying mass fraction w, the mass density is uniform in d, so the number
// density is proportional to d^-2; the segment is chosen with number weight w / (d_a d_b), and d
// by inverting the d^-2 CDF: 1/d = 1/d_a - u (1/d_a - 1/d_b).
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "rng.hpp"

namespace gs {

class JsonNode;

struct Gradation {
  std::vector<double> diameter_mm;  ///< increasing, first = Dmin, last = Dmax [mm]
  std::vector<double> passing_pct;  ///< percent passing by mass, 0 at Dmin, 100 at Dmax [%]

  /// Throws std::invalid_argument if the table is not a valid gradation.
  void validate() const;
  /// Draws one diameter by number [mm].
  double sample_diameter_mm(Rng& rng) const;
  /// Diameter at which `pct` percent passes (inverse of the curve) [mm].
  double diameter_at_mm(double pct) const;
  /// Expected number of particles filling solid area `area_mm2` [mm^2].
  double expected_count(double area_mm2) const;

  nlohmann::json to_json() const;
  static Gradation from_json(JsonNode& n);
};

/// Statistics of a set of diameters, percentiles by mass (area).
struct GradationStats {
  std::size_t count = 0;
  double d_min = 0, d_max = 0, d10 = 0, d50 = 0, d60 = 0, cu = 0;  ///< [mm], Cu = d60/d10
};
GradationStats gradation_stats(std::vector<double> diameters_mm);

}  // namespace gs
