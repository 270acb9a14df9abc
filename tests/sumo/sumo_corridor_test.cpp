// The SUMO backend on the tiny ring: 3 stops, 2 signals, 3 buses, 2 loops.
// ctest runs every test in its own process (libsumo: one simulation per process).
#include <gtest/gtest.h>
#include <libsumo/libsumo.h>

#include <cmath>
#include <map>
#include <set>
#include <nlohmann/json.hpp>
#include <sstream>

#include "support/cli_support.hpp"
#include "support/rider_count.hpp"
#include "debunch/control/controller.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/sumo/sumo_corridor.hpp"

namespace debunch::sumo {
namespace {

namespace fs = std::filesystem;
using debunch::testing::run_cli;

const std::string kTiny = std::string(DEBUNCH_SOURCE_DIR) + "/scenarios/examples/sumo-tiny-ring.toml";

struct Tiny {
  Schedule schedule{load_scenario(kTiny)};
  Network network = plan_network(schedule.scenario());
  fs::path dir = debunch::testing::process_temp_root() / "tiny";
  NetworkFiles files = write_network(schedule, network, dir);
  Trace trace = DisturbanceModel(schedule).sample(3);

  SumoRunOptions run(uint64_t seed = 3) const {
    SumoRunOptions r;
    r.seed = seed;
    r.work = dir / ("run-" + std::to_string(seed));
    return r;
  }
};

// Returns fixed forces; counts its decisions per (bus, visit).
class Fixed final : public Controller {
 public:
  explicit Fixed(Forces u) : u_(u) {}
  Forces decide(const DecisionContext& c) override {
    ++seen[{c.bus, c.visit}];
    return u_;
  }
  std::string name() const override { return "fixed"; }
  std::map<std::pair<int, int>, int> seen;

