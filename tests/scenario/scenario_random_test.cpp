// The scenario generator and format_scenario: every generated line validates
// and runs, its fields stay in the documented ranges, and a scenario written as TOML reads
// back to an equal Scenario.
#include "debunch/scenario/scenario_random.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "support/cli_support.hpp"
#include "debunch/control/controller.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/eval/measures.hpp"
#include "debunch/control/mpc.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace debunch {
namespace {

// Every field but `source` (where it was read from).
void expect_same(const Scenario& a, const Scenario& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.description, b.description);
  EXPECT_EQ(a.buses, b.buses);
  EXPECT_EQ(a.headway, b.headway);
  EXPECT_EQ(a.loops, b.loops);
  EXPECT_EQ(a.terminal, b.terminal);
  ASSERT_EQ(a.stations.size(), b.stations.size());
  for (size_t j = 0; j < a.stations.size(); ++j) {
    const Station &x = a.stations[j], &y = b.stations[j];
    EXPECT_EQ(x.run_time, y.run_time) << j;
    EXPECT_EQ(x.demand_rate, y.demand_rate) << j;
    EXPECT_EQ(x.slack, y.slack) << j;
    EXPECT_EQ(x.volume_cost, y.volume_cost) << j;
    EXPECT_EQ(x.length, y.length) << j;
    EXPECT_EQ(x.speed_min, y.speed_min) << j;
    EXPECT_EQ(x.speed_max, y.speed_max) << j;
    EXPECT_EQ(x.signals, y.signals) << j;
  }
  EXPECT_EQ(a.delay.distribution, b.delay.distribution);
  EXPECT_EQ(a.delay.mean, b.delay.mean);
  EXPECT_EQ(a.delay.std, b.delay.std);
  EXPECT_EQ(a.delay.min, b.delay.min);
  EXPECT_EQ(a.delay.max, b.delay.max);
  EXPECT_EQ(a.delay.volume_shift, b.delay.volume_shift);
  EXPECT_EQ(a.delay.file, b.delay.file);
  EXPECT_EQ(a.delay.samples, b.delay.samples);
  EXPECT_EQ(a.demand.distribution, b.demand.distribution);
  EXPECT_EQ(a.demand.min, b.demand.min);
  EXPECT_EQ(a.demand.max, b.demand.max);
  EXPECT_EQ(a.control.hold_max, b.control.hold_max);
  EXPECT_EQ(a.control.signal_max, b.control.signal_max);
  EXPECT_EQ(a.control.volume_saturation, b.control.volume_saturation);
  EXPECT_EQ(a.reward.schedule, b.reward.schedule);
  EXPECT_EQ(a.reward.headway, b.reward.headway);
  EXPECT_EQ(a.reward.hold, b.reward.hold);
  EXPECT_EQ(a.reward.signal, b.reward.signal);
  EXPECT_EQ(a.reward.cruise, b.reward.cruise);
  ASSERT_EQ(a.passengers.has_value(), b.passengers.has_value());
  if (a.passengers) {
    EXPECT_EQ(a.passengers->arrival_rate, b.passengers->arrival_rate);
    EXPECT_EQ(a.passengers->alight_share, b.passengers->alight_share);
    EXPECT_EQ(a.passengers->board_time, b.passengers->board_time);
    EXPECT_EQ(a.passengers->alight_time, b.passengers->alight_time);
    EXPECT_EQ(a.passengers->dead_time, b.passengers->dead_time);
    EXPECT_EQ(a.passengers->doors, b.passengers->doors);
    EXPECT_EQ(a.passengers->capacity, b.passengers->capacity);
  }
  EXPECT_EQ(a.labels.id, b.labels.id);
  EXPECT_EQ(a.labels.name, b.labels.name);
  EXPECT_EQ(a.labels.lat, b.labels.lat);
  EXPECT_EQ(a.labels.lon, b.labels.lon);
  ASSERT_EQ(a.provenance.size(), b.provenance.size());
  for (size_t i = 0; i < a.provenance.size(); ++i) {
    EXPECT_EQ(a.provenance[i].key, b.provenance[i].key);
    EXPECT_EQ(a.provenance[i].value, b.provenance[i].value);
  }
  EXPECT_EQ(scenario_hash(a), scenario_hash(b));
}

