#include "debunch/model/schedule.hpp"

#include <algorithm>

namespace debunch {

Schedule::Schedule(Scenario scenario) : scenario_(std::move(scenario)) {
  const Scenario& s = scenario_;
  n_ = s.station_count();
  visits_ = s.visits_per_bus();
  h_ = s.headway;

  // model.md §2.2: C = sum_j (beta_j H + s_j + r_j); R = max(0, M H - C).
  cycle_ = 0.0;
  for (const Station& st : s.stations) cycle_ += st.demand_rate * h_ + st.slack + st.run_time;
  recovery_ = std::max(0.0, s.buses * h_ - cycle_);

  // Eq. 1 with the layover R at every terminal visit, for bus 0; bus i adds i H.
  t_.resize(static_cast<size_t>(visits_));
  dep_.resize(static_cast<size_t>(visits_));
  double t = 0.0;
  for (int p = 0; p < visits_; ++p) {
    const Station& st = s.stations[static_cast<size_t>(p % n_)];
    const double stop = st.demand_rate * h_ + st.slack + (p % n_ == 0 ? recovery_ : 0.0);
    t_[static_cast<size_t>(p)] = t;
    dep_[static_cast<size_t>(p)] = t + stop;
    t += stop + st.run_time;
  }

  riders_ = RiderModel(s, t_);  // model.md §9 (disabled without [passengers])

  // model.md §2.5: feasible ranges per segment.
  ranges_.resize(static_cast<size_t>(n_));
  rho_.resize(static_cast<size_t>(n_));
  for (int j = 0; j < n_; ++j) {
    const Station& st = s.stations[static_cast<size_t>(j)];
    const double rho = std::min(1.0, st.volume_cost / s.control.volume_saturation);
    rho_[static_cast<size_t>(j)] = rho;
    SegmentRanges& r = ranges_[static_cast<size_t>(j)];
    r.hold = {0.0, s.control.hold_max};                              // Eq. 17
    const double g = st.signals * s.control.signal_max;              // Eq. 18, n_j signals
    r.signal = {-g, g};
    const double c_save = (st.run_time - st.length / st.speed_max) * (1.0 - rho);
    const double c_relax = st.length / st.speed_min - st.run_time;  // Eq. 19-21 as decided
    r.cruise = {-std::max(0.0, c_save), std::max(0.0, c_relax)};
  }
}

Forces clip_forces(const Forces& u, const SegmentRanges& ranges, const StrategyMask& mask) {
  // A NaN from a controller becomes 0 before clipping, never a NaN in the run.
  auto finite = [](double x) { return x == x ? x : 0.0; };
  Forces c;
  c.hold = mask.hold ? ranges.hold.clip(finite(u.hold)) : 0.0;
  c.signal = mask.signal ? ranges.signal.clip(finite(u.signal)) : 0.0;
  c.cruise = mask.cruise ? ranges.cruise.clip(finite(u.cruise)) : 0.0;
  return c;
}

}  // namespace debunch
