// The corridor model of model.md §2 against hand-worked examples and a second, brute-force
// computation of the headway rules.
#include "debunch/sim/simulation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "debunch/control/controller.hpp"
#include "debunch/common/error.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "support/test_scenarios.hpp"

namespace debunch {
namespace {

SimulationOptions with_k(int k) {
  SimulationOptions o;
  o.downstream = k;
  return o;
}

TEST(Schedule, Equation1OnTheTinyLine) {
  // C = (10+5+50) + (20+5+60) + (0+5+70) = 225 > M H = 200, one loop: a line, R = 0.
  Schedule s(testing::tiny_line());
  EXPECT_DOUBLE_EQ(s.cycle_time(), 225.0);
  EXPECT_DOUBLE_EQ(s.recovery(), 0.0);
  const double bus0[4] = {0, 65, 150, 225};
  for (int p = 0; p < 4; ++p) {
    EXPECT_DOUBLE_EQ(s.arrival(0, p), bus0[p]);
    EXPECT_DOUBLE_EQ(s.arrival(1, p), bus0[p] + 100);
  }
  EXPECT_DOUBLE_EQ(s.departure(0, 0), 15.0);   // 0 + 0.1*100 + 5
  EXPECT_DOUBLE_EQ(s.departure(1, 1), 190.0);  // 165 + 20 + 5
}

TEST(Schedule, BeijingRecoveryIs41Seconds) {
  // model.md §2.2: C = 5659 s and M H = 5700 s with Table 2, so R = 41 s; the layover makes
  // every scheduled arrival headway exactly H, across loops too.
  Schedule s(testing::beijing());
  EXPECT_NEAR(s.cycle_time(), 5659.0, 1e-9);
  EXPECT_NEAR(s.recovery(), 41.0, 1e-9);
  EXPECT_NEAR(s.arrival(0, 20), 5700.0, 1e-9);           // one loop = M H
  EXPECT_NEAR(s.arrival(0, 20) - s.arrival(18, 0), 300.0, 1e-9);  // bus 0 back after bus 18
}

TEST(Schedule, ForceRangesOfSpec25) {
  Scenario sc = testing::tiny_line();
  sc.stations[1].signals = 2;
  sc.stations[2].signals = 0;
  sc.stations[1].volume_cost = 50;  // rho = 0.5
  Schedule s(sc);
  EXPECT_DOUBLE_EQ(s.ranges(0).hold.lo, 0.0);
  EXPECT_DOUBLE_EQ(s.ranges(0).hold.hi, 20.0);
  EXPECT_DOUBLE_EQ(s.ranges(0).signal.hi, 20.0);
  EXPECT_DOUBLE_EQ(s.ranges(1).signal.lo, -40.0);  // two signals
  EXPECT_DOUBLE_EQ(s.ranges(2).signal.lo, 0.0);    // no signal: u_k = 0
  EXPECT_DOUBLE_EQ(s.ranges(2).signal.hi, 0.0);
  // c_save = (r - l / v_max)(1 - rho), c_relax = l / v_min - r, l = 4 r.
  EXPECT_NEAR(s.ranges(0).cruise.lo, -(50 - 200 / 4.14) * 0.99, 1e-12);
  EXPECT_NEAR(s.ranges(1).cruise.lo, -(60 - 240 / 4.14) * 0.5, 1e-12);
  EXPECT_NEAR(s.ranges(0).cruise.hi, 200 / 3.88 - 50, 1e-12);
}

TEST(Simulation, HandWorkedExampleNoControl) {
  Schedule schedule(testing::tiny_line());
  Trace trace = testing::tiny_trace();
  NoControl none;
  auto rec = simulate(schedule, trace, none, with_k(2));
  auto at = [&](int i, int p) { return rec[static_cast<size_t>(i * 4 + p)]; };

  // Bus 0, visit 0: a = 0, dummy headway H + e = 100, D = 0.11 * 100 = 11, ready 11;
  // terminal rule: departs at the scheduled 15; arrives 15 + 50 + 2 = 67.
  EXPECT_DOUBLE_EQ(at(0, 0).headway, 100);
  EXPECT_DOUBLE_EQ(at(0, 0).dwell, 11);
  EXPECT_DOUBLE_EQ(at(0, 0).departure, 15);
  // Visit 1 at 67: first at station 1, dummy: e = 2, h = 102, d = 2, d~ = e = 2.
  EXPECT_DOUBLE_EQ(at(0, 1).arrival, 67);
  EXPECT_DOUBLE_EQ(at(0, 1).headway, 102);
  EXPECT_DOUBLE_EQ(at(0, 1).weighted_headway_deviation, 2);
  EXPECT_NEAR(at(0, 0).cost, 0.01 * 4 + 0.01 * 4, 1e-12);
  EXPECT_NEAR(at(0, 0).reward, std::exp(-0.08), 1e-12);
  EXPECT_NEAR(at(0, 1).dwell, 20.4, 1e-12);
  // Visit 2 at 67 + 20.4 + 60 - 1 = 146.4: e = -3.6; D = max(0, -0.02 * 96.4) = 0.
  EXPECT_NEAR(at(0, 2).arrival, 146.4, 1e-12);
  EXPECT_NEAR(at(0, 2).schedule_deviation, -3.6, 1e-12);
  EXPECT_DOUBLE_EQ(at(0, 2).dwell, 0);
  EXPECT_NEAR(at(0, 1).cost, 0.01 * 12.96 * 2, 1e-12);
  // Final arrival 146.4 + 70 + 3 = 219.4: the first return meets the dummy.
  EXPECT_NEAR(at(0, 3).arrival, 219.4, 1e-12);
  EXPECT_NEAR(at(0, 3).headway, 94.4, 1e-12);
  EXPECT_FALSE(at(0, 3).has_move);
  EXPECT_NEAR(at(0, 2).cost, 0.01 * 31.36 * 2, 1e-12);

  // Bus 1, visit 0 at 100: previous first-trip arrival 0, h = 100, k' = 1, d~ = 0;
  // D = 10, departs at the scheduled 115, arrives 115 + 50 + 10 = 175.
  EXPECT_DOUBLE_EQ(at(1, 0).headway, 100);
  EXPECT_DOUBLE_EQ(at(1, 0).departure, 115);
  EXPECT_DOUBLE_EQ(at(1, 1).arrival, 175);
  EXPECT_DOUBLE_EQ(at(1, 1).headway, 108);  // 175 - 67
  EXPECT_DOUBLE_EQ(at(1, 1).weighted_headway_deviation, 8);
  EXPECT_NEAR(at(1, 0).cost, 0.01 * (100 + 64), 1e-12);
  // Visit 2: 175 + 0.22 * 108 + 60 + 0 = 258.76; h = 258.76 - 146.4 = 112.36.
  EXPECT_NEAR(at(1, 2).arrival, 258.76, 1e-9);
  EXPECT_NEAR(at(1, 2).headway, 112.36, 1e-9);
  EXPECT_NEAR(at(1, 1).cost, 0.01 * (8.76 * 8.76 + 12.36 * 12.36), 1e-9);
  // Return at 258.76 + 70 - 2 = 326.76; previous return 219.4.
  EXPECT_NEAR(at(1, 3).arrival, 326.76, 1e-9);
  EXPECT_NEAR(at(1, 3).headway_deviation, 7.36, 1e-9);
  EXPECT_NEAR(at(1, 2).cost, 0.01 * (1.76 * 1.76 + 7.36 * 7.36), 1e-9);
}

// Returns fixed forces, to check clipping, Eq. 3-4 and the control terms of Eq. 13.
class Fixed final : public Controller {
 public:
  explicit Fixed(Forces u) : u_(u) {}
  Forces decide(const DecisionContext&) override { return u_; }
  std::string name() const override { return "fixed"; }

