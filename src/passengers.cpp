#include "debunch/passengers.hpp"

#include <climits>
#include <cmath>
#include <limits>

namespace debunch {

RiderModel::RiderModel(const Scenario& s, const std::vector<double>& bus0_arrival) {
  if (!s.passengers) return;
  const Passengers& px = *s.passengers;
  enabled_ = true;
  serial_ = px.doors == DoorRule::Serial;
  n_ = s.station_count();
  capacity_ = px.capacity > 0 ? px.capacity : INT_MAX;
  board_time_ = px.board_time;
  alight_time_ = px.alight_time;
  dead_time_ = px.dead_time;
  rate_ = px.arrival_rate;
  share_ = px.alight_share;
  inv_rate_.resize(rate_.size());
  start_.resize(rate_.size());
  for (size_t j = 0; j < rate_.size(); ++j) {
    inv_rate_[j] = rate_[j] > 0 ? 1.0 / rate_[j] : std::numeric_limits<double>::infinity();
    start_[j] = bus0_arrival[j] - s.headway;  // SPEC 9: tau_start,j = t_j^0 - H
  }
}

// Riders of the terminal ride m = 1 ... N-1, of station j > 0 m = 1 ... N-j: nobody rides
// through the terminal (SPEC 9).
int RiderModel::destination(const Keys& keys, int station, uint32_t k) const {
  const double u = to_unit_open(mix64(keys.destination ^ (static_cast<uint64_t>(station) << 32 | k)));
  const int last = station == 0 ? n_ - 1 : n_ - station;
  double cum = 0.0, survive = 1.0;
  for (int m = 1; m < last; ++m) {
    const int d = station + m;  // < N: the walk stops before the terminal
    const double a = share_[static_cast<size_t>(d)];
    cum += survive * a;
    if (u < cum) return d;
    survive *= 1.0 - a;
  }
  return (station + last) % n_;
}

std::vector<double> RiderModel::destination_pmf(int station) const {
  std::vector<double> p(static_cast<size_t>(n_), 0.0);
  const int last = station == 0 ? n_ - 1 : n_ - station;
  double survive = 1.0;
  for (int m = 1; m < last; ++m) {
    const double a = share_[static_cast<size_t>(station) + static_cast<size_t>(m)];
    p[static_cast<size_t>(m)] = survive * a;
    survive *= 1.0 - a;
  }
  p[static_cast<size_t>(last)] = survive;
  return p;
}

}  // namespace debunch
