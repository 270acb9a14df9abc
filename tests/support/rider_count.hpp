// An independent count of the riders of model.md §9 for tests: given the arrival (and
// departure) times a run recorded, replay the rider streams straight from RiderModel's
// draws (gap, destination) with plain per-rider bookkeeping, and say what every visit's
// queue, boardings, alightings, load, left behind, first denials and waits must be, and
// every station's unserved riders. It shares no code with RiderQueues.
#pragma once

#include <algorithm>
#include <climits>
#include <cstdint>
#include <tuple>
#include <vector>

#include "debunch/sim/simulation.hpp"

namespace debunch::testing {

struct RiderVisit {
  int queue = 0, boardings = 0, alightings = 0, load = 0, left_behind = 0, first_denied = 0;
  double wait = 0.0;
};

struct RiderCount {
  std::vector<RiderVisit> visits;  // [bus * visits + visit], as the records
  std::vector<int> unserved;       // per station
  std::vector<double> last_departure;  // per station
};

inline RiderCount count_riders(const Schedule& sch, uint64_t seed, const std::vector<VisitRecord>& rec) {
  const RiderModel& rm = sch.riders();
  const Scenario& s = sch.scenario();
  const int n = sch.stations(), visits = sch.visits_per_bus(), buses = s.buses;
  const int capacity = s.passengers->capacity > 0 ? s.passengers->capacity : INT_MAX;
  RiderCount out;
  out.visits.resize(rec.size());
  out.unserved.assign(static_cast<size_t>(n), 0);
  out.last_departure.assign(static_cast<size_t>(n), -1e300);
  double horizon = 0.0;
  for (int i = 0; i < buses; ++i)
    for (int p = 0; p < visits; ++p) {
      const VisitRecord& r = rec[static_cast<size_t>(i * visits + p)];
      horizon = std::max(horizon, r.arrival);
      if (r.has_move) {
        double& last = out.last_departure[static_cast<size_t>(p % n)];
        last = std::max(last, r.departure);
        horizon = std::max(horizon, r.departure);
      }
    }
  // Every station's stream up to the horizon: tau_{j,k} = tau_start,j + X_0 + ... + X_k.
  std::vector<std::vector<double>> tau(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j) {
    double t = rm.start(j);
    for (uint32_t k = 0;; ++k) {
      t += rm.gap(seed, j, k);
      if (t > horizon) break;
      tau[static_cast<size_t>(j)].push_back(t);
    }
  }
  // Visits in event order: time, ties by bus (model.md §2.4).
  std::vector<std::tuple<double, int, int>> order;
  for (int i = 0; i < buses; ++i)
    for (int p = 0; p < visits; ++p) order.emplace_back(rec[static_cast<size_t>(i * visits + p)].arrival, i, p);
  std::sort(order.begin(), order.end());
  std::vector<std::vector<int>> riding(static_cast<size_t>(buses));  // destinations of the riders aboard
  std::vector<size_t> boarded(static_cast<size_t>(n), 0);            // riders 0 ... boarded-1 are gone
  std::vector<std::vector<char>> denied(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j) denied[static_cast<size_t>(j)].assign(tau[static_cast<size_t>(j)].size(), 0);
  for (const auto& [a, i, p] : order) {
    const int j = p % n;
    RiderVisit& v = out.visits[static_cast<size_t>(i * visits + p)];
    std::vector<int>& bus = riding[static_cast<size_t>(i)];
    // Alighting: riders bound for j; everyone at the terminal.
    const auto stays = [&](int d) { return j != 0 && d != j; };
    const auto kept = std::stable_partition(bus.begin(), bus.end(), stays);
    v.alightings = static_cast<int>(bus.end() - kept);
    bus.erase(kept, bus.end());
    if (p < visits - 1) {
      const std::vector<double>& t = tau[static_cast<size_t>(j)];
      const size_t arrived = static_cast<size_t>(std::upper_bound(t.begin(), t.end(), a) - t.begin());
      size_t& first = boarded[static_cast<size_t>(j)];
      v.queue = static_cast<int>(arrived - first);
      v.boardings = std::min(v.queue, std::max(0, capacity - static_cast<int>(bus.size())));
      for (int b = 0; b < v.boardings; ++b, ++first) {
        bus.push_back(rm.destination(seed, j, static_cast<uint32_t>(first)));
        v.wait += a - t[first];
      }
      v.left_behind = v.queue - v.boardings;
      for (size_t k = first; k < arrived; ++k) {
        char& d = denied[static_cast<size_t>(j)][k];
        v.first_denied += d == 0;
        d = 1;
      }
    }
    v.load = p < visits - 1 ? static_cast<int>(bus.size()) : 0;
  }
  // Unserved: riders who came before the station's last departure and never boarded.
  for (int j = 0; j < n; ++j) {
    const std::vector<double>& t = tau[static_cast<size_t>(j)];
    const double end = out.last_departure[static_cast<size_t>(j)];
    for (size_t k = boarded[static_cast<size_t>(j)]; k < t.size(); ++k) out.unserved[static_cast<size_t>(j)] += t[k] < end;
  }
  return out;
}

}  // namespace debunch::testing
