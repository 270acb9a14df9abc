// Measures of model.md §7 on the hand-worked run of simulation_test.cpp, and the confidence
// interval against Student t tables.
#include "debunch/eval/measures.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "debunch/control/controller.hpp"
#include "support/test_scenarios.hpp"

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

// Every name reads its own slot, at compile time.
constexpr bool names_round_trip() {
  for (size_t i = 0; i < kMeasureNames.size(); ++i) {
    size_t found = kMeasureNames.size();
    for (size_t k = 0; k < kMeasureNames.size(); ++k)
      if (kMeasureNames[k] == kMeasureNames[i]) found = k;
    if (found != i) return false;
  }
  return true;
}
static_assert(names_round_trip());
static_assert(measure_index("max_abs_schedule_deviation") == 0);
static_assert(measure_index("total_cost") == 12);
static_assert(measure_index("mean_trip_time") == kMeasureNames.size() - 1);

TEST(Measures, ThresholdsAndEffortOnHandMadeRecords) {
  // Tiny line: H = 100, 2 buses x 4 visits; moves at visits 0-2, arrivals counted at 1-3.
  Schedule schedule(testing::tiny_line());
  std::vector<VisitRecord> r(8);
  // Headways at p >= 1, bus 0 then bus 1. Bunching is h < 0.25 H = 25 (strict), a long
  // gap h > 2 H = 200 (strict): 24.9 and 10 are bunched, 25 is not; 200.5 is a long
  // gap, 200 is not.
  const double h[2][3] = {{24.9, 25.0, 200.0}, {200.5, 100.0, 10.0}};
  const double signal[2][3] = {{-4, 2, 0}, {6, -8, 0}};
  const double cruise[2][3] = {{1, -3, 0}, {0, 0, -2}};
  const double hold[2][3] = {{1, 2, 3}, {0, 0, 0}};
  const double reward[2][3] = {{0.5, 0.25, 1.0}, {0.75, 0.0, 0.5}};
  for (int i = 0; i < 2; ++i) {
    for (int p = 0; p < 3; ++p) {
      VisitRecord& x = r[static_cast<size_t>(i * 4 + p)];
      x.has_move = true;
      x.u = {hold[i][p], signal[i][p], cruise[i][p]};
      x.reward = reward[i][p];
      x.cost = -std::log(reward[i][p] > 0 ? reward[i][p] : 1.0);
      r[static_cast<size_t>(i * 4 + p + 1)].headway = h[i][p];
    }
    // The last visit has no move: what it holds must not count.
    VisitRecord& last = r[static_cast<size_t>(i * 4 + 3)];
    last.u = {50, 50, 50};
    last.reward = 9;
  }
  const Measures m = measure(schedule, r);
  EXPECT_DOUBLE_EQ(m[measure_index("bunching_share")], 2.0 / 6.0);
  EXPECT_DOUBLE_EQ(m[measure_index("long_gap_share")], 1.0 / 6.0);
  EXPECT_DOUBLE_EQ(m[measure_index("mean_hold")], 6.0 / 6.0);                  // 1 + 2 + 3
  EXPECT_DOUBLE_EQ(m[measure_index("mean_abs_signal")], 20.0 / 6.0);          // 4 + 2 + 6 + 8
  EXPECT_DOUBLE_EQ(m[measure_index("mean_abs_cruise")], 6.0 / 6.0);           // 1 + 3 + 2
  EXPECT_DOUBLE_EQ(m[measure_index("mean_reward")], 3.0 / 6.0);               // sum 3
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
