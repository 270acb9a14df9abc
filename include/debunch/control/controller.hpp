// A controller is a pure decision: the context in, three forces out (model.md §3). It sees
// only the past; the simulator clips what it returns to the feasible ranges.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "debunch/sim/simulation.hpp"

namespace debunch {

class Controller {
 public:
  virtual ~Controller() = default;
  virtual Forces decide(const DecisionContext& context) = 0;
  virtual std::string name() const = 0;
  // The k of Eq. 7-10 that the controller was built for, or 0 to use the run's.
  virtual int downstream() const { return 0; }
  // The forces it may use; the run switches the others off.
  virtual StrategyMask strategies() const { return {}; }
  // Called at the start of every run.
  virtual void reset() {}
};

// Built-in classic controllers (model.md §3).
class NoControl final : public Controller {
 public:
  Forces decide(const DecisionContext&) override { return {}; }
  std::string name() const override { return "none"; }
};

// Hold to the scheduled departure: u_b = scheduled departure - y_p.
class ScheduleHolding final : public Controller {
 public:
  Forces decide(const DecisionContext& c) override;
  std::string name() const override { return "schedule"; }
  StrategyMask strategies() const override { return {true, false, false}; }
};

// Daganzo (2009): u_b = s_j + g (H - h).
class HeadwayHolding final : public Controller {
 public:
  explicit HeadwayHolding(double gain = 0.5) : gain_(gain) {}
  Forces decide(const DecisionContext& c) override;
  std::string name() const override { return "headway"; }
  StrategyMask strategies() const override { return {true, false, false}; }

 private:
  double gain_;
};

// Runs one whole simulation with `controller` through the step API. The run's k is the
// controller's own when it has one.
void run(Simulation& simulation, const Trace& trace, Controller& controller);

// Drives any corridor (corridor.hpp: the abstract one, SUMO, ...) that its owner has reset
// to the end with `controller`: next(), decide, act(), until every bus has finished.
void drive(Corridor& corridor, Controller& controller);

}  // namespace debunch

namespace debunch {

// The options a run uses for `controller`: its own k when it has one (else `base`'s) and
// its strategies intersected with `base`'s mask.
SimulationOptions options_for(const Controller& controller, SimulationOptions base = {});

// Simulates one run of `schedule` on `trace` with `controller` and returns the records
// (bus-major, L*N + 1 per bus).
std::vector<VisitRecord> simulate(const Schedule& schedule, const Trace& trace,
                                  Controller& controller, SimulationOptions base = {});

}  // namespace debunch
