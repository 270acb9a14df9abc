// Portable random numbers (model.md §2.3) against values computed independently in Python
// (the same SplitMix64 counter in integer arithmetic, statistics.NormalDist for Phi).
#include "debunch/common/random.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "debunch/model/disturbance.hpp"
#include "support/test_scenarios.hpp"

namespace debunch {
namespace {

TEST(Random, CounterBitsMatchAnIndependentImplementation) {
  EXPECT_EQ(counter_bits(0, Stream::Delay, 0, 0), 0x19aeffc39b6f4e53ULL);
  EXPECT_EQ(counter_bits(42, Stream::Delay, 3, 17), 0x5ca3dafab2b682e0ULL);
  EXPECT_EQ(counter_bits(123456789, Stream::Delay, 18, 39), 0x2078ad75af92f1aeULL);
  EXPECT_DOUBLE_EQ(to_unit_open(0x19aeffc39b6f4e53ULL), 0.10032652402463527);
}

TEST(Random, UnitIntervalIsOpen) {
  EXPECT_GT(to_unit_open(0), 0.0);
  EXPECT_LT(to_unit_open(~0ULL), 1.0);
}

TEST(Random, NormalQuantileKnownValues) {
  EXPECT_NEAR(normal_quantile(0.975), 1.959963984540054, 1e-15);
  EXPECT_NEAR(normal_quantile(0.001), -3.090232306167813, 1e-14);
  EXPECT_NEAR(normal_quantile(1e-10), -6.361340902404056, 1e-12);
  EXPECT_DOUBLE_EQ(normal_quantile(0.5), 0.0);
  for (double p : {1e-8, 0.01, 0.2, 0.5, 0.7, 0.99, 1 - 1e-8})
    EXPECT_NEAR(normal_cdf(normal_quantile(p)), p, 1e-14 + 1e-12 * p);
}

TEST(Disturbance, DrawsMatchAnIndependentImplementation) {
  // Beijing line 16: q = 1, so mu_j = 0 + 10 * min(1, 1/100) = 0.1 s.
  Schedule schedule(testing::beijing());
  DisturbanceModel model(schedule);
  Trace t = model.sample(42);
  EXPECT_NEAR(t.delay[t.index(3, 17)], 1.5087317393767188, 1e-12);
  EXPECT_NEAR(t.demand_noise[t.index(3, 17)], 0.006329937874366486, 1e-15);
  Trace t0 = model.sample(0);
  EXPECT_NEAR(t0.delay[t0.index(0, 0)], -3.096676588458369, 1e-12);
  Trace t1 = model.sample(123456789);
  EXPECT_NEAR(t1.delay[t1.index(18, 39)], -2.6150765533378406, 1e-12);
  EXPECT_NEAR(t1.demand_noise[t1.index(18, 39)], -0.0107486054537489, 1e-15);
}

// Mean and std of N(mu, sigma) truncated to [lo, hi] by the trapezoid rule on a fine
// grid: a second method for the closed form.
void integrate(double mu, double sigma, double lo, double hi, double& mean, double& sd) {
  const int n = 200000;
  double z = 0, m1 = 0, m2 = 0;
  for (int k = 0; k <= n; ++k) {
    const double x = lo + (hi - lo) * k / n;
    const double w = (k == 0 || k == n ? 0.5 : 1.0) * std::exp(-0.5 * std::pow((x - mu) / sigma, 2));
    z += w;
    m1 += w * x;
    m2 += w * x * x;
  }
  mean = m1 / z;
  sd = std::sqrt(m2 / z - mean * mean);
}

TEST(Disturbance, TruncatedNormalMomentsClosedFormAndSample) {
  for (auto [mu, lo, hi] : {std::tuple{0.0, -5.0, 30.0}, std::tuple{10.0, -5.0, 30.0},
                            std::tuple{-20.0, -5.0, 30.0}, std::tuple{45.0, -5.0, 30.0}}) {
    double mean, sd;
    integrate(mu, 10.0, lo, hi, mean, sd);
    EXPECT_NEAR(truncated_normal_mean(mu, 10.0, lo, hi), mean, 1e-6);
    EXPECT_NEAR(truncated_normal_std(mu, 10.0, lo, hi), sd, 1e-6);
    // A million draws through the sampler: within 4 standard errors.
    const int n = 1000000;
    double s1 = 0, s2 = 0;
    for (int k = 0; k < n; ++k) {
      const double x = truncated_normal(mu, 10.0, lo, hi,
                                        to_unit_open(counter_bits(9, Stream::Delay, 0, static_cast<uint32_t>(k))));
      ASSERT_GE(x, lo);
      ASSERT_LE(x, hi);
      s1 += x;
      s2 += x * x;
    }
    const double m = s1 / n, v = s2 / n - m * m;
    EXPECT_NEAR(m, mean, 4 * sd / std::sqrt(n)) << "mu " << mu;
    EXPECT_NEAR(std::sqrt(v), sd, 0.01 * sd) << "mu " << mu;
  }
}

TEST(Disturbance, PaperDefaultsAverageAboutFiveSeconds) {
  // model.md §2.3: with mu_0 = 0, sigma = 10, [-5, 30] the truncated delay averages about 5 s.
  EXPECT_NEAR(truncated_normal_mean(0.0, 10.0, -5.0, 30.0), 5.1, 0.1);
}

TEST(Disturbance, EmpiricalResamplesTheSegmentsOwnData) {
  Scenario s = testing::tiny_line();
  s.delay.distribution = DelayDistribution::Empirical;
  s.delay.samples = {{1.0, 2.0}, {5.0}, {-1.0, 0.0, 7.0}};
  Schedule schedule(s);
  DisturbanceModel model(schedule);
  Trace t = model.sample(3);
  int counts[3] = {0, 0, 0};
  for (int p = 0; p < 3; ++p) {
    for (int i = 0; i < 2; ++i) {
      const double w = t.delay[t.index(i, p)];
      const auto& xs = s.delay.samples[static_cast<size_t>(p)];
      EXPECT_NE(std::find(xs.begin(), xs.end(), w), xs.end());
    }
  }
  // Each value of a segment is drawn with probability 1/n: u in [k/n, (k+1)/n) -> k.
  for (int k = 0; k < 3000; ++k) {
    const double u = (k + 0.5) / 3000.0;
    const double w = model.delay(2, u);
    counts[w == -1.0 ? 0 : (w == 0.0 ? 1 : 2)]++;
  }
  EXPECT_EQ(counts[0], 1000);
  EXPECT_EQ(counts[1], 1000);
  EXPECT_EQ(counts[2], 1000);
  // Its std is that of the data itself (divide by n): segment 0 -> 0.5.
  EXPECT_DOUBLE_EQ(model.delay_std(0), 0.5);
  EXPECT_DOUBLE_EQ(model.delay_mean(2), 2.0);
}

TEST(Disturbance, UniformAndNone) {
  Scenario s = testing::tiny_line();
  s.delay.distribution = DelayDistribution::Uniform;
  s.demand.distribution = DemandDistribution::None;
  Schedule schedule(s);
  DisturbanceModel model(schedule);
  EXPECT_DOUBLE_EQ(model.delay(0, 0.25), -5.0 + 0.25 * 35.0);
  EXPECT_DOUBLE_EQ(model.delay_std(1), 35.0 / std::sqrt(12.0));
  EXPECT_DOUBLE_EQ(model.demand_noise(0.9), 0.0);
  s.delay.distribution = DelayDistribution::None;
  Schedule none(s);
  EXPECT_DOUBLE_EQ(DisturbanceModel(none).delay(0, 0.9), 0.0);
}

}  // namespace
}  // namespace debunch
