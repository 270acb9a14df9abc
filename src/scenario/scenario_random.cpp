// Random scenarios (ranges in docs/scenario-random.md). Every draw is a
// debunch::Rng uniform in (0, 1) scaled and rounded to a grid with exact arithmetic
// (no libm), in a fixed order, so a seed gives the same line on every machine.
#include "debunch/scenario/scenario_random.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/common/random.hpp"

namespace debunch {

namespace {

// x rounded to a multiple of `step`; steps below 1 as 1/k (k whole: 0.01 -> k = 100), so
// that the result is the double nearest the decimal and prints short.
double round_to(double x, double step) {
  if (step >= 1.0) return std::round(x / step) * step;
  const double k = std::round(1.0 / step);
  return std::round(x * k) / k;
}

class Draw {
 public:
  explicit Draw(uint64_t seed) : rng_(mix64(seed ^ 0x5343454e4152494fULL)) {}  // "SCENARIO"
  // Uniform on [lo, hi] rounded to a multiple of `step` (nearest).
  double real(double lo, double hi, double step) {
    const double x = lo + (hi - lo) * rng_.uniform();
    return std::clamp(round_to(x, step), lo, hi);
  }
  // Uniform integer in [lo, hi].
  int whole(int lo, int hi) {
    const auto span = static_cast<uint64_t>(static_cast<int64_t>(hi) - static_cast<int64_t>(lo) + 1);
    return lo + static_cast<int>(rng_.next() % span);
  }
  bool chance(double p) { return rng_.uniform() < p; }

