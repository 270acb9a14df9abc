#include "debunch/control/baselines.hpp"

#include <algorithm>
#include <span>

namespace debunch {

namespace {
// The two rules below for a bus whose last known arrival is a_q at visit q (q = -1: none).
double predicted(const Schedule& s, int bus, int q, double a_q, int visit) {
  if (q < 0) return s.arrival(bus, visit);  // not dispatched yet: on schedule
  // Last known arrival plus the scheduled stop and running times in between.
  return a_q + (s.arrival(bus, visit) - s.arrival(bus, q));
}

int next_service(const Schedule& s, int q, int station) {
  const int n = s.stations();
  const int last = s.visits_per_bus() - 1;  // L*N: no service after it
  // Smallest v > q with v mod N = station (q = -1: the first visit to the station).
  const int v = q + 1 + ((station - (q + 1) % n) % n + n) % n;
  return v < last ? v : -1;
}
}  // namespace

double predicted_arrival(const CorridorHistory& history, int bus, int visit) {
  const int q = history.last_visit(bus);
  return predicted(history.schedule(), bus, q, q < 0 ? 0.0 : history.arrival(bus, q), visit);
}

int next_service_visit(const CorridorHistory& history, int bus, int station) {
  return next_service(history.schedule(), history.last_visit(bus), station);
}

Follower expected_follower(const DecisionContext& c) {
  // One look at the history for every bus (two virtual calls per decision).
  const std::span<const int> last = c.history->last_visits();
  const std::span<const double> at = c.history->last_arrivals();
  const Schedule& s = *c.schedule;
  Follower best;
  const int buses = s.scenario().buses;
  for (int b = 0; b < buses; ++b) {
    const int q = last[static_cast<size_t>(b)];
    const int v = next_service(s, q, c.station);
    if (v < 0) continue;
    const double t = predicted(s, b, q, at[static_cast<size_t>(b)], v);
    // Earliest expected next arrival; ties to the lower bus index (model.md §2.4 event order).
    if (best.bus < 0 || t < best.arrival) best = {b, v, t};
  }
  return best;
}

double backward_headway(const DecisionContext& c) {
  const Follower f = expected_follower(c);
  if (f.bus < 0) return c.schedule->scenario().headway - c.schedule_deviation;  // dummy
  return std::max(0.0, f.arrival - c.time);
}

Forces BackwardHolding::decide(const DecisionContext& c) {
  const Scenario& s = c.schedule->scenario();
  const double slack = s.stations[static_cast<size_t>(c.station)].slack;
  const double b = backward_headway(c);
  return {c.ranges->hold.clip(slack + gain_ * (b - s.headway)), 0.0, 0.0};
}

Forces TwoWayCruise::decide(const DecisionContext& c) {
  const double b = backward_headway(c);
  return {0.0, 0.0, c.ranges->cruise.clip(0.5 * gain_ * (b - c.headway))};
}

}  // namespace debunch
