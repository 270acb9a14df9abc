// Model-predictive control: the solver on hand-solved problems, the one-step
// deviation-cancelling rule it reduces to, the model against the simulator, and the
// feasible ranges it must never leave.
#include "debunch/control/mpc.hpp"

#include <gtest/gtest.h>

#include "debunch/control/baselines.hpp"
#include "debunch/model/disturbance.hpp"
#include "support/test_scenarios.hpp"

namespace debunch {
namespace {

// One stage, not at a terminal: a = ready + drive + u_b + u_k + u_c = 150 + s.
MpcProblem one_stage(double t_next, double reference, double cruise = 8.0) {
  MpcProblem p;
  p.headway = 100.0;
  MpcStage s;
  s.ready = 100.0;
  s.drive = 50.0;
  s.t_next = t_next;
  s.reference = reference;
  s.volume_cost = 1.0;
  s.ranges.hold = {0.0, 20.0};
  s.ranges.signal = {-20.0, 20.0};
  s.ranges.cruise = {-cruise, cruise};
  p.stages.push_back(s);
  return p;  // all alpha = 0.01
}

void expect_plan(const MpcSolution& sol, double b, double k, double c, double cost) {
  ASSERT_EQ(sol.plan.size(), 1u);
  EXPECT_NEAR(sol.plan[0].hold, b, 1e-7);
  EXPECT_NEAR(sol.plan[0].signal, k, 1e-7);
  EXPECT_NEAR(sol.plan[0].cruise, c, 1e-7);
  EXPECT_NEAR(sol.cost, cost, 1e-9);
}

TEST(MpcSolver, HandSolvedOneStage) {
  // 100 c = (s - 10)^2 + s^2 + b^2 + k^2 + c^2 with t = 160, reference 150. Interior and
  // symmetric: b = k = c = s / 3, 2 (s - 10) + 2 s + 2 s / 3 = 0, s = 30/7, each 10/7;
  // 100 c = (40/7)^2 + (30/7)^2 + 300/49 = 2800/49.
  expect_plan(solve_mpc(one_stage(160, 150)), 10.0 / 7, 10.0 / 7, 10.0 / 7, 28.0 / 49);
  // t = 140, reference 130: e = s + 10, d = s + 20. The hold wants to be negative: b = 0
  // (its gradient 2 e + 2 d = 12 > 0 there), k = c = s / 2, 2 (s + 10) + 2 (s + 20) + s = 0,
  // s = -12: (0, -6, -6), 100 c = 4 + 64 + 72.
  expect_plan(solve_mpc(one_stage(140, 130)), 0.0, -6.0, -6.0, 1.40);
  // The same with a cruise range of +-3 s: c = -3 at its bound, then
  // 2 (k + 7) + 2 (k + 17) + 2 k = 0, k = -8: e = -1, d = 9, 100 c = 1 + 81 + 64 + 9.
  expect_plan(solve_mpc(one_stage(140, 130, 3.0)), 0.0, -8.0, -3.0, 1.55);
}

TEST(MpcSolver, TerminalRuleBranches) {
  // Terminal: ready 100, scheduled departure 110; dep = max(100 + b, 110), a = dep + 50 + k + c.
  MpcProblem p = one_stage(175, 175);
  p.stages[0].terminal_rule = true;
  p.stages[0].scheduled_departure = 110.0;
  // Waiting for the timetable (b = 0): a = 160 + 2x, 4 (2x - 15) + 2x = 0, x = 6: a = 172,
  // 100 c = 2 * 9 + 72 = 90. Holding past it (b >= 10) costs 100 * 0.01 more: not taken.
  expect_plan(solve_mpc(p), 0.0, 6.0, 6.0, 0.90);
  // Target 230: waiting reaches at most 110 + 50 + 20 + 8 = 188, 100 c = 2 * 42^2 + 464
  // = 3992; holding past it, every force at its bound: a = 198, 100 c = 2 * 32^2 + 864.
  p.stages[0].t_next = p.stages[0].reference = 230.0;
  expect_plan(solve_mpc(p), 20.0, 20.0, 8.0, 29.12);
}

// Delays uniform on [-5, 30] (mean 12.5) and no control costs.
Scenario free_control_line() {
  Scenario sc = testing::tiny_line();
  sc.delay.distribution = DelayDistribution::Uniform;
  sc.reward.hold = sc.reward.signal = sc.reward.cruise = 0.0;
  return sc;
}

TEST(Mpc, HorizonOneWithoutControlCostsCancelsTheExpectedDeviation) {
  // With n = 1 and alpha_b = alpha_k = alpha_c = 0 the cost of the move is
  // alpha_1 (a - t)^2 + alpha_2 (a - A(1) - H)^2 (k = 1), so the target arrival is
  // a* = (t + A(1) + H) / 2 (a* = t against the dummy, d~ = e), and the total force
  // u_b + u_k + u_c = a* - (y + r_j + E[w]), clipped to the sum of the ranges.
  Schedule schedule(free_control_line());
  Trace trace(2, 3);
  const double w[2][3] = {{2, -1, 3}, {10, 0, -2}};
  for (int i = 0; i < 2; ++i)
    for (int p = 0; p < 3; ++p) trace.delay[trace.index(i, p)] = w[i][p];
  MpcOptions o;
  o.horizon = 1;
  ModelPredictive mpc(o);
  SimulationOptions k1;
  k1.downstream = 1;
  Simulation sim(schedule, k1);
  sim.reset(trace);
  int checked = 0;
  while (const DecisionContext* c = sim.next()) {
    const Forces u = mpc.decide(*c);
    if (!c->terminal) {
      const int v = c->visit + 1;
      const double t = schedule.arrival(c->bus, v), H = 100.0;
      const std::vector<double>& seen = sim.arrivals_at(v);
      // Here every leader is already in, or nobody is ahead (bus 1 trails bus 0).
      const double target = seen.empty() ? t : (t + seen.back() + H) / 2;
      const Station& st = schedule.scenario().stations[static_cast<size_t>(c->station)];
      const SegmentRanges& r = *c->ranges;
      const double total = std::clamp(target - (c->ready + st.run_time + 12.5),
                                      r.hold.lo + r.signal.lo + r.cruise.lo,
                                      r.hold.hi + r.signal.hi + r.cruise.hi);
      EXPECT_NEAR(u.hold + u.signal + u.cruise, total, 1e-6) << "bus " << c->bus << " visit " << c->visit;
      ++checked;
    }
    sim.act(u);
  }
  EXPECT_EQ(checked, 4);  // visits 1 and 2 of both buses
  // Bus 1 at visit 1 met bus 0's arrival at station 2 (the leader term was live).
  EXPECT_LT(sim.record(0, 2).arrival, sim.record(1, 1).arrival);
}

TEST(Mpc, ModelPredictsTheArrivalWhenDelaysAreAtTheirMean) {
  // With w = E[w] and no demand noise the model.md §2 model is exact for the first move.
  Schedule schedule(testing::beijing(6, 1));
  const DisturbanceModel model(schedule);
  std::vector<double> mean;
  for (int j = 0; j < schedule.stations(); ++j) mean.push_back(model.delay_mean(j));
  Trace trace(6, 20);
  for (int i = 0; i < 6; ++i)
    for (int p = 0; p < 20; ++p) trace.delay[trace.index(i, p)] = mean[static_cast<size_t>(p % 20)];
  Simulation sim(schedule);
  sim.reset(trace);
  std::vector<double> predicted(6 * 21, 0.0), arrivals;
  while (const DecisionContext* c = sim.next()) {
    const MpcProblem problem = mpc_problem(*c, 5, mean);
    const MpcSolution sol = solve_mpc(problem);
    mpc_cost(problem, sol.plan, &arrivals);
    predicted[static_cast<size_t>(c->bus * 21 + c->visit + 1)] = arrivals[0];
    sim.act(sol.plan[0]);
  }
  for (int i = 0; i < 6; ++i)
    for (int p = 1; p <= 20; ++p)
      EXPECT_NEAR(predicted[static_cast<size_t>(i * 21 + p)], sim.record(i, p).arrival, 1e-9);
}

// Checks every decision and every planned stage against the ranges before the simulator
// clips anything.
class RangeChecked final : public Controller {
 public:
  explicit RangeChecked(MpcOptions o) : mpc_(o) {}
  Forces decide(const DecisionContext& c) override {
    const Forces u = mpc_.decide(c);
    const StrategyMask& m = c.history->options().mask;
    check(u, *c.ranges, m);
    const auto& plan = mpc_.last_solution().plan;
    for (size_t s = 0; s < plan.size(); ++s)
      check(plan[s], c.schedule->ranges((c.visit + static_cast<int>(s)) % c.schedule->stations()), m);
    ++decisions;
    return u;
  }
  std::string name() const override { return "checked-mpc"; }
  void reset() override { mpc_.reset(); }
  int decisions = 0;