 private:
  Forces u_;
};

TEST(SumoCorridor, EveryArrivalIsDetectedExactlyOnceInOrder) {
  Tiny t;
  SumoCorridor corridor(t.schedule, t.network, t.files, {}, t.run());
  corridor.reset(t.trace);
  Fixed ctl({});
  size_t landed = 0;
  std::set<std::pair<int, int>> moves;
  while (const DecisionContext* c = corridor.next()) {
    for (const LandedMove& m : corridor.landed()) EXPECT_TRUE(moves.insert({m.bus, m.visit}).second);
    landed += corridor.landed().size();
    corridor.act(ctl.decide(*c));
  }
  for (const LandedMove& m : corridor.landed()) EXPECT_TRUE(moves.insert({m.bus, m.visit}).second);
  landed += corridor.landed().size();
  const Scenario& s = t.schedule.scenario();
  const int moves_per_bus = s.loops * s.station_count();  // L N = 6
  // One decision per (bus, visit) with a move, one landed reward per move.
  EXPECT_EQ(ctl.seen.size(), static_cast<size_t>(s.buses * moves_per_bus));
  for (const auto& [key, n] : ctl.seen) EXPECT_EQ(n, 1) << key.first << "," << key.second;
  EXPECT_EQ(landed, static_cast<size_t>(s.buses * moves_per_bus));
  for (int i = 0; i < s.buses; ++i) {
    EXPECT_EQ(corridor.last_visit(i), moves_per_bus);
    for (int p = 1; p <= moves_per_bus; ++p) {
      // Each arrival after the previous departure, by at least the free-flow time of 300 m
      // at the lane's speed limit.
      EXPECT_GT(corridor.record(i, p).arrival, corridor.record(i, p - 1).departure + 300.0 / kLaneSpeed);
    }
  }
  const SumoMeasures m = corridor.finish();
  EXPECT_EQ(m.teleports, 0);
  EXPECT_GT(m.cross_vehicles, 0);
}

TEST(SumoCorridor, DepartureIsArrivalPlusDwellPlusHoldWithinOneStep) {
  Tiny t;
  SumoCorridor corridor(t.schedule, t.network, t.files, {}, t.run());
  corridor.reset(t.trace);
  Fixed ctl({7.0, 0.0, 0.0});
  drive(corridor, ctl);
  const Scenario& s = t.schedule.scenario();
  const double step = 1.0;
  int checked = 0;
  for (int i = 0; i < s.buses; ++i)
    for (int p = 0; p < t.schedule.visits_per_bus() - 1; ++p) {
      const VisitRecord& r = corridor.record(i, p);
      EXPECT_DOUBLE_EQ(r.u.hold, 7.0);
      // Dwell by the demand rule of model.md §2.4 with the trace's noise.
      const double beta = s.stations[static_cast<size_t>(p % 3)].demand_rate + t.trace.demand_noise[t.trace.index(i, p)];
      EXPECT_DOUBLE_EQ(r.dwell, std::max(0.0, beta * r.headway));
      double planned = r.arrival + r.dwell + 7.0;
      if (p % 3 == 0) planned = std::max(planned, t.schedule.departure(i, p));  // terminal rule
      EXPECT_NEAR(r.departure, planned, step) << "bus " << i << " visit " << p;
      ++checked;
    }
  EXPECT_EQ(checked, 18);
}

// The signal's phase at time `time` under its fixed plan, given a time `ref` at which
// phase 0 started; durations G, Y, Gx, Y.
int planned_phase(double time, double ref, const std::vector<double>& durations, double cycle) {
  double pos = std::fmod(time - ref, cycle);
  if (pos < 0) pos += cycle;
  for (size_t q = 0; q < durations.size(); ++q) {
    if (pos < durations[q]) return static_cast<int>(q);
    pos -= durations[q];
  }
  return 0;
}

// Runs the tiny ring with signal force `signal` on bus 0's moves until one request is
// granted (none after), checks that the signal left its plan for about the seconds granted
// and was back on its offset within a cycle, and returns the action and bus 0's arrivals.
struct SignalRun {
  SumoCorridor::PriorityAction action;
  std::vector<double> arrivals;  // bus 0, by visit
};
SignalRun run_signal_request(double signal) {
  Tiny t;
  const double cycle = 60.0;
  // Every step: each signal's phase.
  std::map<std::string, std::vector<std::pair<double, int>>> phases;
  std::map<std::string, double> first_switch;  // the next switch seen at the first step
  SumoRunOptions run = t.run();
  run.on_step = [&](double now) {
    for (const Signal& sg : t.network.signals) {
      phases[sg.id].emplace_back(now, libsumo::TrafficLight::getPhase(sg.id));
      if (!first_switch.count(sg.id)) first_switch[sg.id] = libsumo::TrafficLight::getNextSwitch(sg.id);
    }
  };
  SumoCorridor corridor(t.schedule, t.network, t.files, {}, run);
  corridor.reset(t.trace);
  while (const DecisionContext* c = corridor.next()) {
    const bool ask = signal != 0 && c->bus == 0 && corridor.priority_actions().empty();
    corridor.act({0.0, ask ? signal : 0.0, 0.0});
  }
  SignalRun out;
  for (int p = 0; p < t.schedule.visits_per_bus(); ++p) out.arrivals.push_back(corridor.record(0, p).arrival);
  if (signal == 0) {
    EXPECT_TRUE(corridor.priority_actions().empty());
    return out;
  }
  EXPECT_EQ(corridor.priority_actions().size(), 1u);
  if (corridor.priority_actions().empty()) return out;
  const auto& first = corridor.priority_actions().front();
  out.action = first;
  const Signal& sg = t.network.signals[static_cast<size_t>(first.signal)];
  const std::vector<double> durations = {sg.green, 3.0, sg.cross_green, 3.0};
  EXPECT_DOUBLE_EQ(sg.green + 3.0 + sg.cross_green + 3.0, cycle);
  const auto& seen = phases[sg.id];
  // Reference: at the first step (before any request) the signal is in phase q until
  // its next switch, so phase 0 began at that switch minus the durations of phases 0...q.
  EXPECT_FALSE(seen.empty());
  if (seen.empty()) return out;
  EXPECT_LT(seen.front().first, first.time);
  double ref = first_switch[sg.id];
  for (int q = 0; q <= seen.front().second; ++q) ref -= durations[static_cast<size_t>(q)];
  int before = 0, differ = 0, after = 0;
  for (const auto& [time, phase] : seen) {
    const int plan = planned_phase(time, ref, durations, cycle);
    const bool on_plan = phase == plan || phase == planned_phase(time - 1.0, ref, durations, cycle) ||
                         phase == planned_phase(time + 1.0, ref, durations, cycle);  // one step of slack
    if (time < first.time) {
      EXPECT_TRUE(on_plan) << "before any request, t = " << time;
      ++before;
    } else if (time < first.time + cycle + std::fabs(first.seconds) + 10.0) {
      differ += phase != plan;
    } else {
      EXPECT_TRUE(on_plan) << "offset not restored at t = " << time << ": phase " << phase << ", plan " << plan;
      ++after;
    }
  }
  EXPECT_GT(before, 0);
  EXPECT_NE(first.seconds, 0.0);
  // The phases differ from the plan for about the seconds granted (one step of slack).
  EXPECT_GE(differ, static_cast<int>(std::fabs(first.seconds)) - 1);
  EXPECT_GT(differ, 0);
  EXPECT_GT(after, 60);
  return out;
}

TEST(SumoCorridor, PriorityChangesThePhaseAndTheOffsetIsRestoredWithinACycle) {
  const SignalRun r = run_signal_request(-20.0);
  EXPECT_NE(r.action.kind, SumoCorridor::SignalAction::RedExtension);
}

TEST(SumoCorridor, HoldAtTheSignalExtendsTheRedByItsShareAndTheOffsetIsRestored) {
  // u_k = +20 s over the tiny ring's 1 signal per segment: a share of 20 s, red extension
  // by min(20, green - min_green) when bus 0 would meet red.
  const SignalRun held = run_signal_request(20.0);
  ASSERT_EQ(held.action.kind, SumoCorridor::SignalAction::RedExtension);
  EXPECT_GT(held.action.seconds, 0.0);
  EXPECT_LE(held.action.seconds, 20.0);
  // The same run without any request: identical up to the extension (a request that is not
  // granted changes nothing in SUMO), then bus 0 reaches the next stop later by the seconds
  // of red it waited more (within a step or two of the queue's discharge).
  const SignalRun plain = run_signal_request(0.0);
  ASSERT_EQ(plain.arrivals.size(), held.arrivals.size());
  size_t p = 0;
  while (p < held.arrivals.size() && held.arrivals[p] <= held.action.time) {
    EXPECT_DOUBLE_EQ(held.arrivals[p], plain.arrivals[p]) << "visit " << p << ", before the extension";
    ++p;
  }
  ASSERT_LT(p, held.arrivals.size());
  const double later = held.arrivals[p] - plain.arrivals[p];
  EXPECT_GE(later, held.action.seconds - 1.0) << "visit " << p;
  EXPECT_LE(later, held.action.seconds + 2.0) << "visit " << p;
}

TEST(SumoCorridor, CruiseAdviceSetsTheBusSpeed) {
  // Uncalibrated free speed v_j = l_j / r_j = 5 m/s; cruise u_c gives l / (l / v + u_c).
  for (const double cruise : {-5.0, 5.0}) {
    // One process, two runs one after the other (close, then start again).
    Tiny t;
    double top = 0.0;
    SumoRunOptions run = t.run();
    const SumoCorridor* seen = nullptr;
    run.on_step = [&](double) {
      // After the first move (from the depot, a longer way at a proportionally higher speed).
      if (seen == nullptr || seen->last_visit(1) < 1) return;
      for (const std::string& id : libsumo::Vehicle::getIDList())
        if (id == "bus1") top = std::max(top, libsumo::Vehicle::getSpeed(id));
    };
    SumoCorridor corridor(t.schedule, t.network, t.files, {}, run);
    seen = &corridor;
    corridor.reset(t.trace);
    Fixed ctl({0.0, 0.0, cruise});
    drive(corridor, ctl);
    corridor.finish();
    const double expected = 300.0 / (300.0 / 5.0 + cruise);  // 5.4545 or 4.6154 m/s
    EXPECT_NEAR(top, expected, 0.02) << "cruise " << cruise;
    EXPECT_DOUBLE_EQ(corridor.record(1, 1).u.cruise, cruise);
  }
}

TEST(SumoCorridor, ControllersSeeTheSameDecisionContextAsInTheAbstractWorld) {
  Tiny t;
  SimulationOptions opts;
  opts.downstream = 1;
  SumoCorridor corridor(t.schedule, t.network, t.files, opts, t.run());
  corridor.reset(t.trace);
  const Scenario& s = t.schedule.scenario();
  std::map<int, std::vector<double>> at_station;  // arrivals so far by group, from the contexts
  int n = 0;
  while (const DecisionContext* c = corridor.next()) {
    const int group = arrival_group(c->visit, 3);
    const std::vector<double>& prev = at_station[group];
    // The model.md §2.4 rules, worked out here from the arrivals seen.
    const double t_sched = t.schedule.arrival(c->bus, c->visit);
    EXPECT_EQ(c->station, c->visit % 3);
    EXPECT_EQ(c->trip, c->visit / 3);
    EXPECT_EQ(c->terminal, c->visit % 3 == 0);
    EXPECT_DOUBLE_EQ(c->scheduled_arrival, t_sched);
    EXPECT_DOUBLE_EQ(c->scheduled_departure, t.schedule.departure(c->bus, c->visit));
    EXPECT_DOUBLE_EQ(c->schedule_deviation, c->time - t_sched);
    const double h = prev.empty() ? s.headway + (c->time - t_sched) : c->time - prev.back();
    EXPECT_DOUBLE_EQ(c->headway, h);
    EXPECT_DOUBLE_EQ(c->headway_deviation, h - s.headway);
    EXPECT_DOUBLE_EQ(c->weighted_headway_deviation, prev.empty() ? c->time - t_sched : h - s.headway);  // k = 1
    const double beta = s.stations[static_cast<size_t>(c->station)].demand_rate +
                        t.trace.demand_noise[t.trace.index(c->bus, c->visit)];
    EXPECT_DOUBLE_EQ(c->dwell, std::max(0.0, beta * h));
    EXPECT_DOUBLE_EQ(c->ready, c->time + c->dwell);  // terminal = "schedule": no layover in ready
    EXPECT_EQ(c->ranges, &t.schedule.ranges(c->station));
    EXPECT_EQ(c->schedule, &t.schedule);
    ASSERT_NE(c->history, nullptr);  // the corridor's state (arrival_rules.hpp), causal
    EXPECT_EQ(&c->history->schedule(), &t.schedule);
    EXPECT_EQ(c->history->last_visits().data(), corridor.last_visits().data());
    EXPECT_EQ(c->history->last_visit(c->bus), c->visit);
    EXPECT_DOUBLE_EQ(c->history->arrival(c->bus, c->visit), c->time);
    EXPECT_THROW(c->history->arrival(c->bus, c->visit + 1), Error);  // causal
    EXPECT_EQ(c->history->arrivals_at(c->visit).size(), prev.size() + 1);
    at_station[group].push_back(c->time);
    corridor.act({});
    ++n;
  }
  EXPECT_EQ(n, 18);
}

TEST(SumoCorridor, BusesEnterAtTheirScheduledDispatch) {
  // Visit 0 is at the depot's stop: every bus is there at i H (one step of slack).
  Tiny t;
  SumoCorridor corridor(t.schedule, t.network, t.files, {}, t.run());
  corridor.reset(t.trace);
  Fixed ctl({});
  drive(corridor, ctl);
  const double H = t.schedule.scenario().headway;
  for (int i = 0; i < t.schedule.scenario().buses; ++i) {
    EXPECT_NEAR(corridor.record(i, 0).arrival, i * H, 1.0) << "bus " << i;
    EXPECT_DOUBLE_EQ(corridor.record(i, 0).scheduled_arrival, i * H);
  }
}

// --- passenger mode (model.md §9) ------------------------------------------------------------

// The tiny ring with riders instead of its demand rule: b = 2 s, b_a = 1.5 s, 2 s of dead
// time; lambda_j H = 4, 4.8, 2.4 riders per headway, so a capacity of 5 binds now and then.
std::string tiny_riders_toml(const std::string& doors, int capacity) {
  std::string text = read_file(kTiny);
  const size_t at = text.find("demand_rate");
  text.erase(at, text.find('\n', at) - at + 1);  // [passengers] gives beta_j = lambda_j b
  return text +
         "\n[passengers]\narrival_rate = [0.05, 0.06, 0.03]\nalight_share = [1.0, 0.5, 0.5]\n"
         "board_time = 2.0\nalight_time = 1.5\ndead_time = 2.0\ndoors = \"" +
         doors + "\"\ncapacity = " + std::to_string(capacity) + "\n";
}

struct TinyRiders {
  Schedule schedule;
  Network network = plan_network(schedule.scenario());
  fs::path dir = debunch::testing::process_temp_root() / "tiny-riders";
  NetworkFiles files = write_network(schedule, network, dir);
  Trace trace = DisturbanceModel(schedule).sample(3);  // rider_seed 3

