// The discrete-event corridor simulator (model.md §2.4): arrivals in time order (ties by bus
// index), headways against the previous arrivals at the station, dwell, control, move.
// Driven one decision at a time (the step API); run() is built on the same API, so
// evaluation and training can never disagree.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "debunch/model/disturbance.hpp"
#include "debunch/sim/arrival_rules.hpp"

namespace debunch {

class Simulation final : public Corridor {
 public:
  Simulation(const Schedule& schedule, SimulationOptions options = {});

  // Starts a run on these draws (kept by reference: the trace must outlive the run).
  void reset(const Trace& trace) override;

  // Processes arrivals until a bus must decide and returns its context, or nullptr when
  // every bus has made its last arrival. Must be followed by act() before calling again.
  // The delay w of the move is read from the trace only here, once the bus moves.
  const DecisionContext* next() override;
  // Applies the decision for the context last returned by next() (forces are clipped).
  // Throws debunch::Error when the run diverges (the next arrival would pass kMaxClock,
  // scenario.hpp); reset() before using the simulation again.
  void act(const Forces& u) override;
  // Moves whose rewards landed during the last next().
  const std::vector<LandedMove>& landed() const override { return state_.landed(); }

  bool finished() const override { return finished_; }
  const Schedule& schedule() const override { return state_.schedule(); }
  const SimulationOptions& options() const override { return state_.options(); }
  // The records, for whoever runs the simulation (not for controllers: they get the
  // causal CorridorHistory). A move's delay is recorded when it happens (act()).
  const VisitRecord& record(int bus, int visit) const { return state_.record(bus, visit); }
  const std::vector<VisitRecord>& records() const override { return state_.records(); }

  // History, causal: only arrivals processed so far (CorridorHistory).
  int last_visit(int bus) const { return state_.last_visit(bus); }
  std::span<const int> last_visits() const override { return state_.last_visits(); }
  std::span<const double> last_arrivals() const override { return state_.last_arrivals(); }
  double arrival(int bus, int visit) const override { return state_.arrival(bus, visit); }
  const std::vector<double>& arrivals_at(int visit) const override { return state_.arrivals_at(visit); }

 private:
  struct Event {
    double time;
    int bus;
  };
  void push(Event e);
  Event pop();
  CorridorState state_;  // the arrival rules' state (arrival_rules.hpp)
  const Trace* trace_ = nullptr;
  std::vector<int> next_visit_;
  std::vector<Event> heap_;
  bool pending_ = false;
  bool finished_ = false;
};

}  // namespace debunch
