// The arrival rules (arrival_rules.hpp): values worked out by hand on the tiny line, the
// timepoint rule of model.md §2.4 in every place that models a departure, and the worlds
// held to one another: the live corridor fed a simulation's arrivals is told, and decides,
// exactly what the simulation was, for every controller on every built-in scenario.
#include "debunch/sim/arrival_rules.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "debunch/common/random.hpp"
#include "debunch/control/controllers.hpp"
#include "debunch/control/mpc.hpp"
#include "debunch/eval/bounds.hpp"
#include "debunch/learn/policy_controller.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/sim/live_corridor.hpp"
#include "debunch/sim/simulation.hpp"
#include "support/random_policy.hpp"
#include "support/test_scenarios.hpp"

namespace debunch {
namespace {

// A controller given by a function of the context.
class Rule final : public Controller {
 public:
  explicit Rule(std::function<Forces(const DecisionContext&)> f) : f_(std::move(f)) {}
  Forces decide(const DecisionContext& c) override { return f_(c); }
  std::string name() const override { return "rule"; }

 private:
  std::function<Forces(const DecisionContext&)> f_;
};

TEST(ArrivalRules, MoveCostIsEquation13WithTheVolumeCostOnTheSignalWeight) {
  RewardWeights alpha;  // all 0.01 (model.md §2.6)
  const MoveCostWeights w = move_cost_weights(alpha, 2.0);
  EXPECT_DOUBLE_EQ(w.signal, 0.02);
  // 0.01 (3^2 + 4^2 + 5^2 + 2 * 6^2 + 7^2) = 0.01 * 171
  EXPECT_NEAR(move_cost(w, 3.0, 4.0, {5.0, -6.0, 7.0}), 1.71, 1e-12);
}

TEST(ArrivalRules, DwellIsClampedAtZeroAndTheDepartureRuleHoldsToTheSchedule) {
  EXPECT_DOUBLE_EQ(demand_dwell(0.1, 0.02, 100.0), 12.0);
  EXPECT_DOUBLE_EQ(demand_dwell(0.01, -0.02, 100.0), 0.0);
  EXPECT_DOUBLE_EQ(departure(80.0, 5.0, false, 90.0), 85.0);
  EXPECT_DOUBLE_EQ(departure(80.0, 5.0, true, 90.0), 90.0);
  EXPECT_DOUBLE_EQ(departure(88.0, 5.0, true, 90.0), 93.0);
}

// The tiny line (2 buses, H = 100 s, one loop, R = 0) with station 1 a timepoint. By hand:
// t_1 = 65 s for bus 0 and 165 s for bus 1; the scheduled departure at visit 1 is
// t_1 + beta_1 H + s_1 = t_1 + 25 s (90 s and 190 s).
//   bus 0: dep_0 = 15 (terminal rule), a_1 = 15 + 50 + 2 = 67, h = H + e = 102 (dummy),
//          D = 0.2 * 102 = 20.4, y = 87.4: early, so it leaves at 90 whatever it holds.
//   bus 1: dep_0 = 115, a_1 = 115 + 50 + 10 = 175, h = 175 - 67 = 108,
//          D = 0.22 * 108 = 23.76, y = 198.76: late, so it leaves at y + u_b.
Scenario tiny_with_timepoint() {
  Scenario s = testing::tiny_line();
  s.stations[1].timepoint = true;
  return s;
}

TEST(ArrivalRules, AnEarlyBusLeavesATimepointAtItsTimeALateOneAtReadyPlusHold) {
  const Scenario s = tiny_with_timepoint();
  const Schedule schedule(s);
  const Trace trace = testing::tiny_trace();
  Rule hold2([](const DecisionContext&) { return Forces{2.0, 0.0, 0.0}; });
  const std::vector<VisitRecord> r = simulate(schedule, trace, hold2);
  const int visits = schedule.visits_per_bus();
  const VisitRecord& early = r[1];
  const VisitRecord& late = r[static_cast<size_t>(visits) + 1];
  EXPECT_NEAR(early.arrival, 67.0, 1e-12);
  EXPECT_NEAR(early.dwell, 20.4, 1e-12);
  EXPECT_NEAR(early.departure, 90.0, 1e-12);  // y + u_b = 89.4 < 90
  EXPECT_NEAR(late.arrival, 175.0, 1e-12);
  EXPECT_NEAR(late.dwell, 23.76, 1e-12);
  EXPECT_NEAR(late.departure, 200.76, 1e-12);  // y + u_b = 198.76 + 2 > 190
  // The hold column and the cost keep the clipped hold, wasted as it is at the timepoint:
  // the move 1 -> 2 of bus 0 arrives at 90 + 60 - 1 = 149 (t_2 = 150, e = -1), against
  // the dummy (d~ = e), and costs 0.01 (1 + 1 + 4) + 0 (u_k = u_c = 0).
  EXPECT_DOUBLE_EQ(early.u.hold, 2.0);
  EXPECT_NEAR(r[2].arrival, 149.0, 1e-12);
  EXPECT_NEAR(early.cost, 0.06, 1e-12);

  // Without the timepoint the early bus leaves at y + u_b.
  const Schedule plain(testing::tiny_line());
  EXPECT_NEAR(simulate(plain, trace, hold2)[1].departure, 89.4, 1e-12);
}

TEST(ArrivalRules, TheContextSaysWhetherTheStationIsATimepoint) {
  const Scenario s = tiny_with_timepoint();
  const Schedule schedule(s);
  const Trace trace = testing::tiny_trace();
  std::vector<std::pair<int, bool>> seen;
  Rule look([&](const DecisionContext& c) {
    seen.emplace_back(c.station, c.timepoint);
    return Forces{};
  });
  simulate(schedule, trace, look);
  ASSERT_FALSE(seen.empty());
  for (const auto& [station, timepoint] : seen) EXPECT_EQ(timepoint, station == 1) << "station " << station;
}

TEST(ArrivalRules, TheMpcModelHoldsATimepointStageToItsScheduledDeparture) {
  const Scenario s = tiny_with_timepoint();
  const Schedule schedule(s);
  const Trace trace = testing::tiny_trace();
  // At bus 0's dispatch the horizon covers visits 0 and 1; with no forces the model's
  // arrival at visit 2 is max(y_1, 90) + r_1 + E[w_1] where y_1 is the predicted ready time.
  bool checked = false;
  Rule probe([&](const DecisionContext& c) -> Forces {
    if (c.bus == 0 && c.visit == 0) {
      const std::vector<double> no_delay(3, 0.0);
      const MpcProblem P = mpc_problem(c, 5, no_delay);
      EXPECT_GE(P.stages.size(), 2U);
      if (P.stages.size() < 2) return {};
      EXPECT_TRUE(P.stages[1].terminal_rule);  // the timepoint's stage
      EXPECT_DOUBLE_EQ(P.stages[1].scheduled_departure, 90.0);
      std::vector<double> arrivals;
      mpc_cost(P, std::vector<Forces>(P.stages.size()), &arrivals);
      // a_1 = max(y_0, 15) + 50 = 65 (on schedule, no delay): D_1 = 0.2 * 100 = 20, y_1 = 85.
      EXPECT_NEAR(arrivals[0], 65.0, 1e-9);
      EXPECT_NEAR(arrivals[1], 90.0 + 60.0, 1e-9);
      checked = true;
    }
    return Forces{};
  });
  simulate(schedule, trace, probe);
  EXPECT_TRUE(checked);
}

TEST(ArrivalRules, TheClairvoyantBoundModelsTimepointsAsTheSimulatorDoes) {
  // The bound's frozen-order model of the run and its replay through the simulator agree
  // only if both hold the timepoints (model_cost = cost when the order is kept).
  Scenario s = testing::beijing(8, 1);
  for (int j = 5; j < 20; j += 5) {
    s.stations[static_cast<size_t>(j)].timepoint = true;
    s.stations[static_cast<size_t>(j)].slack = 60.0;  // a layover: the rule binds often
  }
  const Schedule schedule(s);
  Trace trace;
  DisturbanceModel(schedule).sample(3, trace);
  const ClairvoyantResult b = clairvoyant(schedule, trace);
  ASSERT_TRUE(b.order_kept);
  EXPECT_NEAR(b.model_cost, b.cost, 1e-6 * b.cost);
  // And binding it is: the departures at the timepoints wait for the schedule.
  Rule none([](const DecisionContext&) { return Forces{}; });
  const std::vector<VisitRecord> r = simulate(schedule, trace, none);
  int waited = 0;
  for (const VisitRecord& v : r)
    if (v.has_move && v.departure > v.arrival + v.dwell + 1e-9) ++waited;
  EXPECT_GT(waited, 6);
}

// --- The worlds held to one another -----------------------------------------------------

using testing::random_policy;

// Every controller: the learned ones with a small random policy of their mask.
std::unique_ptr<Controller> any_controller(const std::string& name) {
  if (name == "drl") return random_policy({}, 3, name);
  if (name == "holding-only") return random_policy({true, false, false}, 2, name);
  if (name == "cruise-only") return random_policy({false, false, true}, 4, name);
  if (name == "signal-only") return random_policy({false, true, false}, 5, name);
  return make_controller(name, {}).make();
}

// What a controller is told and decides at one decision (the riders' fields aside: a live
// line observes its dwell instead).
struct Told {
  int bus, visit, station, trip;
  bool terminal, timepoint;
  double time, ready, scheduled_arrival, scheduled_departure, e, h, d, d_tilde, dwell;
  double hold, signal, cruise;  // what it decided
  std::vector<double> at_station;
  bool operator==(const Told&) const = default;
};

class Recording final : public Controller {
 public:
  explicit Recording(std::unique_ptr<Controller> inner) : inner_(std::move(inner)) {}
  Forces decide(const DecisionContext& c) override {
    const Forces u = inner_->decide(c);
    log.push_back({c.bus, c.visit, c.station, c.trip, c.terminal, c.timepoint, c.time, c.ready,
                   c.scheduled_arrival, c.scheduled_departure, c.schedule_deviation, c.headway,
                   c.headway_deviation, c.weighted_headway_deviation, c.dwell, u.hold, u.signal, u.cruise,
                   c.history->arrivals_at(c.visit)});
    return u;
  }
  std::string name() const override { return inner_->name(); }
  StrategyMask strategies() const override { return inner_->strategies(); }
  int downstream() const override { return inner_->downstream(); }
  void reset() override { inner_->reset(); }
  std::vector<Told> log;

