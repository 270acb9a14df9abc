// How far a controller is from the limit: the clairvoyant bound. The noise
// floor of 5(a) is debunch::noise_floor in evaluation.hpp.
//
// For one trace, the least total cost (model.md §7 `total_cost`, Sum c of model.md §2.6 with the
// run's k) that a controller knowing every delay and demand noise in advance could reach,
// optimizing the forces of all buses on all moves together. The bus order at every
// station is frozen to the timetable's (bus i - 1 before bus i, loop by loop), so every
// headway reference A(m) is a fixed arrival variable; the optimized plan is then replayed
// through the simulator, so the reported cost is one a clairvoyant controller achieves.
// How it is solved and how large a scenario it handles: see bounds.cpp.
#pragma once

#include <string>
#include <vector>

#include "debunch/control/controller.hpp"
#include "debunch/eval/evaluation.hpp"

namespace debunch {

struct ClairvoyantOptions {
  int max_iterations = 100;  // interior-point iterations per piece
  int max_pieces = 10;       // re-solves when the solution switches pieces (see bounds.cpp)
  double tolerance = 1e-12;  // on the duality measure mu and the KKT residuals
  // Start plan at [bus * L*N + visit]; empty: the forces `mpc` applies on the trace.
  std::vector<Forces> start;
};

struct ClairvoyantResult {
  double cost = 0.0;          // total cost of the plan replayed through the simulator
  double model_cost = 0.0;    // the frozen-order model's cost of the plan (= cost if order_kept)
  double initial_cost = 0.0;  // the model's cost at the start plan
  std::vector<Forces> plan;   // clipped forces at [bus * L*N + visit]
  int iterations = 0;         // interior-point iterations in all
  int pieces = 0;             // QPs solved
  double projected_gradient = 0.0;  // first-order optimality left (max norm, cost per s)
  bool order_kept = false;    // the replay kept the frozen order at every station
};

// The clairvoyant plan for `trace` (which must fit the schedule, as for Simulation).
ClairvoyantResult clairvoyant(const Schedule& schedule, const Trace& trace,
                              SimulationOptions options = {}, const ClairvoyantOptions& solver = {});
// Its replayed total cost.
double clairvoyant_cost(const Schedule& schedule, const Trace& trace, SimulationOptions options = {});

// The comparison of `debunch bound`: each causal controller's total cost (model.md §2.6) on
// `trace`, in the order given, then the clairvoyant bound (controller "clairvoyant").
struct BoundRow {
  std::string controller;
  double total_cost = 0.0;
};
std::vector<BoundRow> bound_table(const Schedule& schedule, const Trace& trace,
                                  const std::vector<NamedController>& controllers, SimulationOptions base = {});
// bound.csv: controller,total_cost, exact doubles.
std::string bound_csv(const std::vector<BoundRow>& rows);

// Replays a fixed plan open loop: u = plan[bus * L*N + visit] (e.g. the clairvoyant one).
class PlannedForces final : public Controller {
 public:
  PlannedForces(std::vector<Forces> plan, int moves) : plan_(std::move(plan)), moves_(moves) {}
  Forces decide(const DecisionContext& c) override {
    return plan_[static_cast<size_t>(c.bus) * static_cast<size_t>(moves_) + static_cast<size_t>(c.visit)];
  }
  std::string name() const override { return "planned"; }

 private:
  std::vector<Forces> plan_;
  int moves_;
};

}  // namespace debunch
