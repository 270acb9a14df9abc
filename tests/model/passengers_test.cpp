// Passenger mode (model.md §9): parsing, the rider streams, the invariants, dwell by hand, the
// destination law, and the long-run limits (mean wait H/2, mean dwell beta_j H).
#include "debunch/model/passengers.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "debunch/eval/bounds.hpp"
#include "debunch/common/error.hpp"
#include "debunch/control/controller.hpp"
#include "debunch/eval/measures.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "support/rider_count.hpp"

namespace debunch {
namespace {

using ::testing::HasSubstr;

Scenario parse(const std::string& text) { return parse_scenario(text, "test.toml", {}); }

const char* kTiny = R"(
[service]
buses = 3
headway = 100.0
loops = 2
[stations]
run_time = [50.0, 60.0, 70.0]
slack = 5.0
[passengers]
arrival_rate = [0.05, 0.02, 0.01]
alight_share = 0.5
board_time = 2.5
alight_time = 1.5
dead_time = 3.0
doors = "serial"
capacity = 4
)";

size_t at(const Schedule& s, int bus, int visit) {
  return static_cast<size_t>(bus) * static_cast<size_t>(s.visits_per_bus()) + static_cast<size_t>(visit);
}

TEST(Passengers, ParseSetsPlannedDemandAndNoNoise) {
  const Scenario s = parse(kTiny);
  ASSERT_TRUE(s.passengers.has_value());
  // model.md §9: beta_j = lambda_j b = 0.05 x 2.5, 0.02 x 2.5, 0.01 x 2.5.
  EXPECT_DOUBLE_EQ(s.stations[0].demand_rate, 0.125);
  EXPECT_DOUBLE_EQ(s.stations[1].demand_rate, 0.05);
  EXPECT_DOUBLE_EQ(s.stations[2].demand_rate, 0.025);
  EXPECT_EQ(s.demand.distribution, DemandDistribution::None);
  EXPECT_EQ(s.passengers->alight_share, (std::vector<double>{0.5, 0.5, 0.5}));  // scalar: all
  EXPECT_EQ(s.passengers->doors, DoorRule::Serial);
  EXPECT_EQ(s.passengers->capacity, 4);
  EXPECT_EQ(measure_count(s), kMeasureNames.size() + kRiderMeasureNames.size());
  // Defaults of model.md §9.
  const Scenario d = parse(R"(
[service]
buses = 2
headway = 100.0
loops = 1
[stations]
run_time = [50.0, 60.0, 70.0]
[passengers]
arrival_rate = 0.01
alight_share = [1.0, 0.2, 0.3]
)");
  EXPECT_EQ(d.passengers->board_time, 2.0);
  EXPECT_EQ(d.passengers->alight_time, 1.0);
  EXPECT_EQ(d.passengers->dead_time, 0.0);
  EXPECT_EQ(d.passengers->doors, DoorRule::Parallel);
  EXPECT_EQ(d.passengers->capacity, 0);
  EXPECT_NE(scenario_hash(s), scenario_hash(d));
}

TEST(Passengers, BuiltinScenarios) {
  const Scenario paper = load_scenario("beijing-line-16");
  const Scenario px = load_scenario("beijing-line-16-passengers");
  const Scenario crowded = load_scenario("beijing-line-16-crowded");
  ASSERT_TRUE(px.passengers && crowded.passengers);
  EXPECT_FALSE(paper.passengers.has_value());
  EXPECT_EQ(px.passengers->capacity, 0);
  EXPECT_GT(crowded.passengers->capacity, 0);
  // lambda_j = beta_j / 2 and b = 2 s: the planned beta_j is Table 2's, so the timetable
  // is the paper's (Eq. 1), to the bit.
  const Schedule a(paper), b(px);
  for (int j = 0; j < 20; ++j) EXPECT_EQ(px.stations[j].demand_rate, paper.stations[j].demand_rate) << j;
  for (int p = 0; p < a.visits_per_bus(); ++p) EXPECT_EQ(a.arrival(7, p), b.arrival(7, p));
}

TEST(Passengers, DwellByHandForBothDoorRules) {
  // b = 2.5 s, b_a = 1.5 s, dead time 3 s.
  Scenario s = parse(kTiny);
  const RiderModel serial(s, {0.0, 55.0, 120.0});
  // Serial: 3 + 2.5 B + 1.5 A. B = 4, A = 2: 3 + 10 + 3 = 16. B = 0, A = 3: 3 + 4.5.
  EXPECT_DOUBLE_EQ(serial.dwell(4, 2), 16.0);
  EXPECT_DOUBLE_EQ(serial.dwell(0, 3), 7.5);
  EXPECT_DOUBLE_EQ(serial.dwell(0, 0), 0.0);  // nobody: no dead time either
  s.passengers->doors = DoorRule::Parallel;
  const RiderModel parallel(s, {0.0, 55.0, 120.0});
  // Parallel: 3 + max(2.5 B, 1.5 A). B = 4, A = 2: 3 + 10. B = 1, A = 5: 3 + 7.5.
  EXPECT_DOUBLE_EQ(parallel.dwell(4, 2), 13.0);
  EXPECT_DOUBLE_EQ(parallel.dwell(1, 5), 10.5);
  EXPECT_DOUBLE_EQ(parallel.dwell(0, 0), 0.0);
  // tau_start,j = t_j^0 - H.
  EXPECT_DOUBLE_EQ(parallel.start(1), -45.0);
  EXPECT_EQ(parallel.capacity(), 4);
}

// Every record's dwell follows the door rule from its own B and A, worked independently.
TEST(Passengers, SimulatedDwellFollowsTheDoorRule) {
  for (const char* doors : {"serial", "parallel"}) {
    std::string text = kTiny;
    text.replace(text.find("\"serial\""), 8, std::string("\"") + doors + "\"");
    const Schedule sch(parse(text));
    const Trace tr = DisturbanceModel(sch).sample(3);
    NoControl none;
    const std::vector<VisitRecord> rec = simulate(sch, tr, none);
    int busy = 0;
    for (const VisitRecord& r : rec) {
      if (!r.has_move) continue;
      const double b = 2.5 * r.boardings, a = 1.5 * r.alightings;
      const double expect = (r.boardings + r.alightings > 0 ? 3.0 : 0.0) +
                            (std::string(doors) == "serial" ? b + a : std::max(b, a));
      EXPECT_DOUBLE_EQ(r.dwell, expect) << doors;
      EXPECT_EQ(r.demand_noise, 0.0);  // model.md §9: not drawn
      busy += r.boardings > 0 && r.alightings > 0;
    }
    EXPECT_GT(busy, 0) << "the run should exercise both boarding and alighting at once";
  }
}

// model.md §9 invariants on the crowded Beijing line under several controllers.
TEST(Passengers, InvariantsLoadCapacityEveryoneAlights) {
  const Schedule sch(load_scenario("beijing-line-16-crowded"));
  const int C = sch.scenario().passengers->capacity;
  const Trace tr = DisturbanceModel(sch).sample(11);
  NoControl none;
  ScheduleHolding hold;
  HeadwayHolding headway;
  for (Controller* c : std::vector<Controller*>{&none, &hold, &headway}) {
    const std::vector<VisitRecord> rec = simulate(sch, tr, *c);
    long long boarded = 0, alighted = 0, left = 0;
    for (int i = 0; i < sch.scenario().buses; ++i) {
      int load = 0;
      for (int p = 0; p < sch.visits_per_bus(); ++p) {
        const VisitRecord& r = rec[at(sch, i, p)];
        load += r.boardings - r.alightings;
        ASSERT_EQ(r.load, load) << c->name() << " bus " << i << " visit " << p;
        ASSERT_GE(r.load, 0);
        ASSERT_LE(r.load, C);
        ASSERT_GE(r.left_behind, 0);
        if (r.left_behind > 0) {
          EXPECT_EQ(r.load, C) << "riders left behind only by a full bus";
        }
        boarded += r.boardings;
        alighted += r.alightings;
        left += r.left_behind;
      }
      // The last visit: everyone aboard alights, nobody boards (model.md §9 details fixed).
      const VisitRecord& last = rec[at(sch, i, sch.visits_per_bus() - 1)];
      EXPECT_EQ(last.load, 0);
      EXPECT_EQ(last.boardings, 0);
      EXPECT_EQ(last.left_behind, 0);
    }
    EXPECT_EQ(boarded, alighted) << c->name();  // everyone who boards alights exactly once
    // sum lambda_j = 0.75 riders/s over about 11,400 s of service: about 8,550 riders.
    EXPECT_NEAR(boarded, 8550, 500) << c->name();
    if (c == &none) {
      EXPECT_GT(left, 0) << "the crowded line must leave riders behind under none";
    }
    const Measures m = measure(sch, rec);
    EXPECT_EQ(m[kMeasureNames.size() + 0], static_cast<double>(boarded));
    // The waits rebuilt from the streams (first come first served) match the simulator's.
    const std::vector<double> waits = rider_waits(sch, 11, rec);
    ASSERT_EQ(waits.size(), static_cast<size_t>(boarded));
    double sum = 0;
    for (double w : waits) {
      ASSERT_GE(w, 0.0);
      sum += w;
    }
    EXPECT_NEAR(sum / boarded, m[kMeasureNames.size() + 1], 1e-6);
    EXPECT_EQ(m[kMeasureNames.size() + 8], static_cast<double>(left));  // denied_boardings
    EXPECT_LE(m[kMeasureNames.size() + 5], C);                           // max_load
  }
}

// The riders are a pure function of (seed, station, k): the cumulative boardings at a
// station under unlimited capacity count the stream regenerated here from gap(), for two
// controllers that reach the station at different times.
TEST(Passengers, SameRidersForEveryController) {
  const Schedule sch(load_scenario("beijing-line-16-passengers"));
  const RiderModel& rm = sch.riders();
  const uint64_t seed = 5;
  const Trace tr = DisturbanceModel(sch).sample(seed);
  NoControl none;
  HeadwayHolding headway;
  const int j = 13;  // the busiest stop
  std::vector<double> tau;  // regenerated stream of station j
  double t = rm.start(j);
  for (uint32_t k = 0; k < 20000 && t < 1e5; ++k) tau.push_back(t += rm.gap(seed, j, k));
  std::vector<double> none_arrivals;
  for (Controller* c : std::vector<Controller*>{&none, &headway}) {
    const std::vector<VisitRecord> rec = simulate(sch, tr, *c);
    // Visits at station j in time order with the boardings there.
    std::vector<std::pair<double, int>> visits;
    for (int i = 0; i < sch.scenario().buses; ++i)
      for (int p = j; p < sch.visits_per_bus() - 1; p += sch.stations())
        visits.emplace_back(rec[at(sch, i, p)].arrival, rec[at(sch, i, p)].boardings);
    std::sort(visits.begin(), visits.end());
    long long cum = 0;
    for (const auto& [a, b] : visits) {
      cum += b;
      const auto arrived = std::upper_bound(tau.begin(), tau.end(), a) - tau.begin();
      ASSERT_EQ(cum, arrived) << c->name() << " at t = " << a;
    }
    if (c == &none) {
      for (const auto& v : visits) none_arrivals.push_back(v.first);
    } else {
      int differ = 0;
      for (size_t q = 0; q < visits.size(); ++q) differ += visits[q].first != none_arrivals[q];
      EXPECT_GT(differ, 10) << "the controllers should reach the stop at different times";
    }
  }
  // Pure functions: the same counter gives the same draw.
  EXPECT_EQ(rm.gap(seed, 3, 17), rm.gap(seed, 3, 17));
  EXPECT_NE(rm.gap(seed, 3, 17), rm.gap(seed + 1, 3, 17));
}

// P(m) = a_{j+m} prod_{0<l<m} (1 - a_{j+l}), the rest on the last allowed m; by hand on a
// four-station loop with a = 0.5: from station 1, m = 1, 2, 3 with 1/2, 1/4, 1/4; from
// the last station, only m = 1 (the terminal).
TEST(Passengers, DestinationLawByHand) {
  const Scenario s = parse(R"(
[service]
buses = 2
headway = 100.0
loops = 1
[stations]
run_time = [50.0, 60.0, 70.0, 40.0]
[passengers]
arrival_rate = 0.01
alight_share = [1.0, 0.5, 0.5, 0.5]
)");
  const Schedule sch(s);
  const RiderModel& rm = sch.riders();
  EXPECT_EQ(rm.destination_pmf(1), (std::vector<double>{0, 0.5, 0.25, 0.25}));  // to 2, 3, 0
  EXPECT_EQ(rm.destination_pmf(0), (std::vector<double>{0, 0.5, 0.25, 0.25}));  // to 1, 2, 3
  EXPECT_EQ(rm.destination_pmf(2), (std::vector<double>{0, 0.5, 0.5, 0}));      // to 3, 0
  EXPECT_EQ(rm.destination_pmf(3), (std::vector<double>{0, 1, 0, 0}));
  for (uint32_t k = 0; k < 1000; ++k) EXPECT_EQ(rm.destination(9, 3, k), 0);  // to the terminal
  for (uint32_t k = 0; k < 1000; ++k) EXPECT_NE(rm.destination(9, 0, k), 0);  // never through it
}

// Destinations against P(m) by a chi-square test: 200,000 draws per station on Beijing
// line 16's shares. With df <= 18 the 0.9999 quantile of chi-square is at most 49.4 (18
// degrees of freedom); the draws are seeded, so the test cannot flake, and a sampler off
// by 1% of mass in one bin adds about 200000 x 0.01^2 / p >= 20 to the statistic per bin.
TEST(Passengers, DestinationsFollowTheLaw) {
  const Schedule sch(load_scenario("beijing-line-16-passengers"));
  const RiderModel& rm = sch.riders();
  const std::vector<double>& a = sch.scenario().passengers->alight_share;
  const int n = sch.stations();
  for (int j : {0, 1, 7, 13, 18}) {
    // P(m) computed here from the shares.
    const int last = j == 0 ? n - 1 : n - j;
    std::vector<double> p(static_cast<size_t>(last) + 1, 0.0);
    double survive = 1.0;
    for (int m = 1; m < last; ++m) {
      p[m] = survive * a[static_cast<size_t>(j + m)];
      survive *= 1.0 - a[static_cast<size_t>(j + m)];
    }
    p[last] = survive;
    const int draws = 200000;
    std::vector<double> count(p.size(), 0.0);
    for (uint32_t k = 0; k < draws; ++k) {
      const int d = rm.destination(42, j, k);
      const int m = (d - j + n) % n;
      ASSERT_GE(m, 1);
      ASSERT_LE(m, last);
      count[static_cast<size_t>(m)] += 1;
    }
    double chi2 = 0.0;
    int bins = 0;
    for (int m = 1; m <= last; ++m) {
      const double e = draws * p[m];
      if (e < 5) continue;  // too rare to test on its own
      chi2 += (count[m] - e) * (count[m] - e) / e;
      ++bins;
    }
    EXPECT_LT(chi2, 49.4) << "station " << j << ", " << bins << " bins";
  }
}

// The gap sampler: mean 1/lambda and the exponential's variance over 100,000 draws
// (standard error of the mean 0.3%, test at 1.5%).
TEST(Passengers, GapsAreExponential) {
  const Schedule sch(load_scenario("beijing-line-16-passengers"));
  const RiderModel& rm = sch.riders();
  const int j = 5;  // lambda = 0.055
  double sum = 0, sum2 = 0;
  const int draws = 100000;
  for (uint32_t k = 0; k < draws; ++k) {
    const double x = rm.gap(7, j, k);
    sum += x;
    sum2 += x * x;
  }
  const double mean = sum / draws, var = sum2 / draws - mean * mean;
  // The documented counter layout: (seed, Stream::Riders, station, k, 0) for the gap.
  for (uint32_t k : {0u, 1u, 12345u})
    EXPECT_DOUBLE_EQ(rm.gap(7, j, k), -std::log(to_unit_open(counter_bits(7, Stream::Riders, j, k, 0))) / 0.055);
  EXPECT_NEAR(mean * 0.055, 1.0, 0.015);
  EXPECT_NEAR(var * 0.055 * 0.055, 1.0, 0.05);
}

// model.md §9's limit: no delays, schedule holding with room enough that every headway stays H,
// dead_time = 0 and alight_time = 0 (dwell b B): mean wait -> H/2, mean dwell at j ->
// beta_j H. 23 buses x 10 loops: about 43,000 boardings (wait: std H / sqrt(12) = 87 s,
// standard error 0.4 s; tolerance 3 s) and 230 visits per station (dwell std 2 sqrt(12)
// = 7 s at beta = 0.08, standard error 0.5 s; tolerance 2.5 s).
TEST(Passengers, LongRunLimits) {
  Scenario s = load_scenario("beijing-line-16-passengers");
  s.buses = 23;
  s.loops = 10;
  s.delay.distribution = DelayDistribution::None;
  s.control.hold_max = 300;
  for (Station& st : s.stations) st.slack = 60;
  s.passengers->alight_time = 0;
  s.passengers->dead_time = 0;
  validate(s, "test", ScenarioLimits{});
  const Schedule sch(s);
  const Trace tr = DisturbanceModel(sch).sample(2);
  ScheduleHolding hold;
  const std::vector<VisitRecord> rec = simulate(sch, tr, hold);
  const Measures m = measure(sch, rec);
  EXPECT_LT(m[1], 1e-6) << "the premise: every headway is H";
  const double H = s.headway;
  EXPECT_GT(m[kMeasureNames.size()], 40000);
  EXPECT_NEAR(m[kMeasureNames.size() + 1], H / 2, 3.0);   // mean_wait
  EXPECT_NEAR(m[kMeasureNames.size() + 2], 0.0, 3.0);     // excess_wait_pax
  const int n = sch.stations();
  for (int j = 0; j < n; ++j) {
    double sum = 0;
    int count = 0;
    for (int i = 0; i < s.buses; ++i)
      for (int p = j; p < sch.visits_per_bus() - 1; p += n) {
        sum += rec[at(sch, i, p)].dwell;
        ++count;
      }
    EXPECT_NEAR(sum / count, s.stations[j].demand_rate * H, 2.5) << "station " << j;
  }
}

// Capacity and denial by hand on the first visit: bus 0's dispatch meets every rider of
// the terminal with tau <= 0 (the stream starts at -H); with capacity 4 it boards 4.
TEST(Passengers, FirstVisitQueueAndLeftBehind) {
  const Schedule sch(parse(kTiny));
  const RiderModel& rm = sch.riders();
  // The first seed whose first queue exceeds the capacity (about half do: mean lambda H = 5).
  uint64_t seed = 0;
  int queue = 0;
  for (; queue <= 4; ++seed) {
    queue = 0;
    for (double t = rm.start(0) + rm.gap(seed, 0, 0); t <= 0; t += rm.gap(seed, 0, static_cast<uint32_t>(queue)))
      ++queue;
    if (queue > 4) break;
  }
  const Trace tr = DisturbanceModel(sch).sample(seed);
  NoControl none;
  Simulation sim(sch);
  sim.reset(tr);
  const DecisionContext* c = sim.next();
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->bus, 0);
  EXPECT_EQ(c->visit, 0);
  EXPECT_EQ(c->queue, queue);
  EXPECT_EQ(c->boardings, 4);
  EXPECT_EQ(c->alightings, 0);
  EXPECT_EQ(c->load, 4);
  EXPECT_EQ(sim.record(0, 0).left_behind, queue - 4);
  EXPECT_EQ(sim.record(0, 0).first_denied, queue - 4);
  EXPECT_DOUBLE_EQ(c->dwell, 3.0 + 2.5 * 4);  // serial, A = 0
}