TEST(ScenarioRandom, ManySeedsValidateAndStayInTheDocumentedRanges) {
  std::set<int> loops, signals, stations;
  std::set<TerminalRule> terminals;
  int uneven = 0;
  for (uint64_t seed = 0; seed < 300; ++seed) {
    const Scenario s = random_scenario(seed);
    ASSERT_NO_THROW(validate(s, "random")) << seed;
    // The file it would write validates too (parse_scenario validates).
    const Scenario back = parse_scenario(format_scenario(s), "random.toml");
    const int n = s.station_count();
    EXPECT_GE(n, 8);
    EXPECT_LE(n, 30);
    EXPECT_GE(s.headway, 180.0);
    EXPECT_LE(s.headway, 900.0);
    EXPECT_EQ(std::fmod(s.headway, 10.0), 0.0);
    EXPECT_GE(s.delay.std, 4.0);
    EXPECT_LE(s.delay.std, 20.0);
    EXPECT_GE(s.demand.max, 0.0);
    EXPECT_LE(s.demand.max, 0.05);
    double lo = 1e9, hi = 0;
    for (const Station& st : s.stations) {
      EXPECT_GE(st.volume_cost, 1.0);
      EXPECT_LE(st.volume_cost, 100.0);
      EXPECT_GE(st.signals, 0);
      EXPECT_LE(st.signals, 3);
      EXPECT_GE(st.demand_rate, 0.0);
      EXPECT_LE(st.demand_rate, 0.2);
      signals.insert(st.signals);
      lo = std::min(lo, st.run_time);
      hi = std::max(hi, st.run_time);
    }
    if (hi > 1.2 * lo) ++uneven;
    // model.md §2.2: a line that loops twice or more has the fleet to cover its cycle.
    double cycle = 0;
    for (const Station& st : s.stations) cycle += st.demand_rate * s.headway + st.slack + st.run_time;
    if (s.loops >= 2) {
      EXPECT_GE(s.buses * s.headway, cycle * (1 - 1e-12));
    }
    loops.insert(s.loops);
    terminals.insert(s.terminal);
    stations.insert(n);
  }
  EXPECT_EQ(loops, (std::set<int>{1, 2, 3}));
  EXPECT_EQ(terminals.size(), 2u);
  EXPECT_EQ(signals, (std::set<int>{0, 1, 2, 3}));
  EXPECT_EQ(stations.size(), 23u);  // every count 8 ... 30 drawn over 300 seeds
  EXPECT_GE(uneven, 290);           // run times vary by station (x0.5 ... x1.5)
}

TEST(ScenarioRandom, LinesRunUnderNoControlAndMpc) {
  for (uint64_t seed : {3u, 11u, 29u, 42u}) {
    const Scenario s = random_scenario(seed);
    const Schedule schedule(s);
    const Trace trace = DisturbanceModel(schedule).sample(1);
    NoControl none;
    ModelPredictive mpc;
    for (Controller* c : {static_cast<Controller*>(&none), static_cast<Controller*>(&mpc)}) {
      const auto records = simulate(schedule, trace, *c);
      EXPECT_EQ(records.size(), static_cast<size_t>(s.buses) * static_cast<size_t>(s.visits_per_bus()));
      const Measures m = measure(schedule, records);
      for (double x : m) EXPECT_TRUE(std::isfinite(x)) << seed << " " << c->name();
    }
  }
}

TEST(ScenarioRandom, SameSeedSameScenarioOtherSeedOther) {
  EXPECT_EQ(format_scenario(random_scenario(7)), format_scenario(random_scenario(7)));
  EXPECT_NE(format_scenario(random_scenario(7)), format_scenario(random_scenario(8)));
  EXPECT_NE(scenario_hash(random_scenario(7)), scenario_hash(random_scenario(8)));
}

