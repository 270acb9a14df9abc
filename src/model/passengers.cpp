#include "debunch/model/passengers.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <limits>

#include "debunch/sim/records.hpp"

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
    start_[j] = bus0_arrival[j] - s.headway;  // model.md §9: tau_start,j = t_j^0 - H
  }
}

// Riders of the terminal ride m = 1 ... N-1, of station j > 0 m = 1 ... N-j: nobody rides
// through the terminal (model.md §9).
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

RiderQueues::RiderQueues(const RiderModel& model, int buses, int visits) {
  if (!model.enabled()) return;
  model_ = &model;
  n_ = model.stations();
  visits_ = visits;
  stations_.resize(static_cast<size_t>(n_));
  aboard_.resize(static_cast<size_t>(buses) * static_cast<size_t>(n_));
  load_.resize(static_cast<size_t>(buses));
}

void RiderQueues::reset(uint64_t seed) {
  if (!enabled()) return;
  const RiderModel& rm = *model_;
  keys_ = RiderModel::keys(seed);
  for (int j = 0; j < n_; ++j) {
    StationRiders& st = stations_[static_cast<size_t>(j)];
    st.waiting.clear();
    st.head = 0;
    st.arrived = st.boarded = st.denied_upto = 0;
    st.next_tau = rm.start(j) + rm.gap(keys_, j, 0);  // tau_{j,0}
    st.last_departure = -INFINITY;
    st.last_record = 0;
  }
  std::fill(aboard_.begin(), aboard_.end(), 0);
  std::fill(load_.begin(), load_.end(), 0);
}

// model.md §9 steps 1-3 at the arrival of bus i at visit p (station j, time a).
int RiderQueues::serve(int bus, int visit, double arrival, VisitRecord& r) {
  const int i = bus, p = visit;
  const double a = arrival;
  const RiderModel& rm = *model_;
  const int j = p % n_;
  int* aboard = &aboard_[static_cast<size_t>(i) * static_cast<size_t>(n_)];
  int& load = load_[static_cast<size_t>(i)];
  // 1. Alighting: riders bound for j; at the terminal (a return, or the last visit) that is
  // everyone aboard, as nobody rides through it.
  int alight = aboard[j];
  aboard[j] = 0;
  if (j == 0 && alight != load) {
    alight = load;
    std::fill(aboard, aboard + n_, 0);
  }
  load -= alight;
  r.alightings = alight;
  if (p == visits_ - 1) return 0;  // no boarding at the last visit L*N
  // 2. Boarding, first come first served: the riders with tau <= a not yet boarded.
  StationRiders& st = stations_[static_cast<size_t>(j)];
  while (st.next_tau <= a) {
    st.waiting.push_back(st.next_tau);
    ++st.arrived;
    st.next_tau += rm.gap(keys_, j, st.arrived);
  }
  const int queue = static_cast<int>(st.arrived - st.boarded);
  const int board = std::min(queue, std::max(0, rm.capacity() - load));
  double wait = 0.0;
  const double* tau = st.waiting.data() + st.head;
  for (int b = 0; b < board; ++b) {
    wait += a - tau[b];
    ++aboard[rm.destination(keys_, j, st.boarded + static_cast<uint32_t>(b))];
  }
  st.head += static_cast<size_t>(board);
  st.boarded += static_cast<uint32_t>(board);
  load += board;
  if (st.head == st.waiting.size()) {
    st.waiting.clear();
    st.head = 0;
  } else if (st.head > 1024 && 2 * st.head > st.waiting.size()) {
    st.waiting.erase(st.waiting.begin(), st.waiting.begin() + static_cast<std::ptrdiff_t>(st.head));
    st.head = 0;
  }
  // 3. Left behind: each counts one denied boarding; the riders left behind here form the
  // arrival-order range [boarded, arrived), of which [boarded, denied_upto) were counted.
  const int left = queue - board;
  if (left > 0) {
    r.first_denied = static_cast<int>(st.arrived - std::max(st.boarded, st.denied_upto));
    st.denied_upto = st.arrived;
  }
  r.boardings = board;
  r.load = load;
  r.left_behind = left;
  r.wait = wait;
  return queue;
}

void RiderQueues::departed(int station, double departure, size_t record) {
  StationRiders& st = stations_[static_cast<size_t>(station)];
  if (departure >= st.last_departure) {
    st.last_departure = departure;
    st.last_record = record;
  }
}

void RiderQueues::count_unserved(std::vector<VisitRecord>& records) const {
  if (!enabled()) return;
  const RiderModel& rm = *model_;
  for (int j = 0; j < n_; ++j) {
    const StationRiders& st = stations_[static_cast<size_t>(j)];
    if (!(st.last_departure > -INFINITY)) continue;
    const double end = st.last_departure;
    int count = 0;
    for (size_t q = st.head; q < st.waiting.size(); ++q) count += st.waiting[q] < end;
    double tau = st.next_tau;
    uint32_t k = st.arrived;
    while (tau < end) {
      ++count;
      tau += rm.gap(keys_, j, ++k);
    }
    records[st.last_record].unserved = count;
  }
}

}  // namespace debunch