// Without [passengers] the visits.csv header and the summary keys are model.md §6/7's alone;
// with it, the four columns and eleven measures follow.
TEST(Passengers, OutputsOnlyInPassengerMode) {
  for (const char* name : {"beijing-line-16", "beijing-line-16-passengers"}) {
    const Schedule sch(load_scenario(name));
    const Trace tr = DisturbanceModel(sch).sample(1);
    NoControl none;
    const std::vector<VisitRecord> rec = simulate(sch, tr, none);
    const std::string csv = visits_csv(sch, rec);
    const std::string header = csv.substr(0, csv.find('\n'));
    const bool px = sch.scenario().passengers.has_value();
    EXPECT_EQ(header, std::string(kVisitsHeader) + (px ? ",boardings,alightings,load,left_behind" : ""));
    RunInfo info{name, scenario_hash(sch.scenario()), "none", 1, 5};
    info.passengers = px;
    const std::string json = summary_json(info, measure(sch, rec));
    EXPECT_EQ(json.find("mean_wait") != std::string::npos, px) << name;
    EXPECT_EQ(json.find("passengers_unserved") != std::string::npos, px) << name;
    // The last row of bus 0 in passenger mode: boardings 0, alightings = riders aboard,
    // load 0, left_behind 0 (numbers, never empty).
    if (px) {
      const size_t row = csv.find("\n0,40,2,0,");
      ASSERT_NE(row, std::string::npos);
      const std::string line = csv.substr(row + 1, csv.find('\n', row + 1) - row - 1);
      const int aboard = rec[at(sch, 0, 39)].load;
      EXPECT_THAT(line, ::testing::EndsWith(",,,,,,,,0," + std::to_string(aboard) + ",0,0"));
    }
  }
}