 private:
  Forces u_;
};

TEST(Simulation, ForcesMoveTheBusAndCost) {
  Scenario sc = testing::tiny_line();
  sc.terminal = TerminalRule::Layover;  // R = 0 here: no terminal wait at all
  Schedule schedule(sc);
  Trace trace = testing::tiny_trace();
  Fixed fixed({4.0, -3.0, 1.5});
  auto rec = simulate(schedule, trace, fixed, with_k(1));
  // Bus 0: ready 11, departs 11 + 4 = 15, arrives 15 + 50 - 3 + 1.5 + 2 = 65.5.
  EXPECT_DOUBLE_EQ(rec[0].departure, 15.0);
  EXPECT_DOUBLE_EQ(rec[1].arrival, 65.5);
  // e = 0.5, d~ = e (dummy); q_0 = 1.
  const double c = 0.01 * 0.25 * 2 + 0.01 * 16 + 0.01 * 1 * 9 + 0.01 * 2.25;
  EXPECT_NEAR(rec[0].cost, c, 1e-12);
  // Segment 1 has q = 2: the signal term doubles.
  const double e = rec[2].schedule_deviation;
  const double c1 = 0.01 * e * e + 0.01 * std::pow(rec[2].weighted_headway_deviation, 2) +
                    0.01 * 16 + 0.01 * 2 * 9 + 0.01 * 2.25;
  EXPECT_NEAR(rec[1].cost, c1, 1e-12);
}

TEST(Simulation, EachForceIsClippedToItsRange) {
  Schedule schedule(testing::tiny_line());
  Trace trace = testing::tiny_trace();
  Fixed big({100.0, -100.0, -100.0});
  auto rec = simulate(schedule, trace, big);
  for (int p = 0; p < 3; ++p) {
    const SegmentRanges& r = schedule.ranges(p);
    EXPECT_DOUBLE_EQ(rec[static_cast<size_t>(p)].u.hold, 20.0);
    EXPECT_DOUBLE_EQ(rec[static_cast<size_t>(p)].u.signal, -20.0);
    EXPECT_DOUBLE_EQ(rec[static_cast<size_t>(p)].u.cruise, r.cruise.lo);
  }
  Fixed neg({-5.0, 100.0, 100.0});
  rec = simulate(schedule, trace, neg);
  EXPECT_DOUBLE_EQ(rec[0].u.hold, 0.0);  // no early departure
  EXPECT_DOUBLE_EQ(rec[0].u.signal, 20.0);
  EXPECT_DOUBLE_EQ(rec[0].u.cruise, schedule.ranges(0).cruise.hi);
  // A switched-off strategy is forced to 0.
  SimulationOptions opts;
  opts.mask = {true, false, true};
  Simulation sim(schedule, opts);
  run(sim, trace, big);
  EXPECT_DOUBLE_EQ(sim.record(0, 0).u.signal, 0.0);
  EXPECT_DOUBLE_EQ(sim.record(0, 0).u.hold, 20.0);
}

TEST(Simulation, TerminalModes) {
  // Beijing, 19 buses: R = 41 s. Layover: the bus always rests R. Schedule: it waits for
  // the scheduled departure but no longer.
  Schedule schedule(testing::beijing(19, 2));
  Trace trace(19, 40);  // no disturbance at all
  ScheduleHolding none;  // holds the slack s_j = 10 s: exactly on schedule without noise
  auto rec = simulate(schedule, trace, none);
  // With no noise every bus keeps schedule exactly (dwell beta H at headway H).
  for (const auto& r : rec) {
    EXPECT_NEAR(r.schedule_deviation, 0.0, 1e-9);
    EXPECT_NEAR(r.headway, 300.0, 1e-9);
  }
  NoControl no_control;  // without holding the slack, every stop gains 10 s
  // (visit 0 waits for its scheduled departure by the terminal rule; visit 1 leaves early)
  EXPECT_NEAR(simulate(schedule, trace, no_control)[2].schedule_deviation, -10.0, 1e-9);
  // A late arrival at the terminal: delay 60 s on bus 3's last move of loop 1.
  trace.delay[trace.index(3, 19)] = 60.0;
  rec = simulate(schedule, trace, none);
  const VisitRecord& back = rec[static_cast<size_t>(3 * 41 + 20)];
  EXPECT_NEAR(back.schedule_deviation, 60.0, 1e-9);
  // Schedule rule: ready = a + D > scheduled departure, so it leaves at a + D.
  EXPECT_NEAR(back.departure, back.arrival + back.dwell, 1e-9);

  Scenario lay = testing::beijing(19, 2);
  lay.terminal = TerminalRule::Layover;
  Schedule ls(lay);
  auto lrec = simulate(ls, trace, none);
  const VisitRecord& lback = lrec[static_cast<size_t>(3 * 41 + 20)];
  EXPECT_NEAR(lback.departure, lback.arrival + lback.dwell + 41.0, 1e-9);
  // An early bus under the schedule rule waits for the scheduled departure.
  trace.delay[trace.index(3, 19)] = -30.0;
  rec = simulate(schedule, trace, none);
  EXPECT_NEAR(rec[static_cast<size_t>(3 * 41 + 20)].departure, schedule.departure(3, 20), 1e-9);
}

// Brute-force model.md §2.4 from the records alone: sort all arrivals by (time, bus), walk
// them in order and recompute h, d and d~ with the dummy and fewer-than-k rules.
void check_headway_rules(const Schedule& schedule, const std::vector<VisitRecord>& rec, int k) {
  const int n = schedule.stations(), v = schedule.visits_per_bus();
  const int m_buses = schedule.scenario().buses;
  const double H = schedule.scenario().headway;
  struct Arr {
    double t;
    int bus, visit;
  };
  std::vector<Arr> all;
  for (int i = 0; i < m_buses; ++i)
    for (int p = 0; p < v; ++p) all.push_back({rec[static_cast<size_t>(i * v + p)].arrival, i, p});
  std::sort(all.begin(), all.end(), [](const Arr& x, const Arr& y) {
    return x.t < y.t || (x.t == y.t && x.bus < y.bus);
  });
  std::map<int, std::vector<double>> seen;  // key: station, or -1 for first trips at 0
  for (const Arr& x : all) {
    const int key = x.visit == 0 ? -1 : x.visit % n;
    auto& prev = seen[key];
    const VisitRecord& r = rec[static_cast<size_t>(x.bus * v + x.visit)];
    const double e = x.t - schedule.arrival(x.bus, x.visit);
    const double h = prev.empty() ? H + e : x.t - prev.back();
    const int kk = std::min<int>(k, static_cast<int>(prev.size()));
    double dt = kk == 0 ? e : 0.0;
    for (int m = 1; m <= kk; ++m) {
      const double w = m < kk ? 1.0 / std::pow(2.0, m) : 1.0 / std::pow(2.0, kk - 1);
      dt += w * (x.t - prev[prev.size() - static_cast<size_t>(m)] - m * H);
    }
    EXPECT_NEAR(r.headway, h, 1e-9) << "bus " << x.bus << " visit " << x.visit;
    EXPECT_NEAR(r.weighted_headway_deviation, dt, 1e-9) << "bus " << x.bus << " visit " << x.visit;
    prev.push_back(x.t);
  }
}

TEST(Simulation, HeadwayRulesMatchBruteForce) {
  Schedule schedule(testing::beijing(19, 2));
  DisturbanceModel model(schedule);
  for (int k : {1, 2, 3, 5}) {
    Trace trace = model.sample(static_cast<uint64_t>(k));
    NoControl none;
    check_headway_rules(schedule, simulate(schedule, trace, none, with_k(k)), k);
  }
}

TEST(Simulation, WeightsOfEquation10) {
  // Station 1 of the Beijing line at visit 1 of bus 3 has k' = min(k, 3) previous buses.
  // With no noise every d^(m) is 0, so perturb one bus: bus 2 arrives 12 s late at visit
  // 1. Bus 3 then has d^(1) = -12, d^(2) = d^(3) = 0 (it is on time against buses 1, 0).
  Schedule schedule(testing::beijing(19, 2));
  Trace trace(19, 40);
  trace.delay[trace.index(2, 0)] = 12.0;
  NoControl none;
  for (int k : {1, 2, 3, 5}) {
    auto rec = simulate(schedule, trace, none, with_k(k));
    const double dt = rec[static_cast<size_t>(3 * 41 + 1)].weighted_headway_deviation;
    // w_1 = 1 (k' = 1), 1/2 (k' = 2), 1/2 (k' = 3, weights 1/2, 1/4, 1/4).
    const double w1 = k == 1 ? 1.0 : 0.5;
    EXPECT_NEAR(dt, -12.0 * w1, 1e-9) << "k = " << k;
  }
}

TEST(Simulation, OvertakingKeepsEventOrder) {
  // Bus 0 is delayed so much that bus 1 passes it between stations 1 and 2.
  Schedule schedule(testing::tiny_line());
  Trace trace = testing::tiny_trace();
  trace.delay[trace.index(0, 1)] = 200.0;  // bus 0: 67 + 20.4 + 60 + 200 = 347.4 at station 2
  NoControl none;
  auto rec = simulate(schedule, trace, none, with_k(2));
  // Bus 1 reaches station 2 first (258.76) and meets the dummy: h = H + e.
  EXPECT_NEAR(rec[4 + 2].arrival, 258.76, 1e-9);
  EXPECT_NEAR(rec[4 + 2].headway, 100 + 8.76, 1e-9);
  // Bus 0 arrives later and measures its headway against bus 1: 347.4 - 258.76.
  EXPECT_NEAR(rec[2].arrival, 347.4, 1e-9);
  EXPECT_NEAR(rec[2].headway, 347.4 - 258.76, 1e-9);
  check_headway_rules(schedule, rec, 2);
}

TEST(Simulation, StepApiReportsLandedRewards) {
  Schedule schedule(testing::tiny_line());
  Trace trace = testing::tiny_trace();
  Simulation sim(schedule);
  sim.reset(trace);
  int decisions = 0, landed = 0, last = 0;
  double reward_sum = 0;
  while (const DecisionContext* c = sim.next()) {
    ++decisions;
    EXPECT_EQ(c->visit, sim.last_visit(c->bus));
    for (const LandedMove& m : sim.landed()) {
      ++landed;
      reward_sum += m.reward;
      last += m.last;
    }
    sim.act({});
  }
  for (const LandedMove& m : sim.landed()) {
    ++landed;
    reward_sum += m.reward;
    last += m.last;
  }
  EXPECT_EQ(decisions, 6);  // 2 buses x 3 moves
  EXPECT_EQ(landed, 6);
  EXPECT_EQ(last, 2);
  double expected = 0;
  for (const auto& r : sim.records()) expected += r.has_move ? r.reward : 0.0;
  EXPECT_NEAR(reward_sum, expected, 1e-12);
  EXPECT_THROW(sim.act({}), std::logic_error);
}

// model.md §2.4: controllers are causal. The context offers only a CorridorHistory (arrivals
// so far): no whole Simulation, no records, no trace.
template <class C>
concept ExposesSimulation = requires(const C& c) { c.simulation; };
template <class H>
concept ExposesRecords = requires(const H& h) { h.record(0, 0); };
template <class H>
concept ExposesRecordList = requires(const H& h) { h.records(); };
static_assert(!ExposesSimulation<DecisionContext>, "the context must not hand out the simulation");
static_assert(!ExposesRecords<CorridorHistory> && !ExposesRecordList<CorridorHistory>,
              "the history must not hand out records (they hold the delays)");
static_assert(ExposesRecords<Simulation>, "the concepts above would detect a record accessor");
static_assert(std::is_same_v<decltype(DecisionContext::history), const CorridorHistory*>);

// A controller that does its worst with what it is given: it casts the history back to
// the simulation and reads the record of the move it is deciding. It must see no delay.
class Peeker final : public Controller {
 public:
  Forces decide(const DecisionContext& c) override {
    const auto* state = dynamic_cast<const CorridorState*>(c.history);  // the object behind it
    if (state == nullptr) throw std::logic_error("the history is not the corridor's state");
    seen.push_back(state->record(c.bus, c.visit).delay);
    // Arrivals so far are readable; the next one is not.
    EXPECT_DOUBLE_EQ(c.history->arrival(c.bus, c.visit), c.time);
    EXPECT_EQ(c.history->last_visits()[static_cast<size_t>(c.bus)], c.visit);
    EXPECT_EQ(c.history->last_arrivals()[static_cast<size_t>(c.bus)], c.time);
    EXPECT_THROW(c.history->arrival(c.bus, c.visit + 1), Error);
    EXPECT_THROW(c.history->arrival(c.schedule->scenario().buses, 0), Error);
    return {};
  }
  std::string name() const override { return "peeker"; }
  std::vector<double> seen;
};

TEST(Simulation, ControllersCannotReadTheComingDelay) {
  // The tiny trace's delays are all non-zero but two; whatever the peeker reads at a
  // decision is 0, the record's value before the move happens.
  Schedule schedule(testing::tiny_line());
  const Trace trace = testing::tiny_trace();
  Peeker peeker;
  Simulation sim(schedule);
  run(sim, trace, peeker);
  ASSERT_EQ(peeker.seen.size(), 6U);  // 2 buses x 3 moves
  for (double w : peeker.seen) EXPECT_EQ(w, 0.0);
  // Once the moves happened the records hold the trace's delays (outputs unchanged):
  // w of the worked example, bus-major.
  const double w[2][3] = {{2, -1, 3}, {10, 0, -2}};
  for (int i = 0; i < 2; ++i)
    for (int p = 0; p < 3; ++p) EXPECT_EQ(sim.record(i, p).delay, w[i][p]);
  EXPECT_EQ(sim.record(0, 3).delay, 0.0);  // the last visit has no move
}

// Records the order of decisions.
class OrderRecorder final : public Controller {
 public:
  Forces decide(const DecisionContext& c) override {
    order.emplace_back(c.time, c.bus);
    return {};
  }
  std::string name() const override { return "order"; }
  std::vector<std::pair<double, int>> order;
};

TEST(Simulation, TiesAtEqualTimesGoToTheLowerBusIndex) {
  // Tiny line, no demand noise, no control. Visit 0: bus 0 arrives at 0, h = H (dummy),
  // D = 0.1 * 100 = 10, waits for its scheduled departure 15 (terminal rule); bus 1
  // arrives at 100, h = 100, D = 10, leaves at 115. With w = 110 and 10 on those moves
  // both reach station 1 at 15 + 50 + 110 = 115 + 50 + 10 = 175 s.
  Schedule schedule(testing::tiny_line());
  Trace trace(2, 3);
  trace.delay[trace.index(0, 0)] = 110.0;
  trace.delay[trace.index(1, 0)] = 10.0;
  OrderRecorder rec;
  Simulation sim(schedule);
  run(sim, trace, rec);
  ASSERT_GE(rec.order.size(), 4U);
  // Decisions: (0, bus 0), (100, bus 1), then both at 175: bus 0 first (model.md §2.4).
  EXPECT_EQ(rec.order[2], std::make_pair(175.0, 0));
  EXPECT_EQ(rec.order[3], std::make_pair(175.0, 1));
  // So bus 0 meets nobody at station 1 (dummy: h = H + e, e = 175 - 65 = 110) and bus 1
  // meets bus 0's arrival of the same instant: h = 0.
  EXPECT_DOUBLE_EQ(sim.record(0, 1).headway, 210.0);
  EXPECT_DOUBLE_EQ(sim.record(1, 1).headway, 0.0);
  EXPECT_DOUBLE_EQ(sim.record(1, 1).schedule_deviation, 10.0);  // 175 - 165
}

TEST(Simulation, RhoIsOneOnceTheVolumeReachesSaturation) {
  // rho_j = min(1, q_j / q_sat) (model.md §2.5) with q_sat = 100: q = 100, 250, 50.
  Scenario sc = testing::tiny_line();
  sc.stations[0].volume_cost = 100.0;
  sc.stations[1].volume_cost = 250.0;
  sc.stations[2].volume_cost = 50.0;
  const Schedule s(sc);
  EXPECT_DOUBLE_EQ(s.rho(0), 1.0);
  EXPECT_DOUBLE_EQ(s.rho(1), 1.0);
  EXPECT_DOUBLE_EQ(s.rho(2), 0.5);
  // The truncated normal's mean moves by kappa rho_j (model.md §2.3): 0 + 10 * rho before
  // truncation, so saturated segments have the same delay mean.
  const DisturbanceModel model(s);
  EXPECT_DOUBLE_EQ(model.delay_mean(0), model.delay_mean(1));
  EXPECT_LT(model.delay_mean(2), model.delay_mean(0));
}

TEST(Simulation, LayoverRestsAtVisitZeroToo) {
  // Tiny line with H = 150: C = (50 + 15 + 5) + (60 + 30 + 5) + (70 + 0 + 5) = 240,
  // M H = 300, so R = 60 s. Layover rule: bus 0 arrives at 0, h = H = 150 (dummy),
  // D = 0.1 * 150 = 15, ready = 0 + 15 + 60 = 75; no control, no delay: it leaves at 75
  // and reaches station 1 at 75 + 50 = 125.
  Scenario sc = testing::tiny_line();
  sc.headway = 150.0;
  sc.terminal = TerminalRule::Layover;
  const Schedule schedule(sc);
  ASSERT_DOUBLE_EQ(schedule.recovery(), 60.0);
  Trace trace(2, 3);
  Simulation sim(schedule);
  sim.reset(trace);
  const DecisionContext* c = sim.next();
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->visit, 0);
  EXPECT_DOUBLE_EQ(c->ready, 75.0);
  sim.act({});
  while ((c = sim.next()) != nullptr) sim.act({});
  EXPECT_DOUBLE_EQ(sim.record(0, 0).departure, 75.0);
  EXPECT_DOUBLE_EQ(sim.record(0, 1).arrival, 125.0);
}

TEST(Simulation, ControllersSeeTheSameDraws) {
  // Common random numbers: the trace is drawn from (seed, bus, visit) alone, so two
  // controllers on one seed get identical w and delta-beta in every record.
  Schedule schedule(testing::beijing(19, 2));
  DisturbanceModel model(schedule);
  Trace trace = model.sample(7);
  NoControl none;
  HeadwayHolding headway;
  auto a = simulate(schedule, trace, none);
  auto b = simulate(schedule, trace, headway);
  for (size_t x = 0; x < a.size(); ++x) {
    EXPECT_EQ(a[x].delay, b[x].delay);
    EXPECT_EQ(a[x].demand_noise, b[x].demand_noise);
  }
  EXPECT_NE(a[100].arrival, b[100].arrival);
}

TEST(Simulation, DivergingDwellIsAnErrorNotInfinity) {
  // One bus, one loop of 60 stops: r = 50 s, beta = 0.5, no slack, H = 100 s, and demand
  // noise +0.4 at every stop, so the dwell is 0.9 h. A lone bus's headway is H + e (the
  // dummy bus on schedule, model.md §2.4), so with no delay
  //   e_{p+1} = e_p + 0.9 (H + e_p) - 0.5 H = 1.9 e_p + 40,  e_0 = 0
  // (visit 0 leaves at 90 s, after its scheduled departure 50 s), i.e.
  //   e_p = 40 (1.9^p - 1) / 0.9,  and the scheduled arrival is t_p = 100 p.
  std::string text = "name = \"runaway\"\n[service]\nbuses = 1\nheadway = 100.0\nloops = 1\n"
                     "[stations]\nslack = 0.0\nrun_time = [50.0";
  for (int j = 1; j < 60; ++j) text += ", 50.0";
  text += "]\ndemand_rate = 0.5\n";
  const Scenario sc = parse_scenario(text, "runaway.toml");
  const Schedule schedule(sc);
  Trace trace(1, 60);
  std::fill(trace.demand_noise.begin(), trace.demand_noise.end(), 0.4);
  auto e_closed = [](int p) { return 40.0 * (std::pow(1.9, p) - 1.0) / 0.9; };
  int first_past = 0;  // the first visit whose arrival passes kMaxClock
  while (100.0 * first_past + e_closed(first_past) <= kMaxClock) ++first_past;
  ASSERT_EQ(first_past, 38);  // 1.9^p > 2.25e10 first at p = 38 (1.9^37 = 2.0e10)

  Simulation sim(schedule);
  sim.reset(trace);
  std::string message;
  try {
    while (const DecisionContext* ctx = sim.next()) {
      EXPECT_NEAR(ctx->schedule_deviation, e_closed(ctx->visit), 1e-9 * (1.0 + e_closed(ctx->visit)));
      sim.act(Forces{});
    }
  } catch (const Error& err) {
    message = err.what();
  }
  EXPECT_NE(message.find("runaway.toml: the run diverged: bus 0 would reach visit 38 at"), std::string::npos)
      << message;
  EXPECT_EQ(sim.last_visit(0), 37);

  // The whole-run entry point refuses the same way; a shorter line runs to the end.
  NoControl none;
  EXPECT_THROW(simulate(schedule, trace, none), Error);
  Scenario short_line = sc;
  short_line.stations.resize(20);
  const Schedule short_schedule(short_line);
  Trace short_trace(1, 20);
  std::fill(short_trace.demand_noise.begin(), short_trace.demand_noise.end(), 0.4);
  const auto rec = simulate(short_schedule, short_trace, none);
  EXPECT_NEAR(rec.back().schedule_deviation, e_closed(20), 1e-9 * e_closed(20));
}

}  // namespace
}  // namespace debunch
