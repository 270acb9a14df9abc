#include "debunch/sim/simulation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "debunch/common/error.hpp"

namespace debunch {

namespace {
// Min-heap order: earlier time first, ties by lower bus index (SPEC 2.4).
bool later(const auto& x, const auto& y) {
  return x.time > y.time || (x.time == y.time && x.bus > y.bus);
}

// The clock passed kMaxClock: the dwell beta~ h (SPEC 2.4) fed the headway without bound.
[[noreturn]] void diverged(const Scenario& s, int bus, int visit, double time) {
  double load = 0.0;  // sum_j beta_j: seconds of dwell per second of headway, per loop
  for (const Station& st : s.stations) load += st.demand_rate;
  throw Error((s.source.empty() ? s.name : s.source) + ": the run diverged: bus " + std::to_string(bus) + " would reach visit " +
              std::to_string(visit) + " at " + fmt::format("{:.3g}", time) + " s, past the limit of " +
              fmt::format("{:g}", kMaxClock) +
              " s. Dwell grows with the headway faster than the loop absorbs it (sum of " +
              (s.passengers ? "[passengers].arrival_rate x board_time " : "[stations].demand_rate ") +
              fmt::format("{:.4g}", load) + " with " + std::to_string(s.buses) + " buses); lower " +
              (s.passengers ? "arrival_rate or board_time" : "demand_rate or the demand noise") +
              ", or add buses");
}
}  // namespace

Simulation::Simulation(const Schedule& schedule, SimulationOptions options)
    : schedule_(&schedule), options_(options) {
  if (options_.downstream < 1) throw Error("downstream buses k must be at least 1");
  const Scenario& s = schedule.scenario();
  n_ = schedule.stations();
  visits_ = schedule.visits_per_bus();
  records_.resize(static_cast<size_t>(s.buses) * static_cast<size_t>(visits_));
  next_visit_.resize(static_cast<size_t>(s.buses));
  last_visit_.resize(static_cast<size_t>(s.buses));
  last_arrival_.resize(static_cast<size_t>(s.buses));
  arrivals_.resize(static_cast<size_t>(n_) + 1);
  for (auto& list : arrivals_) list.reserve(static_cast<size_t>(s.buses) * static_cast<size_t>(s.loops) + 1);
  heap_.reserve(static_cast<size_t>(s.buses));
  landed_.reserve(static_cast<size_t>(s.buses));
  riders_ = RiderQueues(schedule.riders(), s.buses, visits_);  // SPEC 9 (disabled without)
}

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

DecisionContext decision_context(const Schedule& schedule, const CorridorHistory& history,
                                 int bus, int visit, double time, const Headways& m,
                                 double dwell) {
  const Scenario& s = schedule.scenario();
  const int j = visit % schedule.stations();
  const bool terminal = j == 0;
  const double layover =
      terminal && s.terminal == TerminalRule::Layover ? schedule.recovery() : 0.0;
  DecisionContext c;
  c.bus = bus;
  c.visit = visit;
  c.station = j;
  c.trip = visit / schedule.stations();
  c.terminal = terminal;
  c.time = time;
  c.ready = time + dwell + layover;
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
  double dep = c.ready + u.hold;
  if (c.terminal && c.schedule->scenario().terminal == TerminalRule::Schedule) {
    dep = std::max(dep, c.scheduled_departure);  // the terminal rule, whatever the controller
  }
  return dep;
}

double Simulation::arrival(int bus, int visit) const {
  const Scenario& s = schedule_->scenario();
  if (bus < 0 || bus >= s.buses) {
    throw Error("bus " + std::to_string(bus) + " is not in 0 ... " + std::to_string(s.buses - 1));
  }
  const int last = last_visit_[static_cast<size_t>(bus)];
  if (visit < 0 || visit > last) {
    throw Error("bus " + std::to_string(bus) + " has not arrived at visit " +
                std::to_string(visit) + " yet (its last visit so far is " +
                std::to_string(last) + "); controllers see only the past");
  }
  return record(bus, visit).arrival;
}

const std::vector<double>& Simulation::arrivals_at(int visit) const {
  return arrivals_[static_cast<size_t>(arrival_group(visit, n_))];
}

void Simulation::push(Event e) {
  heap_.push_back(e);
  std::push_heap(heap_.begin(), heap_.end(), later<Event, Event>);
}

Simulation::Event Simulation::pop() {
  std::pop_heap(heap_.begin(), heap_.end(), later<Event, Event>);
  Event e = heap_.back();
  heap_.pop_back();
  return e;
}

void Simulation::reset(const Trace& trace) {
  const Scenario& s = schedule_->scenario();
  if (trace.buses != s.buses || trace.moves != visits_ - 1) {
    throw Error("trace has " + std::to_string(trace.buses) + " buses x " +
                std::to_string(trace.moves) + " moves, the scenario needs " +
                std::to_string(s.buses) + " x " + std::to_string(visits_ - 1));
  }
  trace_ = &trace;
  std::fill(records_.begin(), records_.end(), VisitRecord{});
  for (auto& list : arrivals_) list.clear();
  heap_.clear();
  landed_.clear();
  for (int i = 0; i < s.buses; ++i) {
    next_visit_[static_cast<size_t>(i)] = 0;
    last_visit_[static_cast<size_t>(i)] = -1;
    last_arrival_[static_cast<size_t>(i)] = 0.0;
    push({schedule_->arrival(i, 0), i});  // a_0^i = i H, on schedule (SPEC 2.1)
  }
  riders_.reset(trace.rider_seed);  // SPEC 9: nothing in the paper's mode
  pending_ = false;
  finished_ = false;
}

const DecisionContext* Simulation::next() {
  if (pending_) throw std::logic_error("Simulation::next() called before act()");
  landed_.clear();
  const Scenario& s = schedule_->scenario();
  const double H = s.headway;
  const RewardWeights& alpha = s.reward;
  while (!heap_.empty()) {
    const Event ev = pop();
    const int i = ev.bus;
    const int p = next_visit_[static_cast<size_t>(i)];
    const int j = p % n_;
    const double a = ev.time;
    VisitRecord& r = records_[static_cast<size_t>(i) * static_cast<size_t>(visits_) +
                              static_cast<size_t>(p)];

    // Headways against the previous arrivals A(1), A(2), ... (SPEC 2.4, Eq. 5-10).
    const double t = schedule_->arrival(i, p);
    std::vector<double>& prev = arrivals_[static_cast<size_t>(arrival_group(p, n_))];
    const Headways m = measure_headways(prev, a, t, H, options_.downstream);
    const double e = m.schedule_deviation, h = m.headway, d_tilde = m.weighted_headway_deviation;
    prev.push_back(a);
    last_visit_[static_cast<size_t>(i)] = p;
    last_arrival_[static_cast<size_t>(i)] = a;
    r.scheduled_arrival = t;
    r.arrival = a;
    r.headway = h;
    r.schedule_deviation = e;
    r.headway_deviation = h - H;  // Eq. 6
    r.weighted_headway_deviation = d_tilde;

    // The reward of the move p-1 -> p lands now (SPEC 2.6, Eq. 11-13).
    if (p > 0) {
      VisitRecord& from = records_[static_cast<size_t>(i) * static_cast<size_t>(visits_) +
                                   static_cast<size_t>(p - 1)];
      const double q = s.stations[static_cast<size_t>((p - 1) % n_)].volume_cost;
      const Forces& u = from.u;
      const double c = alpha.schedule * e * e + alpha.headway * d_tilde * d_tilde +
                       alpha.hold * u.hold * u.hold + alpha.signal * q * u.signal * u.signal +
                       alpha.cruise * u.cruise * u.cruise;
      from.cost = c;
      from.reward = std::exp(-c);
      landed_.push_back({i, p - 1, from.reward, c, p == visits_ - 1});
    }
    const bool riders = riders_.enabled();
    const int queue = riders ? riders_.serve(i, p, a, r) : 0;  // SPEC 9
    if (p == visits_ - 1) continue;  // the bus's run ends here

    // Dwell and ready time; the controller decides next (SPEC 2.4).
    const Station& st = s.stations[static_cast<size_t>(j)];
    const size_t k = trace_->index(i, p);
    // Passenger mode: the dwell of SPEC 9 step 4, and no demand noise.
    const double demand_noise = riders ? 0.0 : trace_->demand_noise[k];
    const double dwell = riders ? schedule_->riders().dwell(r.boardings, r.alightings)
                                : std::max(0.0, (st.demand_rate + demand_noise) * h);  // beta~ h
    r.dwell = dwell;  // the delay w of the move is recorded in act(), when it happens
    r.demand_noise = demand_noise;
    r.has_move = true;
    ctx_ = decision_context(*schedule_, *this, i, p, a, m, dwell);
    ctx_.queue = queue;
    ctx_.boardings = r.boardings;
    ctx_.alightings = r.alightings;
    ctx_.load = r.load;
    pending_ = true;
    return &ctx_;
  }
  if (!finished_ && riders_.enabled()) riders_.count_unserved(records_);
  finished_ = true;
  return nullptr;
}

void Simulation::act(const Forces& u) {
  if (!pending_) throw std::logic_error("Simulation::act() without a pending decision");
  pending_ = false;
  const Scenario& s = schedule_->scenario();
  const int i = ctx_.bus, p = ctx_.visit, j = ctx_.station;
  VisitRecord& r = records_[static_cast<size_t>(i) * static_cast<size_t>(visits_) +
                            static_cast<size_t>(p)];
  const Forces c = clip_forces(u, *ctx_.ranges, options_.mask);  // SPEC 2.5
  r.u = c;
  const double dep = departure_time(ctx_, c);
  r.departure = dep;
  r.delay = trace_->delay[trace_->index(i, p)];  // w, drawn for this move (SPEC 2.3)
  if (riders_.enabled()) {  // passenger mode: the last departure from j so far (SPEC 9)
    riders_.departed(j, dep, static_cast<size_t>(i) * static_cast<size_t>(visits_) + static_cast<size_t>(p));
  }
  // Eq. 3-4: a_{p+1} = dep + r_j + u_k + u_c + w.
  const double next =
      dep + s.stations[static_cast<size_t>(j)].run_time + c.signal + c.cruise + r.delay;
  if (!(next <= kMaxClock)) diverged(s, i, p + 1, next);
  next_visit_[static_cast<size_t>(i)] = p + 1;
  push({next, i});
}

}  // namespace debunch
