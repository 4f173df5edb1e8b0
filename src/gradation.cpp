#include "gradation.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

#include "json_input.hpp"

namespace gs {

void Gradation::validate() const {
  const std::size_t n = diameter_mm.size();
  if (n < 2 || passing_pct.size() != n)
    throw std::invalid_argument("a gradation needs at least two (diameter, passing) points");
  if (!(diameter_mm[0] > 0.0)) throw std::invalid_argument("diameters must be > 0");
  for (std::size_t k = 1; k < n; ++k) {
    if (!(diameter_mm[k] > diameter_mm[k - 1]))
      throw std::invalid_argument("diameters must increase strictly");
    if (!(passing_pct[k] >= passing_pct[k - 1]))
      throw std::invalid_argument("percent passing must not decrease");
  }
  if (passing_pct.front() != 0.0 || passing_pct.back() != 100.0)
    throw std::invalid_argument("percent passing must go from 0 at Dmin to 100 at Dmax");
}

double Gradation::sample_diameter_mm(Rng& rng) const {
  // Number weights of the segments.
  const std::size_t ns = diameter_mm.size() - 1;
  double total = 0.0;
  for (std::size_t k = 0; k < ns; ++k)
    total += (passing_pct[k + 1] - passing_pct[k]) / (diameter_mm[k] * diameter_mm[k + 1]);
  double u = rng.uniform() * total;
  std::size_t seg = 0;
  for (; seg + 1 < ns; ++seg) {
    const double wk =
        (passing_pct[seg + 1] - passing_pct[seg]) / (diameter_mm[seg] * diameter_mm[seg + 1]);
    if (u < wk) break;
    u -= wk;
  }
  const double da = diameter_mm[seg], db = diameter_mm[seg + 1];
  const double v = rng.uniform();
  return 1.0 / (1.0 / da - v * (1.0 / da - 1.0 / db));
}

double Gradation::diameter_at_mm(double pct) const {
  for (std::size_t k = 1; k < diameter_mm.size(); ++k) {
    if (pct <= passing_pct[k] && passing_pct[k] > passing_pct[k - 1]) {
      const double s = (pct - passing_pct[k - 1]) / (passing_pct[k] - passing_pct[k - 1]);
      return diameter_mm[k - 1] + std::max(0.0, s) * (diameter_mm[k] - diameter_mm[k - 1]);
    }
  }
  return diameter_mm.back();
}

double Gradation::expected_count(double area_mm2) const {
  // N = A / (pi/4) * integral d^-2 dF_mass; on a linear segment: w / (d_a d_b).
  double integral = 0.0;
  for (std::size_t k = 0; k + 1 < diameter_mm.size(); ++k)
    integral +=
        0.01 * (passing_pct[k + 1] - passing_pct[k]) / (diameter_mm[k] * diameter_mm[k + 1]);
  return area_mm2 / (std::numbers::pi / 4.0) * integral;
}

nlohmann::json Gradation::to_json() const {
  nlohmann::json pts = nlohmann::json::array();
  for (std::size_t k = 0; k < diameter_mm.size(); ++k)
    pts.push_back({diameter_mm[k], passing_pct[k]});
  return pts;
}

Gradation Gradation::from_json(JsonNode& n) {
  if (!n.is_array()) n.fail("expected an array of [diameter_mm, percent_passing] pairs");
  Gradation g;
  for (std::size_t k = 0; k < n.size(); ++k) {
    const Vec2 v = n.at(k).as_vec2();
    g.diameter_mm.push_back(v.x);
    g.passing_pct.push_back(v.y);
  }
  try {
    g.validate();
  } catch (const std::invalid_argument& e) {
    n.fail(e.what());
  }
  return g;
}

GradationStats gradation_stats(std::vector<double> d) {
  GradationStats s;
  s.count = d.size();
  if (d.empty()) return s;
  std::sort(d.begin(), d.end());
  s.d_min = d.front();
  s.d_max = d.back();
  double total = 0.0;
  for (double x : d) total += x * x;
  const auto pct = [&](double p) {
    // Percent passing by area: diameter where the cumulative area reaches p %.
    double acc = 0.0;
    const double target = 0.01 * p * total;
    for (double x : d) {
      acc += x * x;
      if (acc >= target) return x;
    }
    return d.back();
  };
  s.d10 = pct(10);
  s.d50 = pct(50);
  s.d60 = pct(60);
  s.cu = s.d60 / s.d10;
  return s;
}

}  // namespace gs
