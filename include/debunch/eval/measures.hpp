// Performance measures of one run, computed from visit records (model.md §7), never inside the
// simulator's loop; and their summary over seeds (mean, 95% confidence interval).
#pragma once

#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "debunch/sim/simulation.hpp"

namespace debunch {

// The machine-readable names of model.md §7, in its order.
inline constexpr std::array<std::string_view, 14> kMeasureNames = {
    "max_abs_schedule_deviation", "max_abs_headway_deviation", "rms_schedule_deviation",
    "rms_headway_deviation",      "headway_cv",                "excess_wait_time",
    "bunching_share",             "long_gap_share",            "mean_hold",
    "mean_abs_signal",            "mean_abs_cruise",           "mean_reward",
    "total_cost",                 "mean_trip_time"};

// The rider measures of passenger mode (model.md §9), in its order; reported after model.md §7's,
// and only in passenger mode.
inline constexpr std::array<std::string_view, 11> kRiderMeasureNames = {
    "passengers_boarded", "mean_wait",     "excess_wait_pax", "mean_ride",
    "mean_journey",       "max_load",      "mean_load",       "crowded_share",
    "denied_boardings",   "denied_share",  "passengers_unserved"};

// Values in the order of kMeasureNames, then kRiderMeasureNames (0 in the paper's mode).
using Measures = std::array<double, kMeasureNames.size() + kRiderMeasureNames.size()>;

// Slots of Measures: the stride of a flat array of many runs' measures.
inline constexpr size_t kMeasureSlots = std::tuple_size_v<Measures>;

// How many of a run's measures are reported: model.md §7's, plus model.md §9's in passenger mode.
inline size_t measure_count(const Scenario& s) {
  return kMeasureNames.size() + (s.passengers ? kRiderMeasureNames.size() : 0);
}
// The name of measure m of Measures.
inline std::string_view measure_name(size_t m) {
  return m < kMeasureNames.size() ? kMeasureNames[m] : kRiderMeasureNames[m - kMeasureNames.size()];
}

// The position of the measure `name` in Measures, at compile time: read measures by name
// (m[measure_index("total_cost")]) so a reordered kMeasureNames cannot mix them up. An
// unknown name does not compile.
consteval size_t measure_index(std::string_view name) {
  for (size_t i = 0; i < kMeasureNames.size(); ++i)
    if (kMeasureNames[i] == name) return i;
  throw std::invalid_argument("unknown measure name");
}

// Deviations and headways over all arrivals p >= 1; control effort, reward and cost over
// all moves; trip time from a terminal departure to the next terminal arrival.
Measures measure(const Schedule& schedule, const std::vector<VisitRecord>& records);

// Passenger mode (model.md §9): every boarded rider's wait (boarding bus's arrival - tau), by
// station then boarding order, rebuilt from the records and the rider streams of `seed`
// (riders board first come first served, so the boarders at a station are riders k, k+1,
// ... in arrival order). Empty in the paper's mode.
std::vector<double> rider_waits(const Schedule& schedule, uint64_t seed, const std::vector<VisitRecord>& records);

// Mean and two-sided 95% confidence interval of the mean (Student t, n - 1 degrees of
// freedom); with one value the interval is that value.
struct Interval {
  double mean = 0.0;
  double low = 0.0;
  double high = 0.0;
};
Interval mean_interval(const std::vector<double>& values);

// Quantile of Student's t distribution with `df` degrees of freedom.
double student_t_quantile(double p, int df);

// Median and the 2.5% / 97.5% quantiles (linear interpolation between order statistics).
Interval median_interval(std::vector<double> values);

}  // namespace debunch
