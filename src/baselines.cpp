#include "debunch/baselines.hpp"

#include <algorithm>

namespace debunch {

double predicted_arrival(const Simulation& sim, int bus, int visit) {
  const Schedule& s = sim.schedule();
  const int q = sim.last_visit(bus);
  if (q < 0) return s.arrival(bus, visit);  // not dispatched yet: on schedule
  // Last known arrival plus the scheduled stop and running times in between.
  return sim.record(bus, q).arrival + (s.arrival(bus, visit) - s.arrival(bus, q));
}

int next_service_visit(const Simulation& sim, int bus, int station) {
  const int n = sim.schedule().stations();
  const int last = sim.schedule().visits_per_bus() - 1;  // L*N: no service after it
  const int q = sim.last_visit(bus);
  // Smallest v > q with v mod N = station (q = -1: the first visit to the station).
  const int v = q + 1 + ((station - (q + 1) % n) % n + n) % n;
  return v < last ? v : -1;
}

Follower expected_follower(const DecisionContext& c) {
  const Simulation& sim = *c.simulation;
  Follower best;
  const int buses = c.schedule->scenario().buses;
  for (int b = 0; b < buses; ++b) {
    const int v = next_service_visit(sim, b, c.station);
    if (v < 0) continue;
    const double t = predicted_arrival(sim, b, v);
    // Earliest expected next arrival; ties to the lower bus index (SPEC 2.4 event order).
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
