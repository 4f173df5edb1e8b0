#pragma once
// Statistics of replicate cases: the mean, the sample standard deviation and the two-sided
// Student t interval of the mean, for `dem study collect` (cells.csv).
//
// Why written here: the interval needs the quantile of Student's t distribution, which the C++
// standard library does not provide. It is computed from the formulas, not from a table:
//   - the regularized incomplete beta function I_x(a, b) by its continued fraction (DLMF 8.17.22),
//     evaluated with the modified Lentz method, and the symmetry I_x(a, b) = 1 - I_{1-x}(b, a)
//     where the fraction converges slowly (x > (a + 1) / (a + b + 2));
//   - the t distribution function, F(t; nu) = 1 - I_{nu/(nu+t^2)}(nu/2, 1/2) / 2 for t >= 0, and
//     F(-t) = 1 - F(t);
//   - its quantile by bisection on F, to a relative width of 1e-14.
// Checked in tests/test_statistics.cpp against the closed forms for nu = 1, 2, 4 and against
// tabulated values (t(0.975; 1) = 12.706, t(0.975; 30) = 2.042, ...).
//
// Sums run over the values in their given order, so the same input gives the same bits.
#include <cstddef>
#include <vector>

namespace gs {

/// Arithmetic mean; NaN for no values.
double mean(const std::vector<double>& x);

/// Sample standard deviation with n - 1 in the denominator; NaN for fewer than two values.
double sample_sd(const std::vector<double>& x);

/// Regularized incomplete beta function I_x(a, b), a, b > 0, 0 <= x <= 1.
double regularized_incomplete_beta(double a, double b, double x);

/// Distribution function of Student's t with `dof` > 0 degrees of freedom.
double student_t_cdf(double t, double dof);

/// Quantile of Student's t: the t with student_t_cdf(t, dof) = p, 0 < p < 1.
double student_t_quantile(double p, double dof);

/// The mean of n values with its two-sided interval (Student t, n - 1 degrees of freedom).
struct MeanInterval {
  std::size_t n = 0;
  double mean = 0;        ///< NaN for n = 0
  double sd = 0;          ///< sample standard deviation; NaN for n < 2
  double half_width = 0;  ///< t(1 - (1 - confidence) / 2; n - 1) sd / sqrt(n); NaN for n < 2
  double low = 0;         ///< mean - half_width (NaN for n < 2)
  double high = 0;        ///< mean + half_width (NaN for n < 2)
};

/// The least-squares line y = intercept + slope x through the points (slope 0 when the x do not
/// vary; both NaN without points).
struct Line {
  double slope = 0, intercept = 0;
};
Line least_squares_line(const std::vector<double>& x, const std::vector<double>& y);

/// Mean, sd and interval of `x` at `confidence` (0.95: the 95 % interval).
MeanInterval mean_interval(const std::vector<double>& x, double confidence = 0.95);

}  // namespace gs
