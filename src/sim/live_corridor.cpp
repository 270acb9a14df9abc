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
    : controller_(&controller), state_(schedule, options_for(controller, base), false) {
  n_ = schedule.stations();
  visits_ = schedule.visits_per_bus();
  state_.reset(0);
  controller.reset();
}

// The visit an event is at: its own, or the bus's next one, which must be at `station`.
// Visits come in order, one after the other, for each bus.
int LiveCorridor::resolve_visit(const ArrivalEvent& ev) const {
  const int last = state_.last_visit(ev.bus);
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
  const Scenario& s = state_.schedule().scenario();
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
  const double last_arrival = state_.last_arrivals()[static_cast<size_t>(i)];
  if (p > 0 && !(a > last_arrival)) {
    throw ArrivalRefused("time", "bus " + std::to_string(i) + " arrived at visit " + std::to_string(p - 1) +
                                     " at " + num(last_arrival) + " s; its arrival at visit " +
                                     std::to_string(p) + " must be later, not " + num(a) + " s",
                         true);
  }
  const std::vector<double>& prev = state_.arrivals_at(p);
  if (!prev.empty() && a < prev.back()) {  // model.md §2.4: headways are in event order
    throw ArrivalRefused("time", "stale: the line's last arrival at station " + std::to_string(j) + " was at " +
                                     num(prev.back()) + " s, later than this one at " + num(a) + " s",
                         true);
  }

  // The arrival rules, as in every world (arrival_rules.hpp).
  const bool moves = state_.arrive(i, p, a);
  ++arrivals_count_;
  const VisitRecord& r = state_.record(i, p);
  LiveDecision out;
  out.bus = i;
  out.visit = p;
  out.station = j;
  out.time = a;
  out.headway = r.headway;
  out.schedule_deviation = r.schedule_deviation;
  out.headway_deviation = r.headway_deviation;
  out.weighted_headway_deviation = r.weighted_headway_deviation;
  if (!moves) {  // the bus's run ends here: nothing to decide
    out.final = true;
    out.dwell = ev.dwell.value_or(0.0);
    out.depart_at = a + out.dwell;
    return out;
  }
  // D: the observed dwell, else the planned beta_j h (model.md §2.4).
  const DecisionContext& ctx = state_.decide(0.0, ev.dwell);
  out.depart_at = state_.depart(controller_->decide(ctx));
  out.dwell = r.dwell;
  out.u = r.u;
  const Station& st = s.stations[static_cast<size_t>(j)];
  out.speed_advice = st.length / (st.run_time + out.u.cruise);
  return out;
}

}  // namespace debunch
