// The arrival rules every world runs (model.md §2.4-2.6, 9): include/debunch/sim/arrival_rules.hpp.
#include "debunch/sim/arrival_rules.hpp"

#include <cmath>
#include <string>

#include "debunch/common/error.hpp"

namespace debunch {

Headways measure_headways(std::span<const double> previous, double arrival, double scheduled,
                          double headway, int downstream) {
  const double H = headway;
  const double a = arrival;
  const double e = a - scheduled;                                 // Eq. 5
  const int count = static_cast<int>(previous.size());
  const double h = count > 0 ? a - previous.back() : H + e;      // dummy bus on schedule
  const int kk = std::min(downstream, count);                     // k'
  double d_tilde = e;                                             // k' = 0: the dummy
  if (kk > 0) {
    d_tilde = 0.0;
    for (int m = 1; m <= kk; ++m) {
      const double d_m = a - previous[static_cast<size_t>(count - m)] - m * H;  // Eq. 7-8
      const double w_m = std::ldexp(1.0, m < kk ? -m : -(kk - 1));              // Eq. 10
      d_tilde += w_m * d_m;                                                     // Eq. 9
    }
  }
  return {h, e, d_tilde};
}

double layover(const Schedule& schedule, int station) {
  return station == 0 && schedule.scenario().terminal == TerminalRule::Layover ? schedule.recovery() : 0.0;
}

bool holds_to_schedule(const Scenario& scenario, int station) {
  if (station == 0) return scenario.terminal == TerminalRule::Schedule;
  return scenario.stations[static_cast<size_t>(station)].timepoint;
}

DecisionContext decision_context(const Schedule& schedule, const CorridorHistory& history,
                                 int bus, int visit, double time, const Headways& m,
                                 double dwell) {
  const Scenario& s = schedule.scenario();
  const int j = visit % schedule.stations();
  DecisionContext c;
  c.bus = bus;
  c.visit = visit;
  c.station = j;
  c.trip = visit / schedule.stations();
  c.terminal = j == 0;
  c.timepoint = j != 0 && s.stations[static_cast<size_t>(j)].timepoint;
  c.time = time;
  c.ready = time + dwell + layover(schedule, j);
  c.scheduled_arrival = schedule.arrival(bus, visit);
  c.scheduled_departure = schedule.departure(bus, visit);
  c.schedule_deviation = m.schedule_deviation;
  c.headway = m.headway;
  c.headway_deviation = m.headway - s.headway;  // Eq. 6
  c.weighted_headway_deviation = m.weighted_headway_deviation;
  c.dwell = dwell;
  c.ranges = &schedule.ranges(j);
  c.schedule = &schedule;
  c.history = &history;
  return c;
}

double departure_time(const DecisionContext& c, const Forces& u) {
  return departure(c.ready, u.hold, holds_to_schedule(c.schedule->scenario(), c.station), c.scheduled_departure);
}

CorridorState::CorridorState(const Schedule& schedule, SimulationOptions options, bool riders)
    : schedule_(&schedule), options_(options) {
  if (options_.downstream < 1) throw Error("downstream buses k must be at least 1");
  const Scenario& s = schedule.scenario();
  n_ = schedule.stations();
  visits_ = schedule.visits_per_bus();
  const size_t buses = static_cast<size_t>(s.buses);
  records_.resize(buses * static_cast<size_t>(visits_));
  last_visit_.assign(buses, -1);
  last_arrival_.assign(buses, 0.0);
  arrivals_.resize(static_cast<size_t>(n_) + 1);
  for (auto& list : arrivals_) list.reserve(buses * static_cast<size_t>(s.loops) + 1);
  landed_.reserve(buses);
  if (riders) riders_ = RiderQueues(schedule.riders(), s.buses, visits_);  // disabled without
}

void CorridorState::reset(uint64_t rider_seed) {
  std::fill(records_.begin(), records_.end(), VisitRecord{});
  for (auto& list : arrivals_) list.clear();
  std::fill(last_visit_.begin(), last_visit_.end(), -1);
  std::fill(last_arrival_.begin(), last_arrival_.end(), 0.0);
  landed_.clear();
  riders_.reset(rider_seed);  // nothing in the paper's mode
}

double CorridorState::arrival(int bus, int visit) const {
  const int buses = schedule_->scenario().buses;
  if (bus < 0 || bus >= buses) {
    throw Error("bus " + std::to_string(bus) + " is not in 0 ... " + std::to_string(buses - 1));
  }
  const int last = last_visit_[static_cast<size_t>(bus)];
  if (visit < 0 || visit > last) {
    throw Error("bus " + std::to_string(bus) + " has not arrived at visit " + std::to_string(visit) +
                " yet (its last visit so far is " + std::to_string(last) + "); controllers see only the past");
  }
  return record(bus, visit).arrival;
}

const std::vector<double>& CorridorState::arrivals_at(int visit) const {
  return arrivals_[static_cast<size_t>(arrival_group(visit, n_))];
}

bool CorridorState::arrive(int bus, int visit, double time) {
  const Scenario& s = schedule_->scenario();
  const double H = s.headway;
  const int i = bus, p = visit;
  const double a = time;
  VisitRecord& r = record(i, p);
  bus_ = i;
  visit_ = p;

  // Headways against the previous arrivals A(1), A(2), ... (model.md §2.4, Eq. 5-10).
  const double t = schedule_->arrival(i, p);
  std::vector<double>& prev = arrivals_[static_cast<size_t>(arrival_group(p, n_))];
  measured_ = measure_headways(prev, a, t, H, options_.downstream);
  const Headways& m = measured_;
  prev.push_back(a);
  last_visit_[static_cast<size_t>(i)] = p;
  last_arrival_[static_cast<size_t>(i)] = a;
  r.scheduled_arrival = t;
  r.arrival = a;
  r.headway = m.headway;
  r.schedule_deviation = m.schedule_deviation;
  r.headway_deviation = m.headway - H;  // Eq. 6
  r.weighted_headway_deviation = m.weighted_headway_deviation;

  // The reward of the move p-1 -> p lands now (model.md §2.6, Eq. 11-13).
  if (p > 0) {
    VisitRecord& from = record(i, p - 1);
    const MoveCostWeights w = move_cost_weights(s.reward, s.stations[static_cast<size_t>((p - 1) % n_)].volume_cost);
    from.cost = move_cost(w, m.schedule_deviation, m.weighted_headway_deviation, from.u);
    from.reward = std::exp(-from.cost);
    landed_.push_back({i, p - 1, from.reward, from.cost, p == visits_ - 1});
  }
  queue_ = riders_.enabled() ? riders_.serve(i, p, a, r) : 0;  // model.md §9 steps 1-3
  return p < visits_ - 1;  // the bus's run ends at its last visit
}

const DecisionContext& CorridorState::decide(double demand_noise, std::optional<double> observed) {
  const int i = bus_, p = visit_;
  VisitRecord& r = record(i, p);
  // Dwell and ready time; the controller decides next (model.md §2.4). Passenger mode: the
  // door rule of model.md §9 step 4, and no demand noise.
  const bool riders = riders_.enabled();
  const double noise = riders ? 0.0 : demand_noise;
  const double dwell = riders ? schedule_->riders().dwell(r.boardings, r.alightings)
                       : observed ? *observed
                                  : demand_dwell(schedule_->scenario().stations[static_cast<size_t>(p % n_)].demand_rate,
                                                 noise, measured_.headway);
  r.dwell = dwell;  // the delay w of the move is recorded when it happens
  r.demand_noise = noise;
  r.has_move = true;
  ctx_ = decision_context(*schedule_, *this, i, p, r.arrival, measured_, dwell);
  ctx_.queue = queue_;
  ctx_.boardings = r.boardings;
  ctx_.alightings = r.alightings;
  ctx_.load = r.load;
  return ctx_;
}

double CorridorState::depart(const Forces& u) {
  VisitRecord& r = record(ctx_.bus, ctx_.visit);
  r.u = clip_forces(u, *ctx_.ranges, options_.mask);  // model.md §2.5
  r.departure = departure_time(ctx_, r.u);
  return r.departure;
}

void CorridorState::departed(int bus, int visit, double departure) {
  if (riders_.enabled()) {
    riders_.departed(visit % n_, departure,
                     static_cast<size_t>(bus) * static_cast<size_t>(visits_) + static_cast<size_t>(visit));
  }
}

void CorridorState::finish() {
  if (riders_.enabled()) riders_.count_unserved(records_);
}

}  // namespace debunch
