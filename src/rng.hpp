#pragma once
// Seeded random numbers whose sequence is fixed by the C++ standard (std::mt19937_64) and whose
// conversion to doubles is ours, not the library's (std::uniform_real_distribution is
// implementation-defined): the same seed gives the same specimen with any standard library.
#include <cstdint>
#include <random>

namespace gs {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : e_(seed) {}
  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(e_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  std::mt19937_64& engine() { return e_; }

 private:
  std::mt19937_64 e_;
};

}  // namespace gs
