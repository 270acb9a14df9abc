// The IEEE-only exp, log, erfc, Phi and Phi^-1 of random.hpp (correlated delays, model.md §2.3)
// against libm (a second implementation, ~1 ulp) and against values from Python's math.
#include <gtest/gtest.h>

#include <cmath>

#include "debunch/common/random.hpp"

namespace debunch {
namespace {

// |a - b| <= tol |b|, reported with the argument.
::testing::AssertionResult near_rel(double a, double b, double tol, double x) {
  if (std::fabs(a - b) <= tol * std::fabs(b)) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "at x = " << x << ": " << a << " vs " << b << " (rel "
                                       << std::fabs(a - b) / std::fabs(b) << ", allowed " << tol << ")";
}

TEST(PortableMath, ExpWithinTwoUlpOfLibm) {
  for (double x = -745.0; x <= 709.7; x += 0.0371) {
    if (std::exp(x) < 2.3e-308) continue;  // subnormal results: fewer bits, checked below
    ASSERT_TRUE(near_rel(portable_exp(x), std::exp(x), 4.5e-16, x));
  }
  for (double x : {0.0, 1e-300, -1e-20, 1e-10, 0.5, -0.5, 1.0, 88.7, -88.7})
    EXPECT_TRUE(near_rel(portable_exp(x), std::exp(x), 4.5e-16, x));
  EXPECT_EQ(portable_exp(0.0), 1.0);
  EXPECT_EQ(portable_exp(800.0), INFINITY);
  EXPECT_EQ(portable_exp(-800.0), 0.0);
  EXPECT_NEAR(portable_exp(-740.0), std::exp(-740.0), 1e-323);  // subnormal
}

TEST(PortableMath, LogWithinTwoUlpOfLibm) {
  for (double x = 1e-300; x < 1e300; x *= 1.37)
    ASSERT_TRUE(near_rel(portable_log(x), std::log(x), 4.5e-16, x));
  for (double x = 0.5; x < 2.0; x += 0.000731)  // near 1, where log(x) is small
    ASSERT_TRUE(near_rel(portable_log(x), std::log(x), 4.5e-16, x));
  EXPECT_EQ(portable_log(1.0), 0.0);
  EXPECT_TRUE(near_rel(portable_log(4.9406564584124654e-324), std::log(4.9406564584124654e-324), 4.5e-16, 0));
  EXPECT_EQ(portable_log(0.0), -INFINITY);
  EXPECT_TRUE(std::isnan(portable_log(-1.0)));
}

TEST(PortableMath, ErfcAgreesWithLibmAndKnownValues) {
  for (double x = -6.0; x <= 26.0; x += 0.00713)
    ASSERT_TRUE(near_rel(portable_erfc(x), std::erfc(x), 2e-15, x));
  // Python 3 math.erfc (glibc): erfc(0.3), erfc(1), erfc(10).
  EXPECT_TRUE(near_rel(portable_erfc(0.3), 0.6713732405408726, 1e-15, 0.3));
  EXPECT_TRUE(near_rel(portable_erfc(1.0), 0.15729920705028513, 1e-15, 1.0));
  EXPECT_TRUE(near_rel(portable_erfc(10.0), 2.088487583762545e-45, 1e-15, 10.0));
  EXPECT_EQ(portable_erfc(0.0), 1.0);
  EXPECT_EQ(portable_erfc(30.0), 0.0);
  EXPECT_EQ(portable_erfc(-30.0), 2.0);
}

TEST(PortableMath, NormalCdfAndQuantile) {
  for (double x = -37.0; x <= 8.0; x += 0.00917)
    ASSERT_TRUE(near_rel(portable_normal_cdf(x), normal_cdf(x), 2e-15, x));
  // Python: 0.5 * math.erfc(-x / sqrt 2) at 1.96, -5 and -30.
  EXPECT_TRUE(near_rel(portable_normal_cdf(1.96), 0.9750021048517795, 1e-15, 1.96));
  EXPECT_TRUE(near_rel(portable_normal_cdf(-5.0), 2.866515718791946e-07, 1e-14, -5.0));
  EXPECT_TRUE(near_rel(portable_normal_cdf(-30.0), 4.906713927148764e-198, 1e-14, -30.0));
  EXPECT_EQ(portable_normal_cdf(0.0), 0.5);
  // AS 241 with the portable log: the same as with libm's to about an ulp.
  for (double p = 1e-300; p < 0.5; p *= 1.7) {
    ASSERT_TRUE(near_rel(portable_normal_quantile(p), normal_quantile(p), 1e-15, p));
    if (1 - p < 1) {
      ASSERT_TRUE(near_rel(portable_normal_quantile(1 - p), normal_quantile(1 - p), 1e-15, 1 - p));
    }
  }
  for (double p = 0.001; p < 1.0; p += 0.001) {
    const double z = portable_normal_quantile(p);
    ASSERT_TRUE(near_rel(portable_normal_cdf(z), p, 1e-14, p));
  }
}

}  // namespace
}  // namespace debunch
