#include "debunch/sim/live_corridor.hpp"

#include <cmath>
#include <cstdio>
#include <string>

namespace debunch {

namespace {
std::string num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}
}  // namespace

LiveCorridor::LiveCorridor(const Schedule& schedule, Controller& controller, SimulationOptions base)
    : schedule_(&schedule), controller_(&controller), options_(options_for(controller, base)) {
  if (options_.downstream < 1) throw Error("downstream buses k must be at least 1");
  const Scenario& s = schedule.scenario();
  n_ = schedule.stations();
  visits_ = schedule.visits_per_bus();
  arrival_.assign(static_cast<size_t>(s.buses) * static_cast<size_t>(visits_), 0.0);
  last_visit_.assign(static_cast<size_t>(s.buses), -1);
  last_arrival_.assign(static_cast<size_t>(s.buses), 0.0);
  by_group_.resize(static_cast<size_t>(n_) + 1);
  controller.reset();
}

double LiveCorridor::arrival(int bus, int visit) const {
  const int buses = schedule_->scenario().buses;
  if (bus < 0 || bus >= buses) {
    throw Error("bus " + std::to_string(bus) + " is not in 0 ... " + std::to_string(buses - 1));
  }
  const int last = last_visit_[static_cast<size_t>(bus)];
  if (visit < 0 || visit > last) {
    throw Error("bus " + std::to_string(bus) + " has not arrived at visit " + std::to_string(visit) +
                " yet (its last visit so far is " + std::to_string(last) + "); controllers see only the past");
  }
  return arrival_[static_cast<size_t>(bus) * static_cast<size_t>(visits_) + static_cast<size_t>(visit)];
}

const std::vector<double>& LiveCorridor::arrivals_at(int visit) const {
  return by_group_[static_cast<size_t>(arrival_group(visit, n_))];
}

// The visit an event is at: its own, or the bus's next one, which must be at `station`.
// Visits come in order, one after the other, for each bus.
int LiveCorridor::resolve_visit(const ArrivalEvent& ev) const {
  const int last = last_visit_[static_cast<size_t>(ev.bus)];
  const std::string bus = "bus " + std::to_string(ev.bus);
  if (ev.station && (*ev.station < 0 || *ev.station >= n_)) {
    throw ArrivalRefused("station", "station " + std::to_string(*ev.station) + " is not in 0 ... " +
                                        std::to_string(n_ - 1), false);
  }
  if (ev.visit && (*ev.visit < 0 || *ev.visit >= visits_)) {
    throw ArrivalRefused("visit", "visit " + std::to_string(*ev.visit) + " is not in 0 ... " +
                                      std::to_string(visits_ - 1) + " (L*N visits per bus)", false);
  }
  if (ev.visit && ev.station && *ev.visit % n_ != *ev.station) {
    throw ArrivalRefused("station", "visit " + std::to_string(*ev.visit) + " is at station " +
                                        std::to_string(*ev.visit % n_) + ", not " +
                                        std::to_string(*ev.station), false);
  }
  if (!ev.visit && !ev.station) throw ArrivalRefused("visit", "give \"visit\" or \"station\"", false);
  const int next = last + 1;
  if (next >= visits_) {
    throw ArrivalRefused("visit", bus + " has made its last visit " + std::to_string(last) + " already", true);
  }
  const int visit = ev.visit ? *ev.visit : next;
  if (visit <= last) {
    throw ArrivalRefused("visit", bus + " arrived at visit " + std::to_string(visit) +
                                      " already (its last visit is " + std::to_string(last) + ")", true);
  }
  if (visit > next) {
    throw ArrivalRefused("visit", bus + " has not arrived at visit " + std::to_string(next) +
                                      " yet; visits come in order, so visit " + std::to_string(visit) +
                                      " cannot be next", true);
  }
  if (ev.station && !ev.visit && *ev.station != next % n_) {
    throw ArrivalRefused("station", bus + "'s next visit " + std::to_string(next) + " is at station " +
                                        std::to_string(next % n_) + ", not " + std::to_string(*ev.station),
                         true);
  }
  return visit;
}

LiveDecision LiveCorridor::arrive(const ArrivalEvent& ev) {
  const Scenario& s = schedule_->scenario();
  if (ev.bus < 0 || ev.bus >= s.buses) {
    throw ArrivalRefused("bus", "bus " + std::to_string(ev.bus) + " is not in 0 ... " +
                                    std::to_string(s.buses - 1), false);
  }
  if (!std::isfinite(ev.time) || ev.time < 0.0) {
    throw ArrivalRefused("time", "time must be a finite number of seconds >= 0, not " + num(ev.time), false);
  }
  if (ev.dwell && (!std::isfinite(*ev.dwell) || *ev.dwell < 0.0)) {
    throw ArrivalRefused("dwell", "dwell must be a finite number of seconds >= 0, not " + num(*ev.dwell), false);
  }
  const int p = resolve_visit(ev);
  const int i = ev.bus;
  const int j = p % n_;
  const double a = ev.time;
  const size_t bi = static_cast<size_t>(i);
  if (p > 0 && !(a > last_arrival_[bi])) {
    throw ArrivalRefused("time", "bus " + std::to_string(i) + " arrived at visit " + std::to_string(p - 1) +
                                     " at " + num(last_arrival_[bi]) + " s; its arrival at visit " +
                                     std::to_string(p) + " must be later, not " + num(a) + " s",
                         true);
  }
  std::vector<double>& prev = by_group_[static_cast<size_t>(arrival_group(p, n_))];
  if (!prev.empty() && a < prev.back()) {  // SPEC 2.4: headways are in event order
    throw ArrivalRefused("time", "stale: the line's last arrival at station " + std::to_string(j) + " was at " +
                                     num(prev.back()) + " s, later than this one at " + num(a) + " s",
                         true);
  }

  // Measured as in the simulator (SPEC 2.4, Eq. 5-10).
  const Headways m = measure_headways(prev, a, schedule_->arrival(i, p), s.headway, options_.downstream);
  prev.push_back(a);
  arrival_[bi * static_cast<size_t>(visits_) + static_cast<size_t>(p)] = a;
  last_visit_[bi] = p;
  last_arrival_[bi] = a;
  ++arrivals_count_;

  LiveDecision out;
  out.bus = i;
  out.visit = p;
  out.station = j;
  out.time = a;
  out.headway = m.headway;
  out.schedule_deviation = m.schedule_deviation;
  out.headway_deviation = m.headway - s.headway;  // Eq. 6
  out.weighted_headway_deviation = m.weighted_headway_deviation;
  const Station& st = s.stations[static_cast<size_t>(j)];
  if (p == visits_ - 1) {  // the bus's run ends here: nothing to decide
    out.final = true;
    out.dwell = ev.dwell.value_or(0.0);
    out.depart_at = a + out.dwell;
    return out;
  }
  // D = max(0, beta h): the planned dwell when none was observed (SPEC 2.4).
  const double dwell = ev.dwell ? *ev.dwell : std::max(0.0, st.demand_rate * m.headway);
  const DecisionContext ctx = decision_context(*schedule_, *this, i, p, a, m, dwell);
  const Forces u = clip_forces(controller_->decide(ctx), *ctx.ranges, options_.mask);  // SPEC 2.5
  out.dwell = dwell;
  out.u = u;
  out.depart_at = departure_time(ctx, u);
  out.speed_advice = st.length / (st.run_time + u.cruise);
  return out;
}

}  // namespace debunch