  explicit TinyRiders(const std::string& doors = "parallel", int capacity = 5)
      : schedule(parse_scenario(tiny_riders_toml(doors, capacity), kTiny, {})) {}
  SumoRunOptions run() const {
    SumoRunOptions r;
    r.seed = 3;
    r.work = dir / "run";
    return r;
  }
  size_t at(int bus, int visit) const {
    return static_cast<size_t>(bus) * static_cast<size_t>(schedule.visits_per_bus()) + static_cast<size_t>(visit);
  }
};

// Every record's dwell is model.md §9's from its own B and A (by hand: 2 + max(2 B, 1.5 A), or
// 2 + 2 B + 1.5 A), no demand noise, and the bus leaves a + D + u_b later within one step.
TEST(SumoPassengers, DwellFollowsTheDoorRuleAndDepartureIsArrivalPlusDwellPlusHold) {
  for (const std::string doors : {"parallel", "serial"}) {
    TinyRiders t(doors);
    ASSERT_TRUE(t.schedule.riders().enabled());
    SumoCorridor corridor(t.schedule, t.network, t.files, {}, t.run());
    corridor.reset(t.trace);
    Fixed ctl({4.0, 0.0, 0.0});
    drive(corridor, ctl);
    corridor.finish();
    int checked = 0, both = 0;
    for (int i = 0; i < t.schedule.scenario().buses; ++i)
      for (int p = 0; p < t.schedule.visits_per_bus() - 1; ++p) {
        const VisitRecord& r = corridor.record(i, p);
        const double b = 2.0 * r.boardings, a = 1.5 * r.alightings;
        const double dwell = (r.boardings + r.alightings > 0 ? 2.0 : 0.0) + (doors == "serial" ? b + a : std::max(b, a));
        EXPECT_DOUBLE_EQ(r.dwell, dwell) << doors << " bus " << i << " visit " << p;
        EXPECT_EQ(r.demand_noise, 0.0);
        double planned = r.arrival + r.dwell + 4.0;
        if (p % 3 == 0) planned = std::max(planned, t.schedule.departure(i, p));  // terminal rule
        EXPECT_NEAR(r.departure, planned, 1.0) << doors << " bus " << i << " visit " << p;
        both += r.boardings > 0 && r.alightings > 0;
        ++checked;
      }
    EXPECT_EQ(checked, 18);
    EXPECT_GT(both, 0) << "some visits should board and alight at once";
  }
}

// Riders are conserved: per bus, boardings - alightings so far is the load at every visit,
// 0 <= load <= C, riders are left behind only by a full bus, and everyone who boarded has
// alighted by the last visit.
TEST(SumoPassengers, RidersAreConservedPerBus) {
  TinyRiders t;
  SumoCorridor corridor(t.schedule, t.network, t.files, {}, t.run());
  corridor.reset(t.trace);
  Fixed ctl({});
  drive(corridor, ctl);
  corridor.finish();
  long long left = 0;
  for (int i = 0; i < t.schedule.scenario().buses; ++i) {
    int load = 0, boarded = 0, alighted = 0;
    for (int p = 0; p < t.schedule.visits_per_bus(); ++p) {
      const VisitRecord& r = corridor.record(i, p);
      boarded += r.boardings;
      alighted += r.alightings;
      load += r.boardings - r.alightings;
      EXPECT_EQ(r.load, load) << "bus " << i << " visit " << p;
      EXPECT_GE(r.load, 0);
      EXPECT_LE(r.load, 5);
      if (r.left_behind > 0) {
        EXPECT_EQ(r.load, 5) << "left behind by a bus that was not full";
      }
      left += r.left_behind;
    }
    EXPECT_EQ(load, 0) << "bus " << i;
    EXPECT_EQ(boarded, alighted) << "bus " << i;
    EXPECT_GT(boarded, 0) << "bus " << i;
  }
  EXPECT_GT(left, 0) << "the capacity of 5 should bind on this seed";
}

// With SUMO's arrival times, the riders are those of an independent count of the draws
// (rider_count.hpp: RiderModel's gaps summed up to each arrival, minus those already
// boarded, capped by the room aboard; destinations drawn per rider): every visit's queue
// (as the controller saw it), boardings, alightings, load, left behind, first denials and
// waits, and the unserved riders on the station's last departure as SUMO reports it.
TEST(SumoPassengers, RidersAreThoseOfAnIndependentCountAtTheSumoArrivalTimes) {
  TinyRiders t("serial", 5);
  SumoCorridor corridor(t.schedule, t.network, t.files, {}, t.run());
  corridor.reset(t.trace);
  HeadwayHolding headway;
  std::map<size_t, DecisionContext> seen;
  while (const DecisionContext* c = corridor.next()) {
    seen[t.at(c->bus, c->visit)] = *c;
    corridor.act(headway.decide(*c));
  }
  corridor.finish();
  const std::vector<VisitRecord>& rec = corridor.records();
  const debunch::testing::RiderCount want = debunch::testing::count_riders(t.schedule, t.trace.rider_seed, rec);
  ASSERT_EQ(seen.size(), 18u);
  int boarded = 0, denied = 0;
  for (size_t q = 0; q < rec.size(); ++q) {
    const debunch::testing::RiderVisit& v = want.visits[q];
    EXPECT_EQ(rec[q].boardings, v.boardings) << "record " << q;
    EXPECT_EQ(rec[q].alightings, v.alightings) << "record " << q;
    EXPECT_EQ(rec[q].load, v.load) << "record " << q;
    EXPECT_EQ(rec[q].left_behind, v.left_behind) << "record " << q;
    EXPECT_EQ(rec[q].first_denied, v.first_denied) << "record " << q;
    EXPECT_NEAR(rec[q].wait, v.wait, 1e-9 * (1.0 + v.wait)) << "record " << q;
    if (rec[q].has_move) {
      const DecisionContext& c = seen.at(q);
      EXPECT_EQ(c.queue, v.queue) << "record " << q;
      EXPECT_EQ(c.boardings, v.boardings);
      EXPECT_EQ(c.alightings, v.alightings);
      EXPECT_EQ(c.load, v.load);
      EXPECT_DOUBLE_EQ(c.dwell, rec[q].dwell);
    }
    boarded += v.boardings;
    denied += v.first_denied;
  }
  EXPECT_GT(boarded, 30);
  EXPECT_GT(denied, 0);
  // passengers_unserved, per station, on the record of its last departure.
  int unserved = 0;
  for (int j = 0; j < 3; ++j) {
    int got = 0;
    for (int i = 0; i < 3; ++i)
      for (int p = j; p < t.schedule.visits_per_bus(); p += 3) {
        const VisitRecord& r = rec[t.at(i, p)];
        got += r.unserved;
        if (r.unserved > 0) {
          EXPECT_EQ(r.departure, want.last_departure[static_cast<size_t>(j)]);
        }
      }
    EXPECT_EQ(got, want.unserved[static_cast<size_t>(j)]) << "station " << j;
    unserved += got;
  }
  // The measures (model.md §9) from these records.
  const Measures m = measure(t.schedule, rec);
  EXPECT_EQ(m[kMeasureNames.size() + 0], boarded);   // passengers_boarded
  EXPECT_EQ(m[kMeasureNames.size() + 10], unserved);  // passengers_unserved
}

// debunch sumo and evaluate --backend sumo report the passenger measures as the abstract
// world does: the rider columns in visits.csv, model.md §9's measures in summary.json, and
// in evaluation.csv the mean of the runs' own figures.
TEST(SumoCli, PassengerModeReportsTheRiderColumnsAndMeasures) {
  const fs::path root = debunch::testing::process_temp_root();
  const fs::path scenario = root / "tiny-riders.toml";
  write_file_atomic(scenario, tiny_riders_toml("parallel", 5));
  const std::string common = " --scenario " + scenario.string() + " --net " + (root / "net").string() +
                             " --calibration-rounds 2 --calibration-seeds 2";
  const auto one = run_cli("sumo -c headway --seed 2 --out " + (root / "one").string() + common);
  ASSERT_EQ(one.status, 0) << one.output;
  const std::string csv = read_file(root / "one" / "visits.csv");
  EXPECT_EQ(csv.substr(0, csv.find('\n')), std::string(kVisitsHeader) + kVisitsRiderColumns);
  // passengers_boarded = the sum of the boardings column (the 19th).
  long long boarded = 0;
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::string cell;
    std::istringstream row(line);
    while (std::getline(row, cell, ',')) f.push_back(cell);
    ASSERT_EQ(f.size(), 22u) << line;
    boarded += std::stoll(f[18]);
  }
  EXPECT_GT(boarded, 0);
  const auto summary = nlohmann::json::parse(read_file(root / "one" / "summary.json"));
  for (const auto name : kRiderMeasureNames) EXPECT_TRUE(summary.contains(std::string(name))) << name;
  EXPECT_EQ(summary.at("passengers_boarded").get<double>(), static_cast<double>(boarded));
  EXPECT_EQ(summary.at("backend"), "sumo");

