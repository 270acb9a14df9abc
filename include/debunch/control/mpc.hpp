// Model-predictive control of all three forces: at each decision, plan this
// bus's (u_b, u_k, u_c) over its next n moves on the model of model.md §2 with expected
// disturbances, minimize the reward's cost c (model.md §2.6) under the feasible ranges
// (model.md §2.5), apply the first move and re-plan at the next stop.
#pragma once

#include <string>
#include <vector>

#include "debunch/control/controller.hpp"

namespace debunch {

// One move p+m -> p+m+1 of the horizon, with the stop before it (visit p+m) and the
// arrival after it (visit p+m+1). Times in s. Leaders are fixed at their known or
// predicted arrivals (the order is frozen at the nominal plan).
struct MpcStage {
  // The decision at visit p+m. For m = 0 the ready time is known (`ready`); for m >= 1
  // it is a + D + layover with D = max(0, beta (a - leader)) (zero demand noise).
  double ready = 0.0;        // m = 0 only
  double beta = 0.0;         // demand rate of the station served (m >= 1)
  double layover = 0.0;      // R at a terminal visit under terminal = "layover"
  double leader = 0.0;       // A(1) at visit p+m, or the dummy t - H (h = H + e)
  bool terminal_rule = false;  // dep = max(y + u_b, scheduled departure)
  double scheduled_departure = 0.0;
  SegmentRanges ranges;      // with switched-off forces at [0, 0]
  double volume_cost = 0.0;  // q_j
  double drive = 0.0;        // r_j + E[w_j]
  // The arrival at visit p+m+1: e = a - t_next and d~ = a - reference, the weights of
  // Eq. 10 summing to 1; reference = t_next when no earlier arrival exists (d~ = e).
  double t_next = 0.0;
  double reference = 0.0;    // sum_m w_m (A(m) + m H)
};

struct MpcProblem {
  std::vector<MpcStage> stages;  // n' = min(n, moves left)
  double headway = 0.0;          // H
  RewardWeights alpha;           // model.md §2.6 weights
};

struct MpcOptions {
  int horizon = 5;         // n stops
  int max_iterations = 50; // projected-Newton iterations per solve
  double tolerance = 1e-9; // on the projected gradient (cost units per s)
};

// The plan: 3 forces per stage, stage-major (b_0, k_0, c_0, b_1, ...), in the ranges.
struct MpcSolution {
  std::vector<Forces> plan;
  double cost = 0.0;       // the model's predicted cost of the plan
  int iterations = 0;
};

// The horizon problem at decision `c` (causal: c.history's arrivals and the
// timetable). `expected_delay[j]` is E[w] on segment j (DisturbanceModel::delay_mean).
MpcProblem mpc_problem(const DecisionContext& c, int horizon,
                       const std::vector<double>& expected_delay);
// The model's cost of `plan` (same size as problem.stages); arrivals if non-null.
double mpc_cost(const MpcProblem& problem, const std::vector<Forces>& plan,
                std::vector<double>* arrivals = nullptr);
// Minimizes mpc_cost under the boxes (projected Newton, see mpc.cpp).
MpcSolution solve_mpc(const MpcProblem& problem, const MpcOptions& options = {});

class ModelPredictive final : public Controller {
 public:
  explicit ModelPredictive(MpcOptions options = {}) : options_(options) {}
  Forces decide(const DecisionContext& c) override;
  std::string name() const override { return "mpc"; }
  void reset() override { expected_delay_.clear(); }
  const MpcSolution& last_solution() const { return last_; }

 private:
  MpcOptions options_;
  std::vector<double> expected_delay_;  // per segment, computed once per run
  MpcSolution last_;
};

}  // namespace debunch
