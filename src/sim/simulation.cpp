#include "debunch/sim/simulation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "debunch/common/error.hpp"

namespace debunch {

namespace {
// Min-heap order: earlier time first, ties by lower bus index (model.md §2.4).
bool later(const auto& x, const auto& y) {
  return x.time > y.time || (x.time == y.time && x.bus > y.bus);
}

// The clock passed kMaxClock: the dwell beta~ h (model.md §2.4) fed the headway without bound.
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

Simulation::Simulation(const Schedule& schedule, SimulationOptions options) : state_(schedule, options) {
  const size_t buses = static_cast<size_t>(schedule.scenario().buses);
  next_visit_.resize(buses);
  heap_.reserve(buses);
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
  const Schedule& sch = state_.schedule();
  const Scenario& s = sch.scenario();
  const int visits = state_.visits_per_bus();
  if (trace.buses != s.buses || trace.moves != visits - 1) {
    throw Error("trace has " + std::to_string(trace.buses) + " buses x " +
                std::to_string(trace.moves) + " moves, the scenario needs " +
                std::to_string(s.buses) + " x " + std::to_string(visits - 1));
  }
  trace_ = &trace;
  state_.reset(trace.rider_seed);
  heap_.clear();
  for (int i = 0; i < s.buses; ++i) {
    next_visit_[static_cast<size_t>(i)] = 0;
    push({sch.arrival(i, 0), i});  // a_0^i = i H, on schedule (model.md §2.1)
  }
  pending_ = false;
  finished_ = false;
}

// Arrivals in time order, ties by bus (model.md §2.4), through the arrival rules.
const DecisionContext* Simulation::next() {
  if (pending_) throw std::logic_error("Simulation::next() called before act()");
  state_.clear_landed();
  while (!heap_.empty()) {
    const Event ev = pop();
    const int i = ev.bus;
    const int p = next_visit_[static_cast<size_t>(i)];
    if (!state_.arrive(i, p, ev.time)) continue;  // the bus's run ends here
    const DecisionContext& c = state_.decide(trace_->demand_noise[trace_->index(i, p)]);
    pending_ = true;
    return &c;
  }
  if (!finished_) state_.finish();
  finished_ = true;
  return nullptr;
}

void Simulation::act(const Forces& u) {
  if (!pending_) throw std::logic_error("Simulation::act() without a pending decision");
  pending_ = false;
  const DecisionContext& c = state_.context();
  const int i = c.bus, p = c.visit;
  const double dep = state_.depart(u);
  VisitRecord& r = state_.record(i, p);
  r.delay = trace_->delay[trace_->index(i, p)];  // w, drawn for this move (model.md §2.3)
  state_.departed(i, p, dep);                      // passenger mode: the last departure so far
  const Scenario& s = state_.schedule().scenario();
  const double next = next_arrival(s.stations[static_cast<size_t>(c.station)], dep, r.u, r.delay);  // Eq. 3-4
  if (!(next <= kMaxClock)) diverged(s, i, p + 1, next);
  next_visit_[static_cast<size_t>(i)] = p + 1;
  push({next, i});
}

}  // namespace debunch