TEST(ScenarioRandom, OptionsAreHonouredAndChecked) {
  RandomScenarioOptions o;
  o.min_stations = o.max_stations = 12;
  for (uint64_t seed = 0; seed < 40; ++seed) {
    o.buses = 15;
    const Scenario s = random_scenario(seed, o);
    EXPECT_EQ(s.station_count(), 12);
    EXPECT_EQ(s.buses, 15);
    ASSERT_NO_THROW(validate(s, "random"));
  }
  o.buses = 2;  // too few to loop a 12-station line at <= 900 s: one trip each
  for (uint64_t seed = 0; seed < 20; ++seed) EXPECT_EQ(random_scenario(seed, o).loops, 1);
  o.min_stations = 1;
  EXPECT_THROW(random_scenario(1, o), Error);
  o.min_stations = 20;
  o.max_stations = 10;
  EXPECT_THROW(random_scenario(1, o), Error);
}

TEST(FormatScenario, BuiltInScenariosRoundTrip) {
  for (const std::string& name : builtin_scenario_names()) {
    SCOPED_TRACE(name);
    const Scenario s = load_scenario(name);
    expect_same(s, parse_scenario(format_scenario(s), "again.toml"));
  }
}

TEST(FormatScenario, EmpiricalDelaysKeepTheirFile) {
  const std::filesystem::path dir = std::filesystem::path(DEBUNCH_SOURCE_DIR) / "scenarios" / "examples";
  const Scenario s = load_scenario((dir / "empirical.toml").string());
  ASSERT_EQ(s.delay.distribution, DelayDistribution::Empirical);
  expect_same(s, parse_scenario(format_scenario(s), "again.toml", dir));
}

TEST(FormatScenario, GeneratedAndOddValuesRoundTrip) {
  for (uint64_t seed = 0; seed < 50; ++seed) {
    const Scenario s = random_scenario(seed);
    expect_same(s, parse_scenario(format_scenario(s), "again.toml"));
  }
  Scenario s = random_scenario(5);
  s.name = "a \"quoted\" name\\ with\ttab";
  s.delay.volume_shift = 0.1 + 0.2;  // not a short decimal
  s.stations[0].volume_cost = 1.0 / 3.0;
  s.stations[0].slack = 1e-7;
  s.delay.mean = -0.0;  // the sign of zero survives (scenario_hash tells them apart)
  s.labels.name.assign(s.stations.size(), "stop \"x\"");
  s.provenance = {{"feed", "f.zip"}, {"odd key", "v"}};
  expect_same(s, parse_scenario(format_scenario(s), "again.toml"));
}

TEST(ScenarioRandomCli, WritesTheSameBytesTwiceAndRefusesBadRanges) {
  using debunch::testing::run_cli;
  const auto dir = debunch::testing::temp_dir("scenario-random");
  const auto a = dir / "a.toml", b = dir / "b.toml";
  ASSERT_EQ(run_cli("scenario random --seed 9 --stations 10:12 --out " + a.string()).status, 0);
  ASSERT_EQ(run_cli("scenario random --seed 9 --stations 10:12 --out " + b.string()).status, 0);
  EXPECT_EQ(read_file(a), read_file(b));
  const Scenario s = load_scenario(a.string());
  EXPECT_GE(s.station_count(), 10);
  EXPECT_LE(s.station_count(), 12);
  RandomScenarioOptions o;
  o.min_stations = 10;
  o.max_stations = 12;
  expect_same(s, random_scenario(9, o));
  const auto bad = run_cli("scenario random --seed 1 --stations 9:x --out " + (dir / "c.toml").string());
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.output.find("debunch: --stations"), std::string::npos) << bad.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "c.toml"));
  // The file runs.
  EXPECT_EQ(run_cli("simulate --scenario " + a.string() + " -c mpc --out " + (dir / "sim").string()).status, 0);
}

}  // namespace
}  // namespace debunch