 private:
  std::unique_ptr<Controller> inner_;
};

void expect_live_equals_simulation(const Scenario& scenario, const std::string& name) {
  SCOPED_TRACE(scenario.name + " / " + name);
  const Schedule schedule(scenario);
  Trace trace;
  DisturbanceModel(schedule).sample(7, trace);
  Recording offline(any_controller(name));
  const std::vector<VisitRecord> records = simulate(schedule, trace, offline);

  // The arrivals in the simulator's order: by time, ties by bus (model.md §2.4).
  const int visits = schedule.visits_per_bus();
  std::vector<std::pair<double, int>> order;  // (time, bus * visits + visit)
  for (int i = 0; i < scenario.buses; ++i)
    for (int p = 0; p < visits; ++p)
      order.emplace_back(records[static_cast<size_t>(i * visits + p)].arrival, i * visits + p);
  std::stable_sort(order.begin(), order.end(), [visits](const auto& x, const auto& y) {
    return x.first < y.first || (x.first == y.first && x.second / visits < y.second / visits);
  });

  Recording online(any_controller(name));
  LiveCorridor line(schedule, online);
  for (const auto& [time, index] : order) {
    const VisitRecord& r = records[static_cast<size_t>(index)];
    ArrivalEvent ev;
    ev.bus = index / visits;
    ev.visit = index % visits;
    ev.time = time;
    if (r.has_move) ev.dwell = r.dwell;
    const LiveDecision d = line.arrive(ev);
    if (r.has_move) {
      EXPECT_EQ(d.depart_at, r.departure) << "bus " << ev.bus << " visit " << *ev.visit;
    }
  }
  ASSERT_EQ(online.log.size(), offline.log.size());
  ASSERT_EQ(offline.log.size(), static_cast<size_t>(scenario.buses) * static_cast<size_t>(visits - 1));
  for (size_t k = 0; k < offline.log.size(); ++k) {
    if (!(online.log[k] == offline.log[k])) {
      ADD_FAILURE() << "decision " << k << " (bus " << offline.log[k].bus << ", visit " << offline.log[k].visit
                    << ") differs between the simulation and the live corridor";
      return;
    }
  }
}

TEST(ArrivalRules, TheLiveCorridorIsToldAndDecidesWhatTheSimulationWasOnEveryBuiltInScenario) {
  std::vector<std::string> names = controller_names();
  names.push_back("drl-robust");
  for (const std::string& scenario : builtin_scenario_names()) {
    const Scenario s = load_scenario(scenario);
    for (const std::string& name : names) expect_live_equals_simulation(s, name);
  }
}

TEST(ArrivalRules, TheLiveCorridorHoldsTimepointsAsTheSimulationDoes) {
  Scenario s = testing::beijing(12, 2);
  s.name = "beijing-with-timepoints";
  s.stations[10].timepoint = true;
  s.stations[10].slack = 120.0;
  for (const std::string name : {"none", "headway", "mpc", "drl"}) expect_live_equals_simulation(s, name);
}

}  // namespace
}  // namespace debunch