 private:
  Rng rng_;
};

// Volume cost patterns q_j in [1, 100] (Eq. 13-16).
enum class VolumePattern { Flat, Random, Peak, Alternating, Ramp };

}  // namespace

Scenario random_scenario(uint64_t seed, const RandomScenarioOptions& o) {
  if (o.min_stations < 2 || o.max_stations > 1000 || o.min_stations > o.max_stations)
    throw Error("--stations A:B needs 2 <= A <= B <= 1000, got " + std::to_string(o.min_stations) + ":" +
                std::to_string(o.max_stations));
  if (o.buses && (*o.buses < 1 || *o.buses > 1000))
    throw Error("--buses must be in 1 ... 1000, got " + std::to_string(*o.buses));
  if (!(o.correlation >= 0 && o.correlation < 1))
    throw Error("--correlation must be in [0, 1), got " + format_double(o.correlation));

  Draw r(seed);
  Scenario s;
  s.name = "random-" + std::to_string(seed);
  const int n = r.whole(o.min_stations, o.max_stations);

  // Line-wide levels, then per-station variation around them (uneven run times).
  const double run_level = r.real(120.0, 360.0, 1.0);     // s
  const double demand_level = r.real(0.02, 0.10, 0.005);  // beta
  const double slack_level = r.real(4.0, 20.0, 1.0);      // s
  const double speed = r.real(3.5, 7.0, 0.1);             // m/s, mean running speed
  const double band = r.real(0.03, 0.10, 0.01);           // speed band, share of the mean
  const int max_signals = r.whole(0, 3);                  // signals per segment: 0 ... this
  const auto pattern = static_cast<VolumePattern>(r.whole(0, 4));
  const double q_low = r.real(1.0, 40.0, 1.0), q_high = r.real(q_low, 100.0, 1.0);

  s.control = ControlLimits{};  // b_max = g_max = 20 s, q_sat = 100 (model.md §2.5)
  DelayModel& d = s.delay;
  d.distribution = DelayDistribution::TruncatedNormal;
  d.mean = r.real(-2.0, 6.0, 0.5);
  d.std = r.real(4.0, 20.0, 0.5);
  d.min = -r.real(2.0, 10.0, 1.0);
  d.max = r.real(25.0, 60.0, 1.0);
  d.volume_shift = r.real(0.0, 20.0, 1.0);
  s.demand.distribution = DemandDistribution::Uniform;
  const double noise = r.real(0.0, 0.05, 0.005);
  s.demand.min = noise > 0 ? -noise : 0.0;  // never -0
  s.demand.max = noise;

  s.stations.resize(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j) {
    Station& st = s.stations[static_cast<size_t>(j)];
    st.run_time = std::max(60.0, round_to(run_level * r.real(0.5, 1.5, 0.01), 1.0));
    st.demand_rate = std::min(0.2, round_to(demand_level * r.real(0.3, 1.7, 0.01), 0.005));
    st.slack = round_to(slack_level * r.real(0.5, 1.5, 0.01), 1.0);
    st.length = round_to(st.run_time * speed, 1.0);
    st.speed_min = round_to(speed * (1.0 - band), 0.01);
    st.speed_max = round_to(speed * (1.0 + band), 0.01);
    const double u = static_cast<double>(j) / static_cast<double>(n);
    const auto volume = [&]() -> double {
      switch (pattern) {
        case VolumePattern::Flat: return q_high;
        case VolumePattern::Random: return r.real(q_low, q_high, 1.0);
        case VolumePattern::Peak: return q_low + (q_high - q_low) * (1.0 - std::fabs(2.0 * u - 1.0));
        case VolumePattern::Alternating: return j % 2 == 0 ? q_low : q_high;
        case VolumePattern::Ramp: return q_low + (q_high - q_low) * u;
      }
      return q_low;
    };
    st.volume_cost = std::clamp(round_to(volume(), 1.0), 1.0, 100.0);
    st.signals = r.whole(0, max_signals);
    // model.md §2.4: the shortest move r - n g_max - c_save + w_min must stay positive; keep
    // 10 s of margin by dropping signals where the segment is too short for them.
    const double rho = std::min(1.0, st.volume_cost / s.control.volume_saturation);
    const double c_save = (st.run_time - st.length / st.speed_max) * (1.0 - rho);
    while (st.signals > 0 &&
           st.run_time - st.signals * s.control.signal_max - c_save + d.min < 10.0)
      --st.signals;
  }

  // Service: loops, terminal rule, headway and fleet (model.md §2.2: with L >= 2, M H >= C).
  s.loops = r.chance(0.3) ? 1 : r.whole(2, 3);
  s.terminal = r.chance(0.5) ? TerminalRule::Schedule : TerminalRule::Layover;
  double beta_sum = 0.0, fixed = 0.0;  // C = H sum beta + sum (s + r)
  for (const Station& st : s.stations) {
    beta_sum += st.demand_rate;
    fixed += st.slack + st.run_time;
  }
  double headway = r.real(180.0, 900.0, 10.0);
  const int extra = r.whole(0, 2);
  const double one_loop_share = r.real(0.3, 1.0, 0.01);
  if (o.buses) {
    s.buses = *o.buses;
    // The least headway at which M buses cover the cycle: M H >= H sum beta + sum (s + r).
    if (s.loops >= 2) {
      const double room = s.buses - beta_sum;
      const double least = room > 0 ? std::ceil(fixed / room / 10.0) * 10.0 : 1e300;
      if (least > 900.0) s.loops = 1;  // too few buses to loop: one trip each
      else headway = std::max(headway, least);
    }
  } else {
    const int needed = static_cast<int>(std::ceil((headway * beta_sum + fixed) / headway));
    s.buses = s.loops >= 2 ? needed + extra
                           : std::max(2, static_cast<int>(std::round(needed * one_loop_share)));
  }
  s.headway = headway;
  // model.md §2.3: set, not drawn, so that every draw above is the same with or without it.
  d.correlation = o.correlation;
  const std::string flags = o.correlation != 0 ? " --correlation " + format_double(o.correlation) : "";
  s.description = "Generated by debunch scenario random --seed " + std::to_string(seed) + flags + " (" +
                  std::to_string(n) + " stations, " + std::to_string(s.buses) + " buses, " +
                  std::to_string(s.loops) + (s.loops == 1 ? " loop" : " loops") + ")";
  s.source = "random:" + std::to_string(seed);
  validate(s, s.source);
  return s;
}

}  // namespace debunch
