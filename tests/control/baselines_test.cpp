// The cooperative baselines: backward-headway holding (Bartholdi & Eisenstein
// 2012) and two-way cruise control (Daganzo & Pilachowski 2011) on hand-worked cases, and
// the causal follower estimate they share.
#include "debunch/control/baselines.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "debunch/control/controllers.hpp"
#include "support/test_scenarios.hpp"

namespace debunch {
namespace {

TEST(Backward, HandWorkedTinyLine) {
  // Tiny line: H = 100, s = 5, timetable bus 0: t = 0, 65, 150, 225; bus 1: +100.
  // u_b = s + g (b - H), g = 0.5, b = expected follower arrival - a.
  Schedule schedule(testing::tiny_line());
  Trace trace = testing::tiny_trace();
  BackwardHolding backward(0.5);
  auto rec = simulate(schedule, trace, backward, {});
  auto at = [&](int i, int p) { return rec[static_cast<size_t>(i * 4 + p)]; };
  // Bus 0, visit 0 at 0: follower bus 1, not dispatched, on schedule at 100: b = 100,
  // u_b = 5. Ready 0 + 11; departs max(16, 15) = 16; arrives 16 + 50 + 2 = 68.
  EXPECT_DOUBLE_EQ(at(0, 0).u.hold, 5.0);
  EXPECT_DOUBLE_EQ(at(0, 1).arrival, 68.0);
  // Visit 1 at 68: bus 1 expected at t = 165 (still not dispatched): b = 97,
  // u_b = 5 + 0.5 (97 - 100) = 3.5. D = 0.2 * 103 = 20.6; arrives 92.1 + 60 - 1 = 151.1.
  EXPECT_DOUBLE_EQ(at(0, 1).u.hold, 3.5);
  EXPECT_NEAR(at(0, 2).arrival, 151.1, 1e-12);
  // Bus 1, visit 0 at 100: nobody serves the terminal after it: the dummy one headway
  // behind on schedule, b = H - e = 100, u_b = 5.
  EXPECT_DOUBLE_EQ(at(1, 0).u.hold, 5.0);
  // Bus 0, visit 2 at 151.1: bus 1 was last seen at visit 0 at 100, on time: expected at
  // 100 + (250 - 100) = 250, b = 98.9, u_b = 5 + 0.5 (-1.1) = 4.45.
  EXPECT_NEAR(at(0, 2).u.hold, 4.45, 1e-12);
  // Bus 1, visit 1 at 175 (e = 10): dummy b = 100 - 10 = 90, u_b = 5 - 5 = 0.
  EXPECT_NEAR(at(1, 1).u.hold, 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(at(0, 0).u.cruise, 0.0);
}

TEST(Backward, HoldIsClippedAndGainScales) {
  // Gain 10 at bus 0, visit 1: 5 + 10 (97 - 100) = -25, clipped to 0 (no early departure).
  Schedule schedule(testing::tiny_line());
  Trace trace = testing::tiny_trace();
  BackwardHolding strong(10.0);
  auto rec = simulate(schedule, trace, strong, {});
  EXPECT_DOUBLE_EQ(rec[1].u.hold, 0.0);
}

TEST(TwoWay, HandWorkedTinyLine) {
  // u_c = g (b - h) / 2 with g = 0.4: 0.2 (b - h); no hold, no signal.
  Schedule schedule(testing::tiny_line());
  Trace trace = testing::tiny_trace();
  TwoWayCruise two_way(0.4);
  auto rec = simulate(schedule, trace, two_way, {});
  // Bus 0, visit 0: h = 100 (dummy), b = 100: u_c = 0; departs 15, arrives 67.
  EXPECT_DOUBLE_EQ(rec[0].u.cruise, 0.0);
  EXPECT_DOUBLE_EQ(rec[1].arrival, 67.0);
  // Visit 1 at 67: h = H + e = 102, b = 165 - 67 = 98: u_c = 0.2 (98 - 102) = -0.8,
  // inside [-1.988, 1.856]; arrives 67 + 20.4 + 60 - 0.8 - 1 = 145.6.
  EXPECT_NEAR(rec[1].u.cruise, -0.8, 1e-12);
  EXPECT_NEAR(rec[2].arrival, 145.6, 1e-12);
  // Visit 2 at 145.6: h = 100 - 4.4 = 95.6; bus 1 expected at 250, b = 104.4:
  // u_c = 0.2 (104.4 - 95.6) = 1.76; D = 0; final arrival 145.6 + 70 + 1.76 + 3 = 220.36.
  EXPECT_NEAR(rec[2].u.cruise, 1.76, 1e-12);
  EXPECT_NEAR(rec[3].arrival, 220.36, 1e-12);
  EXPECT_DOUBLE_EQ(rec[1].u.hold, 0.0);
  EXPECT_DOUBLE_EQ(rec[1].u.signal, 0.0);
}

TEST(TwoWay, ComputedWithinTheCruiseRange) {
  // Gain 2 at bus 0, visit 1: (98 - 102) = -4 is beyond c_save of segment 1,
  // (60 - 240 / 4.14) (1 - 0.02) = 1.988 s: the controller itself returns -1.988.
  Schedule schedule(testing::tiny_line());
  Trace trace = testing::tiny_trace();
  TwoWayCruise two_way(2.0);
  Simulation sim(schedule);
  sim.reset(trace);
  int checked = 0;
  while (const DecisionContext* c = sim.next()) {
    const Forces u = two_way.decide(*c);
    EXPECT_GE(u.cruise, c->ranges->cruise.lo);
    EXPECT_LE(u.cruise, c->ranges->cruise.hi);
    if (c->bus == 0 && c->visit == 1) {
      EXPECT_NEAR(u.cruise, -(60.0 - 240.0 / 4.14) * 0.98, 1e-12);
      ++checked;
    }
    sim.act(u);
  }
  EXPECT_EQ(checked, 1);
}

TEST(Follower, TheEarliestExpectedBusWhenBusesOvertake) {
  // Beijing, 19 buses, one loop, no noise: bus 5 loses 700 s on its first move, so buses
  // 6 and 7 pass it on segment 0. At bus 4's decision at station 5 (around 2600 s), bus 5
  // was seen late at station 1 (~2490 s) and bus 6 on time at station 2 (~2370 s): the
  // follower expected first at station 5 is bus 6, not bus 5.
  Schedule schedule(testing::beijing(19, 1));
  Trace trace(19, 20);
  trace.delay[trace.index(5, 0)] = 700.0;
  Simulation sim(schedule);
  sim.reset(trace);
  int checked = 0;
  while (const DecisionContext* c = sim.next()) {
    if (c->bus == 4 && c->visit == 5) {
      ASSERT_EQ(sim.last_visit(5), 1);
      const Follower f = expected_follower(*c);
      EXPECT_EQ(f.bus, 6);
      EXPECT_EQ(f.visit, 5);
      const int q = sim.last_visit(6);
      EXPECT_NEAR(f.arrival, sim.record(6, q).arrival + schedule.arrival(6, 5) - schedule.arrival(6, q), 1e-9);
      EXPECT_NEAR(backward_headway(*c), f.arrival - c->time, 1e-9);
      // The late bus 5 is expected later: its deviation (+700 - slack gained) persists.
      EXPECT_GT(predicted_arrival(sim, 5, 5), f.arrival);
      ++checked;
    }
    sim.act({});
  }
  EXPECT_EQ(checked, 1);
}

TEST(Baselines, RegisteredByName) {
  ControllerOptions o;
  o.backward_gain = 0.3;
  for (const char* name : {"backward", "two-way", "mpc"}) {
    const NamedController c = make_controller(name, o);
    EXPECT_EQ(c.name, name);
    EXPECT_EQ(c.make()->name(), name);
  }
  const auto names = controller_names();
  EXPECT_NE(std::find(names.begin(), names.end(), "two-way"), names.end());
}

}  // namespace
}  // namespace debunch
