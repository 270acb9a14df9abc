// Measures of SPEC 7 on the hand-worked run of simulation_test.cpp, and the confidence
// interval against Student t tables.
#include "debunch/measures.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "debunch/controller.hpp"
#include "test_scenarios.hpp"

namespace debunch {
namespace {

TEST(Measures, HandWorkedRun) {
  Schedule schedule(testing::tiny_line());
  Trace t = testing::tiny_trace();
  NoControl none;
  SimulationOptions o;
  o.downstream = 2;
  const Measures m = measure(schedule, simulate(schedule, t, none, o));
  // Arrivals p >= 1 worked out by hand in simulation_test.cpp:
  // e: 2, -3.6, -5.6 (bus 0); 10, 8.76, 1.76 (bus 1)
  // d: 2, -3.6, -5.6; 8, 12.36, 7.36; h = H + d.
  const double e[6] = {2, -3.6, -5.6, 10, 8.76, 1.76};
  const double d[6] = {2, -3.6, -5.6, 8, 12.36, 7.36};
  double se = 0, sd = 0, sh = 0, sh2 = 0;
  for (int k = 0; k < 6; ++k) {
    se += e[k] * e[k];
    sd += d[k] * d[k];
    sh += 100 + d[k];
    sh2 += (100 + d[k]) * (100 + d[k]);
  }
  EXPECT_DOUBLE_EQ(m[0], 10.0);
  EXPECT_NEAR(m[1], 12.36, 1e-9);
  EXPECT_NEAR(m[2], std::sqrt(se / 6), 1e-9);
  EXPECT_NEAR(m[3], std::sqrt(sd / 6), 1e-9);
  EXPECT_NEAR(m[4], std::sqrt(sh2 / 6 - (sh / 6) * (sh / 6)) / 100, 1e-9);
  // EWT per station (1: 102, 108; 2: 96.4, 112.36; 0: 94.4, 107.36), mean over stations.
  auto ewt = [](double a, double b) { return (a * a + b * b) / (2 * (a + b)) - 50; };
  EXPECT_NEAR(m[5], (ewt(102, 108) + ewt(96.4, 112.36) + ewt(94.4, 107.36)) / 3, 1e-9);
  EXPECT_DOUBLE_EQ(m[6], 0.0);  // no headway below 25 s
  EXPECT_DOUBLE_EQ(m[7], 0.0);  // none above 200 s
  EXPECT_DOUBLE_EQ(m[8], 0.0);
  // Total cost: the six move costs of the worked example.
  const double cost = 0.08 + 0.2592 + 0.6272 + 1.64 + 0.01 * (8.76 * 8.76 + 12.36 * 12.36) +
                      0.01 * (1.76 * 1.76 + 7.36 * 7.36);
  EXPECT_NEAR(m[12], cost, 1e-9);
  // Trip: bus 0 departs 15, returns 219.4; bus 1 departs 115, returns 326.76.
  EXPECT_NEAR(m[13], ((219.4 - 15) + (326.76 - 115)) / 2, 1e-9);
}

TEST(Measures, StudentTAgainstTables) {
  EXPECT_NEAR(student_t_quantile(0.975, 1), 12.706204736, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.975, 2), 4.302652730, 1e-8);
  EXPECT_NEAR(student_t_quantile(0.975, 4), 2.776445105, 1e-4);
  EXPECT_NEAR(student_t_quantile(0.975, 9), 2.262157163, 1e-5);
  EXPECT_NEAR(student_t_quantile(0.975, 29), 2.045229642, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.975, 99), 1.984216952, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.025, 99), -1.984216952, 1e-6);
}

TEST(Measures, MeanIntervalAndMedian) {
  // 1, 2, 3, 4: mean 2.5, s = sqrt(5/3), half-width t(0.975, 3) s / 2 with t = 3.182446.
  const Interval ci = mean_interval({1, 2, 3, 4});
  EXPECT_DOUBLE_EQ(ci.mean, 2.5);
  EXPECT_NEAR(ci.high - ci.mean, 3.182446305 * std::sqrt(5.0 / 3.0) / 2, 1e-3);
  EXPECT_NEAR(ci.mean - ci.low, ci.high - ci.mean, 1e-12);
  const Interval one = mean_interval({7});
  EXPECT_EQ(one.low, 7);
  const Interval med = median_interval({5, 1, 3});
  EXPECT_DOUBLE_EQ(med.mean, 3);
  EXPECT_DOUBLE_EQ(med.low, 1 + 0.05 * 2);  // position 0.025 * 2 = 0.05
}

}  // namespace
}  // namespace debunch