// The rider state of Simulation (RiderQueues) against an independent count of the draws
// (rider_count.hpp: the streams replayed from RiderModel at the recorded arrival times),
// visit by visit: the queue each controller saw, boardings, alightings, load, left behind,
// first denials, waits and the unserved riders. On the crowded line (capacity 70 binds
// under none) and on the tiny loop of this file (capacity 4, serial doors).
TEST(Passengers, SimulationServesTheRidersOfAnIndependentCount) {
  struct Case {
    Scenario scenario;
    uint64_t seed;
  };
  for (Case k : {Case{load_scenario("beijing-line-16-crowded"), 11}, Case{parse(kTiny), 4}}) {
    const Schedule sch(k.scenario);
    const Trace tr = DisturbanceModel(sch).sample(k.seed);
    NoControl none;
    HeadwayHolding headway;
    for (Controller* ctl : std::vector<Controller*>{&none, &headway}) {
      Simulation sim(sch);
      sim.reset(tr);
      std::vector<int> queue(static_cast<size_t>(sch.scenario().buses * sch.visits_per_bus()), -1);
      while (const DecisionContext* c = sim.next()) {
        const VisitRecord& r = sim.record(c->bus, c->visit);
        queue[at(sch, c->bus, c->visit)] = c->queue;
        EXPECT_EQ(c->boardings, r.boardings);
        EXPECT_EQ(c->alightings, r.alightings);
        EXPECT_EQ(c->load, r.load);
        sim.act(ctl->decide(*c));
      }
      const std::vector<VisitRecord>& rec = sim.records();
      const testing::RiderCount want = testing::count_riders(sch, k.seed, rec);
      long long left = 0, boarded = 0;
      for (size_t q = 0; q < rec.size(); ++q) {
        const testing::RiderVisit& v = want.visits[q];
        const std::string where = sch.scenario().name + " " + ctl->name() + " record " + std::to_string(q);
        ASSERT_EQ(rec[q].boardings, v.boardings) << where;
        ASSERT_EQ(rec[q].alightings, v.alightings) << where;
        ASSERT_EQ(rec[q].load, v.load) << where;
        ASSERT_EQ(rec[q].left_behind, v.left_behind) << where;
        ASSERT_EQ(rec[q].first_denied, v.first_denied) << where;
        ASSERT_NEAR(rec[q].wait, v.wait, 1e-6 * (1.0 + v.wait)) << where;
        if (rec[q].has_move) {
          ASSERT_EQ(queue[q], v.queue) << where;
        }
        left += v.left_behind;
        boarded += v.boardings;
      }
      EXPECT_GT(boarded, 0);
      if (ctl == &none) {
        EXPECT_GT(left, 0) << "the capacity should bind under none";
      }
      for (int j = 0; j < sch.stations(); ++j) {
        int got = 0;
        for (int i = 0; i < sch.scenario().buses; ++i)
          for (int p = j; p < sch.visits_per_bus(); p += sch.stations()) {
            const VisitRecord& r = rec[at(sch, i, p)];
            got += r.unserved;
            if (r.unserved > 0) {
          EXPECT_EQ(r.departure, want.last_departure[static_cast<size_t>(j)]);
        }
          }
        EXPECT_EQ(got, want.unserved[static_cast<size_t>(j)]) << "station " << j;
      }
    }
  }
}

TEST(Passengers, BoundIsRefused) {
  const Schedule sch(load_scenario("beijing-line-16-passengers"));
  const Trace tr = DisturbanceModel(sch).sample(1);
  try {
    (void)clairvoyant_cost(sch, tr);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("passenger mode"));
  }
}

}  // namespace
}  // namespace debunch
