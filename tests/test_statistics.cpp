// Statistics of replicates: mean, sd, the incomplete beta function and Student's t, against closed
// forms and tabulated values.
#include <gtest/gtest.h>

#include <cmath>

#include "statistics.hpp"

namespace gs {
namespace {

TEST(Statistics, MeanAndSampleSdOfKnownValues) {
  // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, sum of squared deviations 32, sd sqrt(32 / 7).
  const std::vector<double> x = {2, 4, 4, 4, 5, 5, 7, 9};
  EXPECT_DOUBLE_EQ(mean(x), 5.0);
  EXPECT_DOUBLE_EQ(sample_sd(x), std::sqrt(32.0 / 7.0));
  EXPECT_TRUE(std::isnan(mean({})));
  EXPECT_TRUE(std::isnan(sample_sd({3.0})));
  EXPECT_DOUBLE_EQ(sample_sd({1.0, 1.0}), 0.0);
}

TEST(Statistics, IncompleteBetaMatchesClosedForms) {
  // I_x(a, 1) = x^a, I_x(1, b) = 1 - (1 - x)^b, I_{1/2}(a, a) = 1/2,
  // I_x(1/2, 1/2) = 1 - (2 / pi) asin(sqrt(1 - x)) (written so that the reference itself is well
  // conditioned near x = 1); both branches of the fraction are exercised.
  for (double x : {1e-6, 0.01, 0.2, 0.5, 0.77, 0.99, 1 - 1e-9}) {
    for (double a : {0.5, 1.0, 2.5, 15.0}) {
      EXPECT_NEAR(regularized_incomplete_beta(a, 1.0, x), std::pow(x, a), 1e-13) << x << " " << a;
      EXPECT_NEAR(regularized_incomplete_beta(1.0, a, x), 1.0 - std::pow(1.0 - x, a), 1e-13);
    }
    EXPECT_NEAR(regularized_incomplete_beta(0.5, 0.5, x),
                1.0 - 2.0 / M_PI * std::asin(std::sqrt(1.0 - x)), 1e-13);
  }
  for (double a : {0.5, 3.0, 40.0}) EXPECT_NEAR(regularized_incomplete_beta(a, a, 0.5), 0.5, 1e-13);
  EXPECT_EQ(regularized_incomplete_beta(2.0, 3.0, 0.0), 0.0);
  EXPECT_EQ(regularized_incomplete_beta(2.0, 3.0, 1.0), 1.0);
  EXPECT_THROW(regularized_incomplete_beta(0.0, 1.0, 0.5), std::invalid_argument);
  EXPECT_THROW(regularized_incomplete_beta(1.0, 1.0, 1.5), std::invalid_argument);
}

TEST(Statistics, StudentTQuantileMatchesClosedFormsForOneTwoAndFourDegrees) {
  // nu = 1 (Cauchy): tan(pi (p - 1/2)); nu = 2: (2p - 1) / sqrt(2 p (1 - p));
  // nu = 4: sign(p - 1/2) 2 sqrt(cos(acos(sqrt(alpha)) / 3) / sqrt(alpha) - 1), alpha = 4p(1-p).
  // Tolerance 1e-10 relative: the bisection stops at 1e-14, the CDF is good to about 1e-15.
  for (double p : {0.6, 0.75, 0.9, 0.95, 0.975, 0.995, 0.9995, 0.05, 0.025}) {
    const double t1 = std::tan(M_PI * (p - 0.5));
    const double t2 = (2 * p - 1) / std::sqrt(2 * p * (1 - p));
    const double alpha = 4 * p * (1 - p);
    const double t4 = (p > 0.5 ? 2.0 : -2.0) *
                      std::sqrt(std::cos(std::acos(std::sqrt(alpha)) / 3.0) / std::sqrt(alpha) - 1);
    EXPECT_NEAR(student_t_quantile(p, 1), t1, 1e-10 * std::fabs(t1)) << p;
    EXPECT_NEAR(student_t_quantile(p, 2), t2, 1e-10 * std::fabs(t2)) << p;
    EXPECT_NEAR(student_t_quantile(p, 4), t4, 1e-10 * std::fabs(t4)) << p;
  }
  EXPECT_EQ(student_t_quantile(0.5, 7), 0.0);
}

TEST(Statistics, StudentTQuantileMatchesTabulatedValues) {
  // Two-sided 95 % (p = 0.975) and 99 % (p = 0.995) critical values as printed in the usual
  // tables to three decimals: the tolerance is half a unit of the last digit.
  const struct {
    double dof, p, t;
  } table[] = {{1, 0.975, 12.706},  {2, 0.975, 4.303},  {3, 0.975, 3.182},  {4, 0.975, 2.776},
               {5, 0.975, 2.571},   {9, 0.975, 2.262},  {10, 0.975, 2.228}, {30, 0.975, 2.042},
               {120, 0.975, 1.980}, {1, 0.995, 63.657}, {4, 0.995, 4.604},  {30, 0.995, 2.750},
               {10, 0.95, 1.812}};
  for (const auto& row : table)
    EXPECT_NEAR(student_t_quantile(row.p, row.dof), row.t, 5e-4) << row.dof << " " << row.p;
  // Many degrees of freedom: the normal quantile 1.959964 (to 1e-5 at nu = 1e6).
  EXPECT_NEAR(student_t_quantile(0.975, 1e6), 1.959964, 1e-5);
}

TEST(Statistics, StudentTDistributionIsSymmetricAndInvertsTheQuantile) {
  for (double nu : {1.0, 2.5, 7.0, 60.0})
    for (double t : {0.0, 0.3, 1.0, 2.0, 8.0}) {
      EXPECT_NEAR(student_t_cdf(t, nu) + student_t_cdf(-t, nu), 1.0, 1e-14);
      const double p = student_t_cdf(t, nu);
      // Far in the tail the quantile is ill-conditioned (dt = dp / f(t), dp ~ 1e-16): not tested.
      if (1 - p > 1e-6) {
        EXPECT_NEAR(student_t_quantile(p, nu), t, 1e-9 * (1 + t));
      }
    }
  EXPECT_DOUBLE_EQ(student_t_cdf(0.0, 3.0), 0.5);
  EXPECT_THROW(student_t_quantile(1.0, 3.0), std::invalid_argument);
  EXPECT_THROW(student_t_quantile(0.9, 0.0), std::invalid_argument);
}

TEST(Statistics, MeanIntervalOfThreeValuesIsTheHandComputedOne) {
  // 60, 64, 71: mean 65, sd sqrt(((-5)^2 + (-1)^2 + 6^2) / 2) = sqrt(31), half-width
  // t(0.975; 2) sqrt(31) / sqrt(3) with t(0.975; 2) = 0.95 / sqrt(2 0.975 0.025) (the nu = 2
  // closed form, 4.3027).
  const MeanInterval m = mean_interval({60.0, 64.0, 71.0});
  EXPECT_EQ(m.n, 3u);
  EXPECT_DOUBLE_EQ(m.mean, 65.0);
  EXPECT_DOUBLE_EQ(m.sd, std::sqrt(31.0));
  const double h = 0.95 / std::sqrt(2 * 0.975 * 0.025) * std::sqrt(31.0) / std::sqrt(3.0);
  EXPECT_NEAR(m.half_width, h, 1e-12 * h);
  EXPECT_NEAR(m.low, 65.0 - h, 1e-12 * h);
  EXPECT_NEAR(m.high, 65.0 + h, 1e-12 * h);
  // One value: a mean, no sd, no interval.
  const MeanInterval one = mean_interval({42.0});
  EXPECT_EQ(one.n, 1u);
  EXPECT_DOUBLE_EQ(one.mean, 42.0);
  EXPECT_TRUE(std::isnan(one.sd) && std::isnan(one.low) && std::isnan(one.high));
  EXPECT_TRUE(std::isnan(mean_interval({}).mean));
}

}  // namespace
}  // namespace gs
