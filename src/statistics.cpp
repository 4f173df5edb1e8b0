#include "statistics.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace gs {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The continued fraction of I_x(a, b) (DLMF 8.17.22): 1 / (1 + d1 / (1 + d2 / (1 + ...))),
/// d_{2m+1} = -(a + m)(a + b + m) x / ((a + 2m)(a + 2m + 1)),
/// d_{2m}   =  m (b - m) x / ((a + 2m - 1)(a + 2m)),
/// by the modified Lentz method. Converges fast for x < (a + 1) / (a + b + 2).
double beta_fraction(double a, double b, double x) {
  constexpr double tiny = 1e-300;
  constexpr double eps = 1e-16;
  double f = tiny, c = f, d = 0.0;
  for (int k = 0; k <= 2000; ++k) {
    double coeff;  // the numerator of term k: 1 for k = 0, then d_k
    if (k == 0) {
      coeff = 1.0;
    } else {
      const int m = k / 2;
      coeff = (k % 2 == 1) ? -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))
                           : m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m));
    }
    d = 1.0 + coeff * d;
    if (std::fabs(d) < tiny) d = tiny;
    d = 1.0 / d;
    c = 1.0 + coeff / c;
    if (std::fabs(c) < tiny) c = tiny;
    const double delta = c * d;
    f *= delta;
    if (k > 0 && std::fabs(delta - 1.0) < eps) return f;
  }
  throw std::runtime_error("regularized_incomplete_beta: the continued fraction did not converge");
}

}  // namespace

double mean(const std::vector<double>& x) {
  if (x.empty()) return kNaN;
  double s = 0.0;
  for (double v : x) s += v;
  return s / static_cast<double>(x.size());
}

double sample_sd(const std::vector<double>& x) {
  if (x.size() < 2) return kNaN;
  const double m = mean(x);
  double ss = 0.0;
  for (double v : x) ss += (v - m) * (v - m);
  return std::sqrt(ss / static_cast<double>(x.size() - 1));
}

double regularized_incomplete_beta(double a, double b, double x) {
  if (!(a > 0) || !(b > 0) || !(x >= 0) || !(x <= 1))
    throw std::invalid_argument("regularized_incomplete_beta: needs a, b > 0 and 0 <= x <= 1");
  if (x == 0.0) return 0.0;
  if (x == 1.0) return 1.0;
  // x^a (1 - x)^b / (a B(a, b)), through logarithms (B(a, b) = Gamma(a) Gamma(b) / Gamma(a + b)).
  const double log_front =
      std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x);
  if (x < (a + 1.0) / (a + b + 2.0)) return std::exp(log_front) * beta_fraction(a, b, x) / a;
  return 1.0 - std::exp(log_front) * beta_fraction(b, a, 1.0 - x) / b;
}

double student_t_cdf(double t, double dof) {
  if (!(dof > 0)) throw std::invalid_argument("student_t_cdf: needs dof > 0");
  if (std::isnan(t)) return kNaN;
  if (std::isinf(t)) return t > 0 ? 1.0 : 0.0;
  const double tail = 0.5 * regularized_incomplete_beta(0.5 * dof, 0.5, dof / (dof + t * t));
  return t >= 0 ? 1.0 - tail : tail;
}

double student_t_quantile(double p, double dof) {
  if (!(dof > 0)) throw std::invalid_argument("student_t_quantile: needs dof > 0");
  if (!(p > 0) || !(p < 1)) throw std::invalid_argument("student_t_quantile: needs 0 < p < 1");
  if (p == 0.5) return 0.0;
  if (p < 0.5) return -student_t_quantile(1.0 - p, dof);
  // Upper half: bracket [lo, hi] with F(lo) < p <= F(hi), then bisect.
  double lo = 0.0, hi = 1.0;
  while (student_t_cdf(hi, dof) < p) {
    lo = hi;
    hi *= 2.0;
    if (hi > 1e300) return std::numeric_limits<double>::infinity();
  }
  for (int k = 0; k < 2000 && hi - lo > 1e-14 * hi; ++k) {
    const double mid = 0.5 * (lo + hi);
    if (student_t_cdf(mid, dof) < p)
      lo = mid;
    else
      hi = mid;
  }
  return 0.5 * (lo + hi);
}

MeanInterval mean_interval(const std::vector<double>& x, double confidence) {
  if (!(confidence > 0) || !(confidence < 1))
    throw std::invalid_argument("mean_interval: needs 0 < confidence < 1");
  MeanInterval r;
  r.n = x.size();
  r.mean = mean(x);
  r.sd = sample_sd(x);
  if (r.n < 2) {
    r.half_width = r.low = r.high = kNaN;
    return r;
  }
  const double t = student_t_quantile(1.0 - 0.5 * (1.0 - confidence), static_cast<double>(r.n - 1));
  r.half_width = t * r.sd / std::sqrt(static_cast<double>(r.n));
  r.low = r.mean - r.half_width;
  r.high = r.mean + r.half_width;
  return r;
}

Line least_squares_line(const std::vector<double>& x, const std::vector<double>& y) {
  double sx = 0, sy = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    sx += x[k];
    sy += y[k];
  }
  const double n = static_cast<double>(x.size());
  const double mx = sx / n, my = sy / n;
  double sxx = 0, sxy = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    sxx += (x[k] - mx) * (x[k] - mx);
    sxy += (x[k] - mx) * (y[k] - my);
  }
  const double slope = sxx > 0.0 ? sxy / sxx : 0.0;
  return {slope, my - slope * mx};
}

}  // namespace gs