 private:
  static void check(const Forces& u, const SegmentRanges& r, const StrategyMask& m) {
    EXPECT_TRUE(u.hold >= r.hold.lo && u.hold <= r.hold.hi) << u.hold;
    EXPECT_TRUE(u.signal >= r.signal.lo && u.signal <= r.signal.hi) << u.signal;
    EXPECT_TRUE(u.cruise >= r.cruise.lo && u.cruise <= r.cruise.hi) << u.cruise;
    EXPECT_TRUE(m.hold || u.hold == 0.0);
    EXPECT_TRUE(m.signal || u.signal == 0.0);
    EXPECT_TRUE(m.cruise || u.cruise == 0.0);
  }
  ModelPredictive mpc_;
};

TEST(Mpc, NeverLeavesTheFeasibleRanges) {
  Scenario high = testing::beijing(19, 2);  // Table 4 volume costs: little room to speed up
  const double table4[20] = {80, 60, 90, 70, 80, 90, 80, 90, 60, 80, 50, 90, 100, 30, 90, 80, 70, 90, 80, 70};
  for (int j = 0; j < 20; ++j) high.stations[static_cast<size_t>(j)].volume_cost = table4[j];
  Scenario layover = testing::beijing(19, 2);
  layover.terminal = TerminalRule::Layover;
  layover.delay.std = 40.0;  // wild: forces pinned at their bounds
  for (const Scenario& sc : {testing::beijing(19, 2), high, layover}) {
    Schedule schedule(sc);
    const DisturbanceModel model(schedule);
    for (int horizon : {1, 5, 8}) {
      MpcOptions o;
      o.horizon = horizon;
      RangeChecked checked(o);
      for (uint64_t seed = 0; seed < 2; ++seed) simulate(schedule, model.sample(seed), checked);
      EXPECT_EQ(checked.decisions, 2 * 19 * 40);
    }
    // A switched-off strategy stays at 0 in the plan as well.
    RangeChecked checked(MpcOptions{});
    SimulationOptions no_signal;
    no_signal.mask = {true, false, true};
    simulate(schedule, model.sample(3), checked, no_signal);
  }
}

TEST(Mpc, BeatsTheHoldingRulesOnBeijing) {
  Schedule schedule(testing::beijing(19, 2));
  const DisturbanceModel model(schedule);
  auto total = [](const std::vector<VisitRecord>& rec) {
    double c = 0.0;
    for (const auto& r : rec) c += r.has_move ? r.cost : 0.0;
    return c;
  };
  for (uint64_t seed = 0; seed < 3; ++seed) {
    const Trace trace = model.sample(seed);
    ModelPredictive mpc;
    ScheduleHolding schedule_holding;
    BackwardHolding backward;
    const double mine = total(simulate(schedule, trace, mpc));
    EXPECT_LT(mine, total(simulate(schedule, trace, schedule_holding)));
    EXPECT_LT(mine, total(simulate(schedule, trace, backward)));
  }
}

}  // namespace
}  // namespace debunch
