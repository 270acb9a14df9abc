// The live corridor of `debunch serve` decides as the simulator does: fed the
// arrivals of a simulated run in time order, it takes every decision of that run.
#include "debunch/sim/live_corridor.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "debunch/control/controllers.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/learn/policy_controller.hpp"
#include "debunch/common/random.hpp"
#include "support/random_policy.hpp"
#include "support/test_scenarios.hpp"

namespace debunch {
namespace {

struct Visit {
  int bus, visit;
  double time;
};

// The order in which the simulator processed the arrivals: by time, ties by bus (model.md §2.4).
std::vector<Visit> event_order(const std::vector<VisitRecord>& records, int buses, int visits) {
  std::vector<Visit> out;
  for (int i = 0; i < buses; ++i)
    for (int p = 0; p < visits; ++p)
      out.push_back({i, p, records[static_cast<size_t>(i * visits + p)].arrival});
  std::sort(out.begin(), out.end(), [](const Visit& x, const Visit& y) {
    return x.time < y.time || (x.time == y.time && x.bus < y.bus);
  });
  return out;
}

using testing::random_policy;

std::unique_ptr<Controller> controller(const std::string& name) {
  if (name == "drl") return random_policy({}, 3, name);
  if (name == "holding-only") return random_policy({true, false, false}, 2, name);
  return make_controller(name, {}).make();
}

// Simulates `name` on seed 5 and feeds the arrivals to a LiveCorridor with a fresh
// controller of the same kind. `by_station` gives stations instead of visits; `planned`
// leaves the dwell out (the trace then has no demand noise, so beta h is the dwell).
void expect_replay_equal(const std::string& name, const Scenario& scenario, bool by_station, bool planned) {
  SCOPED_TRACE(name);
  const Schedule schedule(scenario);
  Trace trace;
  DisturbanceModel(schedule).sample(5, trace);
  if (planned) std::fill(trace.demand_noise.begin(), trace.demand_noise.end(), 0.0);
  auto offline = controller(name);
  const std::vector<VisitRecord> records = simulate(schedule, trace, *offline);

  auto online = controller(name);
  LiveCorridor line(schedule, *online);
  const int visits = schedule.visits_per_bus();
  int decisions = 0;
  for (const Visit& v : event_order(records, scenario.buses, visits)) {
    const VisitRecord& r = records[static_cast<size_t>(v.bus * visits + v.visit)];
    ArrivalEvent ev;
    ev.bus = v.bus;
    if (by_station) ev.station = v.visit % schedule.stations();
    else ev.visit = v.visit;
    ev.time = v.time;
    if (!planned) ev.dwell = r.dwell;
    const LiveDecision d = line.arrive(ev);
    ASSERT_EQ(d.visit, v.visit);
    EXPECT_NEAR(d.headway, r.headway, 1e-9);
    EXPECT_NEAR(d.schedule_deviation, r.schedule_deviation, 1e-9);
    EXPECT_NEAR(d.headway_deviation, r.headway_deviation, 1e-9);
    EXPECT_NEAR(d.weighted_headway_deviation, r.weighted_headway_deviation, 1e-9);
    if (!r.has_move) {
      EXPECT_TRUE(d.final);
      continue;
    }
    ++decisions;
    EXPECT_FALSE(d.final);
    EXPECT_NEAR(d.dwell, r.dwell, 1e-9);
    EXPECT_NEAR(d.u.hold, r.u.hold, 1e-9) << "bus " << v.bus << " visit " << v.visit;
    EXPECT_NEAR(d.u.signal, r.u.signal, 1e-9) << "bus " << v.bus << " visit " << v.visit;
    EXPECT_NEAR(d.u.cruise, r.u.cruise, 1e-9) << "bus " << v.bus << " visit " << v.visit;
    EXPECT_NEAR(d.depart_at, r.departure, 1e-9);
    const Station& st = scenario.stations[static_cast<size_t>(d.station)];
    EXPECT_NEAR(d.speed_advice, st.length / (st.run_time + r.u.cruise), 1e-12);
  }
  EXPECT_EQ(decisions, scenario.buses * (visits - 1));
  EXPECT_EQ(line.arrivals(), static_cast<long long>(scenario.buses) * visits);
}

TEST(LiveCorridor, ReplayOfASimulationTakesItsDecisionsForEveryController) {
  std::vector<std::string> names = controller_names();
  for (const std::string& name : names) {
    if (name == "cruise-only" || name == "signal-only") continue;  // holding-only stands for them
    expect_replay_equal(name, testing::beijing(19, 1), false, false);
  }
}

TEST(LiveCorridor, StationsAndPlannedDwellGiveTheSameDecisions) {
  for (const std::string name : {"headway", "two-way", "mpc", "drl"}) {
    expect_replay_equal(name, testing::beijing(19, 2), true, true);
  }
}

TEST(LiveCorridor, TerminalRulesAsInTheSimulator) {
  Scenario s = testing::beijing(19, 2);
  s.terminal = TerminalRule::Layover;
  expect_replay_equal("schedule", s, false, false);
}

// The worked example of simulation_test (tiny line, H = 100 s): bus 0 arrives at visit 0
// at 0 s against the dummy; bus 1 at 100 s against bus 0.
TEST(LiveCorridor, HeadwaysAgainstThePreviousArrivalAndTheDummy) {
  const Schedule schedule(testing::tiny_line());
  NoControl none;
  LiveCorridor line(schedule, none);
  LiveDecision d = line.arrive({0, 0, std::nullopt, 0.0, std::nullopt});
  EXPECT_DOUBLE_EQ(d.headway, 100.0);  // the dummy: h = H + e, e = 0
  EXPECT_DOUBLE_EQ(d.dwell, 10.0);     // planned beta_0 h = 0.1 * 100
  d = line.arrive({1, 0, std::nullopt, 130.0, 4.0});
  EXPECT_DOUBLE_EQ(d.headway, 130.0);
  EXPECT_DOUBLE_EQ(d.schedule_deviation, 30.0);   // scheduled at 1 H = 100 s
  EXPECT_DOUBLE_EQ(d.weighted_headway_deviation, 30.0);  // k' = 1: d(1) = 130 - 0 - 100
  EXPECT_DOUBLE_EQ(d.dwell, 4.0);
  EXPECT_DOUBLE_EQ(d.depart_at, 134.0);
  // Bus 0 at station 1 (visit 1), first there: the dummy again.
  d = line.arrive({0, std::nullopt, 1, 70.0, std::nullopt});
  EXPECT_EQ(d.visit, 1);
  EXPECT_EQ(line.last_visit(0), 1);
  EXPECT_DOUBLE_EQ(line.arrival(0, 1), 70.0);
  EXPECT_EQ(line.arrivals_at(1).size(), 1U);
}

void expect_refused(LiveCorridor& line, const ArrivalEvent& ev, const std::string& field, bool conflict) {
  try {
    line.arrive(ev);
    ADD_FAILURE() << "accepted; expected a refusal of " << field;
  } catch (const ArrivalRefused& e) {
    EXPECT_EQ(e.field(), field) << e.what();
    EXPECT_EQ(e.conflict(), conflict) << e.what();
  }
}

TEST(LiveCorridor, RefusesBadFieldsAndStaleArrivalsLeavingTheStateAsItWas) {
  const Schedule schedule(testing::tiny_line());  // 2 buses, 3 stations, 4 visits each
  NoControl none;
  LiveCorridor line(schedule, none);
  line.arrive({0, 0, std::nullopt, 0.0, std::nullopt});
  line.arrive({1, 0, std::nullopt, 50.0, std::nullopt});  // early, not stale (visit-0 list)
  line.arrive({0, 1, std::nullopt, 70.0, std::nullopt});
  const double nan = std::nan("");
  expect_refused(line, {2, 1, std::nullopt, 200.0, std::nullopt}, "bus", false);
  expect_refused(line, {-1, 1, std::nullopt, 200.0, std::nullopt}, "bus", false);
  expect_refused(line, {1, 1, std::nullopt, nan, std::nullopt}, "time", false);
  expect_refused(line, {1, 1, std::nullopt, -1.0, std::nullopt}, "time", false);
  expect_refused(line, {1, 1, std::nullopt, 200.0, -2.0}, "dwell", false);
  expect_refused(line, {1, 1, std::nullopt, 200.0, INFINITY}, "dwell", false);
  expect_refused(line, {1, 4, std::nullopt, 200.0, std::nullopt}, "visit", false);
  expect_refused(line, {1, 1, 3, 200.0, std::nullopt}, "station", false);
  expect_refused(line, {1, 1, 2, 200.0, std::nullopt}, "station", false);  // visit 1 is at 1
  expect_refused(line, {1, std::nullopt, std::nullopt, 200.0, std::nullopt}, "visit", false);
  expect_refused(line, {1, 0, std::nullopt, 200.0, std::nullopt}, "visit", true);   // seen
  expect_refused(line, {1, 2, std::nullopt, 200.0, std::nullopt}, "visit", true);   // a gap
  expect_refused(line, {1, std::nullopt, 2, 200.0, std::nullopt}, "station", true);  // next is 1
  expect_refused(line, {1, 1, std::nullopt, 40.0, std::nullopt}, "time", true);  // before its 50 s
  expect_refused(line, {1, 1, std::nullopt, 60.0, std::nullopt}, "time", true);  // stale: 70 s at 1
  EXPECT_EQ(line.arrivals(), 3);
  EXPECT_EQ(line.last_visit(1), 0);
  const LiveDecision d = line.arrive({1, 1, std::nullopt, 70.0, std::nullopt});  // a tie is not stale
  EXPECT_DOUBLE_EQ(d.headway, 0.0);  // against bus 0's 70 s: the refusals left no trace
}

}  // namespace
}  // namespace debunch