  const auto ev = run_cli("evaluate --backend sumo -c none,headway -S 2 --seed 0 --threads 2 --out " +
                          (root / "eval").string() + common);
  ASSERT_EQ(ev.status, 0) << ev.output;
  const std::string table = read_file(root / "eval" / "evaluation.csv");
  for (const std::string controller : {"none", "headway"}) {
    // The mean over seeds 0 and 1 of each run's summary.json.
    for (const std::string measure : {"passengers_boarded", "mean_wait", "passengers_unserved"}) {
      double sum = 0.0;
      for (int seed : {0, 1})
        sum += nlohmann::json::parse(read_file(root / "eval" / "runs" / controller / ("seed-" + std::to_string(seed)) /
                                               "summary.json"))
                   .at(measure)
                   .get<double>();
      const std::string key = controller + "," + measure + ",";
      const size_t at = table.find("\n" + key);
      ASSERT_NE(at, std::string::npos) << key << " missing from evaluation.csv";
      const double mean = std::stod(table.substr(at + 1 + key.size()));
      EXPECT_NEAR(mean, sum / 2, 1e-9 * (1.0 + std::fabs(sum))) << key;
    }
  }
}

// The update rule on synthetic run times T(drive) whose target drive time is known.
TEST(Calibration, UpdateRuleFindsTheDriveTimeOfASyntheticRunTime) {
  const auto iterate = [](const auto& T, double target, double x, int rounds, double lo = 1.0, double hi = 1000.0) {
    std::vector<CalibrationPoint> h;
    for (int k = 0; k < rounds; ++k) {
      h.push_back({x, T(x)});
      x = next_drive_time(h, target, lo, hi);
    }
    return x;
  };
  // Linear, slope 1.3 (the loss grows with the drive time): T = 1.3 x + 12 = 60 at x = 48 / 1.3.
  // The first step (slope 1) misses it; the secant through two points of a line hits it.
  const auto linear = [](double x) { return 1.3 * x + 12.0; };
  EXPECT_NEAR(iterate(linear, 60.0, 60.0, 1), 60.0 - (1.3 * 60.0 + 12.0 - 60.0), 1e-12);
  EXPECT_NEAR(iterate(linear, 60.0, 60.0, 2), 48.0 / 1.3, 1e-9);
  // Concave: T = x + 30 (1 - exp(-x / 40)) + 5 = 250; the root by bisection here.
  const auto concave = [](double x) { return x + 30.0 * (1.0 - std::exp(-x / 40.0)) + 5.0; };
  double a = 1.0, b = 1000.0;
  for (int k = 0; k < 200; ++k) (concave(0.5 * (a + b)) < 250.0 ? a : b) = 0.5 * (a + b);
  EXPECT_NEAR(iterate(concave, 250.0, 200.0, 6), 0.5 * (a + b), 1e-6);
  // A jump across the target (a signal caught or missed: T = 50 or 70 about x = 50):
  // no root, and no T closer to 60 than 10 (T <= 50 or T > 70). The calibration keeps its
  // best round: that error is reached within 3 rounds (x = 50), and every iterate after the
  // first stays within the jump's neighbourhood [40, 60].
  const auto jump = [](double x) { return x + (x > 50.0 ? 20.0 : 0.0); };
  {
    std::vector<CalibrationPoint> h;
    double x = 40.0, best = 1e9;
    for (int k = 0; k < 40; ++k) {
      h.push_back({x, jump(x)});
      if (k < 3) best = std::min(best, std::fabs(jump(x) - 60.0));
      if (k > 0) {
        EXPECT_GE(x, 40.0 - 1e-9) << "round " << k;
        EXPECT_LE(x, 60.0 + 1e-9) << "round " << k;
      }
      x = next_drive_time(h, 60.0, 1.0, 1000.0);
    }
    EXPECT_DOUBLE_EQ(best, 10.0);
  }
  // A point older than kBracketRounds rounds no longer bounds the step (the other segments'
  // speeds moved the curve since): one below the target (x 70) and four flat ones above
  // (T = 125 at x = 80 ... 77: the secant is 0, so slope 1), target 110: the step is
  // 77 - (125 - 110) = 62 (with the old point kept, bisection of [70, 77] would give 73.5).
  ASSERT_EQ(kBracketRounds, 4u);
  const std::vector<CalibrationPoint> stale = {{70.0, 80.0}, {80.0, 125.0}, {79.0, 125.0}, {78.0, 125.0}, {77.0, 125.0}};
  EXPECT_DOUBLE_EQ(next_drive_time(stale, 110.0, 1.0, 1000.0), 62.0);
  // Within the window the bracket holds: drop the oldest flat point and it is [70, 78].
  const std::vector<CalibrationPoint> recent(stale.begin(), stale.begin() + 4);
  EXPECT_DOUBLE_EQ(next_drive_time(recent, 110.0, 1.0, 1000.0), 74.0);
  // Out of reach (T = x + 100 > 60 for every x >= lo): the shortest drive time allowed.
  EXPECT_DOUBLE_EQ(iterate([](double x) { return x + 100.0; }, 60.0, 30.0, 3, 15.0), 15.0);
}

// E[w] of the tiny ring's delays, worked out here from the closed form of a normal
// N(mu, 10^2) truncated to [-5, 30] (model.md §2.3 defaults): mu + s (phi(a) - phi(b)) / (Phi(b) - Phi(a)),
// mu_j = kappa rho_j = 10 min(1, q_j / 100).
double tiny_expected_delay(double q) {
  const double mu = 10.0 * std::min(1.0, q / 100.0), sd = 10.0;
  const double a = (-5.0 - mu) / sd, b = (30.0 - mu) / sd;
  const auto phi = [](double x) { return std::exp(-0.5 * x * x) / std::sqrt(2.0 * M_PI); };
  const auto Phi = [](double x) { return 0.5 * (1.0 + std::erf(x / std::sqrt(2.0))); };
  return mu + sd * (phi(a) - phi(b)) / (Phi(b) - Phi(a));
}

TEST(Calibration, CalibratedMeanRunTimesAreWithinTheToleranceOfTheAbstractMeanRunTime) {
  const Schedule schedule(load_scenario(kTiny));
  const fs::path dir = debunch::testing::process_temp_root() / "calibrated";
  const int seeds = 4;
  // Two calibration runs at a time as child processes.
  const Prepared prep = prepare(schedule, dir, 1.0, 10, seeds, 2);
  const Calibration& cal = prep.calibration;
  ASSERT_TRUE(prep.calibrated);
  ASSERT_EQ(cal.speed.size(), 3u);
  EXPECT_LE(cal.rounds, 10);
  EXPECT_EQ(cal.round_max_error.size(), static_cast<size_t>(cal.rounds));
  const Scenario& s = schedule.scenario();
  // Uncontrolled runs of the same seeds on that network, as a user runs them (debunch sumo),
  // and the mean run time per segment from their visits.csv.
  std::vector<double> sum(3, 0.0);
  std::vector<int> count(3, 0);
  for (int seed = 0; seed < seeds; ++seed) {
    const fs::path out = dir.parent_path() / ("none-" + std::to_string(seed));
    const auto r = run_cli("sumo --scenario " + kTiny + " -c none --seed " + std::to_string(seed) + " --net " +
                           dir.string() + " --out " + out.string());
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_EQ(r.output.find("calibrated"), std::string::npos) << "the stored calibration is reused";
    std::map<std::pair<int, int>, std::pair<double, double>> visit;  // (bus, visit) -> (arrival, departure)
    std::istringstream in(read_file(out / "visits.csv"));
    std::string line;
    std::getline(in, line);  // header: bus,visit,trip,station,scheduled_arrival,arrival,departure,...
    while (std::getline(in, line)) {
      std::vector<std::string> f;
      std::string cell;
      std::istringstream row(line);
      while (std::getline(row, cell, ',')) f.push_back(cell);
      ASSERT_GE(f.size(), 7u) << line;
      visit[{std::stoi(f[0]), std::stoi(f[1])}] = {std::stod(f[5]), f[6].empty() ? -1.0 : std::stod(f[6])};
    }
    for (int i = 0; i < s.buses; ++i)
      for (int p = 0; p + 1 < schedule.visits_per_bus(); ++p) {
        sum[static_cast<size_t>(p % 3)] += visit.at({i, p + 1}).first - visit.at({i, p}).second;
        ++count[static_cast<size_t>(p % 3)];
      }
  }
  for (size_t j = 0; j < 3; ++j) {
    EXPECT_EQ(count[j], seeds * s.buses * s.loops);
    const double mean = sum[j] / count[j];
    // The abstract corridor's mean uncontrolled run time r_j + E[w_j] (Eq. 3, u = 0).
    const double goal = s.stations[j].run_time + tiny_expected_delay(s.stations[j].volume_cost);
    EXPECT_NEAR(cal.target[j], goal, 1e-9);
    EXPECT_GT(goal, s.stations[j].run_time + 4.0);  // about 5.3 s of mean delay: not r_j alone
    EXPECT_LE(std::fabs(mean - goal) / goal, kCalibrationTarget)
        << "segment " << j << ": " << mean << " s, r_j + E[w_j] " << goal;
    // The children's figures are those of the runs here.
    EXPECT_NEAR(cal.run_time[j], mean, 1e-9);
  }
}

TEST(SumoCorridor, OneSimulationPerProcess) {
  Tiny t;
  SumoCorridor a(t.schedule, t.network, t.files, {}, t.run());
  SumoCorridor b(t.schedule, t.network, t.files, {}, t.run(4));
  a.reset(t.trace);
  EXPECT_THROW(b.reset(t.trace), Error);
}

TEST(SumoCli, SameSeedGivesTheSameBytesAndCalibrationIsStored) {
  const fs::path root = debunch::testing::process_temp_root();
  const auto sumo_run = [&](const std::string& out, int seed) {
    const auto r = run_cli("sumo --scenario " + kTiny + " --controller headway --seed " + std::to_string(seed) +
                           " --out " + (root / out).string() + " --calibration-rounds 2 --calibration-seeds 2");
    EXPECT_EQ(r.status, 0) << r.output;
    return std::pair{read_file(root / out / "visits.csv"), read_file(root / out / "summary.json")};
  };
  const auto a = sumo_run("a", 5), b = sumo_run("b", 5), c = sumo_run("c", 6);
  EXPECT_EQ(a.first, b.first);
  EXPECT_EQ(a.second, b.second);
  EXPECT_NE(a.first, c.first);
  EXPECT_EQ(a.first.substr(0, a.first.find('\n')), kVisitsHeader);
  EXPECT_NE(a.second.find("\"mean_cross_street_delay\""), std::string::npos);
  EXPECT_TRUE(fs::exists(root / "a" / "sumo" / "calibration.json"));
}

}  // namespace
}  // namespace debunch::sumo
