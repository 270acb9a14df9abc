// Scenario files (model.md §5), their validation (model.md §2) and the scenario hash.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "support/cli_support.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace fs = std::filesystem;
using debunch::Error;
using debunch::Scenario;
using debunch::testing::replaced_once;
using testing::HasSubstr;

namespace {

// Three stations, C = (10+10+50) + (20+10+60) + (0+10+70) = 240 s <= M*H = 300 s.
std::string tiny(const std::string& service_extra = "", const std::string& stations_extra = "",
                 const std::string& tail = "") {
  return "[service]\nbuses = 3\nheadway = 100\n" + service_extra +
         "\n[stations]\nrun_time = [50, 60, 70]\ndemand_rate = [0.1, 0.2, 0.0]\n" + stations_extra +
         "\n" + tail;
}

Scenario parse(const std::string& text) { return debunch::parse_scenario(text, "scenario.toml"); }

// The message of the Error that parsing `text` throws ("" if it parses).
std::string error_of(const std::string& text) {
  try {
    parse(text);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::string builtin_text(const std::string& name) {
  return debunch::read_file(fs::path(DEBUNCH_SOURCE_DIR) / "scenarios" / (name + ".toml"));
}

double cycle(const Scenario& s) {
  double c = 0;
  for (const auto& st : s.stations) c += st.demand_rate * s.headway + st.slack + st.run_time;
  return c;
}

double volume_sum(const Scenario& s) {
  double q = 0;
  for (const auto& st : s.stations) q += st.volume_cost;
  return q;
}

}  // namespace

TEST(ScenarioIo, BuiltinNames) {
  EXPECT_EQ(debunch::builtin_scenario_names(),
            (std::vector<std::string>{"beijing-line-16", "beijing-line-16-crowded",
                                      "beijing-line-16-high-volume", "beijing-line-16-passengers",
                                      "beijing-line-16-train", "beijing-line-16-volume",
                                      "usf-bullrunner-d"}));
}

TEST(ScenarioIo, BeijingLine16MatchesTable2) {
  const Scenario s = debunch::load_scenario("beijing-line-16");
  EXPECT_EQ(s.name, "beijing-line-16");
  EXPECT_EQ(s.buses, 19);
  EXPECT_EQ(s.loops, 2);
  EXPECT_EQ(s.headway, 300.0);
  ASSERT_EQ(s.station_count(), 20);
  EXPECT_EQ(s.visits_per_bus(), 41);
  EXPECT_EQ(s.stations[0].run_time, 257.0);
  EXPECT_EQ(s.stations[6].run_time, 260.0);
  EXPECT_EQ(s.stations[13].demand_rate, 0.12);
  EXPECT_EQ(s.stations[19].demand_rate, 0.04);
  EXPECT_EQ(s.stations[3].length, 1036.0);
  EXPECT_EQ(s.terminal, debunch::TerminalRule::Schedule);
  double run = 0, beta = 0;
  for (const auto& st : s.stations) {
    run += st.run_time;
    beta += st.demand_rate;
    EXPECT_EQ(st.slack, 10.0);
    EXPECT_EQ(st.volume_cost, 1.0);
    EXPECT_EQ(st.signals, 1);
  }
  // By hand: sum r = 5009 s, sum beta = 1.5 -> 450 s, slack 20 x 10 = 200 s.
  EXPECT_EQ(run, 5009.0);
  EXPECT_NEAR(beta, 1.5, 1e-12);
  EXPECT_NEAR(cycle(s), 5659.0, 1e-9);
}

TEST(ScenarioIo, OtherBuiltins) {
  const Scenario train = debunch::load_scenario("beijing-line-16-train");
  EXPECT_EQ(train.buses, 6);
  EXPECT_EQ(train.loops, 1);  // M*H = 1800 < C, valid as a one-loop line (model.md §2.2)
  EXPECT_EQ(train.station_count(), 20);

  const Scenario vol = debunch::load_scenario("beijing-line-16-volume");
  EXPECT_EQ(vol.stations[4].volume_cost, 80.0);
  EXPECT_EQ(vol.stations[14].volume_cost, 30.0);
  EXPECT_EQ(volume_sum(vol), 335.0);  // Table 3

  const Scenario high = debunch::load_scenario("beijing-line-16-high-volume");
  EXPECT_EQ(high.stations[12].volume_cost, 100.0);
  EXPECT_EQ(high.stations[13].volume_cost, 30.0);
  EXPECT_EQ(volume_sum(high), 1530.0);  // Table 4
}

TEST(ScenarioIo, BuiltinsHaveDescriptionsAndDistinctHashes) {
  std::vector<std::string> hashes;
  for (const auto& name : debunch::builtin_scenario_names()) {
    const Scenario s = debunch::load_scenario(name);
    EXPECT_EQ(s.name, name);
    EXPECT_FALSE(s.description.empty()) << name;
    hashes.push_back(debunch::scenario_hash(s));
    EXPECT_EQ(hashes.back().size(), 16u);
    EXPECT_EQ(hashes.back().find_first_not_of("0123456789abcdef"), std::string::npos);
  }
  std::sort(hashes.begin(), hashes.end());
  EXPECT_EQ(std::unique(hashes.begin(), hashes.end()), hashes.end());
}

TEST(ScenarioIo, BuiltinWritesOutTheDefaults) {
  // The built-in file with every key spelled out and a file with only the required keys
  // are the same scenario.
  const Scenario full = debunch::load_scenario("beijing-line-16");
  const Scenario minimal = parse(R"(
[service]
buses = 19
headway = 300
[stations]
run_time    = [257, 253, 257, 259, 246, 247, 260, 256, 240, 252,
               246, 240, 256, 250, 242, 251, 242, 250, 248, 257]
demand_rate = [0.08, 0.05, 0.03, 0.09, 0.07, 0.11, 0.06, 0.11, 0.05, 0.10,
               0.05, 0.11, 0.04, 0.12, 0.07, 0.08, 0.05, 0.11, 0.08, 0.04]
)");
  EXPECT_EQ(debunch::scenario_hash(full), debunch::scenario_hash(minimal));
}

TEST(ScenarioIo, LoadByPathAndUnknownName) {
  const fs::path path = fs::path(DEBUNCH_SOURCE_DIR) / "scenarios" / "beijing-line-16.toml";
  const Scenario s = debunch::load_scenario(path.string());
  EXPECT_EQ(debunch::scenario_hash(s), debunch::scenario_hash(debunch::load_scenario("beijing-line-16")));
  try {
    debunch::load_scenario("no-such-line");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("no-such-line"));
    EXPECT_THAT(e.what(), HasSubstr("beijing-line-16-train"));
  }
}

TEST(ScenarioIo, Defaults) {
  const Scenario s = debunch::parse_scenario(tiny(), "lines/tiny.toml");
  EXPECT_EQ(s.name, "tiny");  // the file stem
  EXPECT_EQ(s.description, "");
  EXPECT_EQ(s.loops, 2);      // model.md §5 default
  EXPECT_EQ(s.terminal, debunch::TerminalRule::Schedule);
  ASSERT_EQ(s.station_count(), 3);
  for (const auto& st : s.stations) {
    EXPECT_EQ(st.slack, 10.0);
    EXPECT_EQ(st.volume_cost, 1.0);
    EXPECT_EQ(st.length, 4.0 * st.run_time);
    EXPECT_EQ(st.speed_min, 3.88);
    EXPECT_EQ(st.speed_max, 4.14);
    EXPECT_EQ(st.signals, 1);
  }
  EXPECT_EQ(s.delay.distribution, debunch::DelayDistribution::TruncatedNormal);
  EXPECT_EQ(s.delay.mean, 0.0);
  EXPECT_EQ(s.delay.std, 10.0);
  EXPECT_EQ(s.delay.min, -5.0);
  EXPECT_EQ(s.delay.max, 30.0);
  EXPECT_EQ(s.delay.volume_shift, 10.0);
  EXPECT_EQ(s.demand.distribution, debunch::DemandDistribution::Uniform);
  EXPECT_EQ(s.demand.min, -0.02);
  EXPECT_EQ(s.demand.max, 0.02);
  EXPECT_EQ(s.control.hold_max, 20.0);
  EXPECT_EQ(s.control.signal_max, 20.0);
  EXPECT_EQ(s.control.volume_saturation, 100.0);
  EXPECT_EQ(s.reward.schedule, 0.01);
  EXPECT_EQ(s.reward.cruise, 0.01);
}

TEST(ScenarioIo, ScalarAndArrayStationFields) {
  const Scenario a = parse(tiny("", "slack = 5\nsignals = 2\nspeed_max = 4.2"));
  const Scenario b = parse(tiny("", "slack = [5, 5, 5]\nsignals = [2, 2, 2]\nspeed_max = [4.2, 4.2, 4.2]"));
  for (const Scenario* s : {&a, &b})
    for (const auto& st : s->stations) {
      EXPECT_EQ(st.slack, 5.0);
      EXPECT_EQ(st.signals, 2);
      EXPECT_EQ(st.speed_max, 4.2);
    }
  EXPECT_EQ(debunch::scenario_hash(a), debunch::scenario_hash(b));
  const Scenario c = parse(tiny("", "length = [205, 240, 280]\nsignals = [0, 1, 2]"));
  EXPECT_EQ(c.stations[0].length, 205.0);
  EXPECT_EQ(c.stations[2].signals, 2);
}

TEST(ScenarioIo, VolumeCostFromVcRatios) {
  // Eq. 15-16: q_0 = 1.0/0.5 + 1.2/0.8 = 3.5; station 1 (flat list) 1.2/0.6 = 2; none: 0.
  const Scenario s = parse(tiny("", "volume_vc = [[[0.5, 0.3, 0.2], [0.8, 0.4]], [0.6, 0.6], []]"));
  EXPECT_DOUBLE_EQ(s.stations[0].volume_cost, 3.5);
  EXPECT_DOUBLE_EQ(s.stations[1].volume_cost, 2.0);
  EXPECT_EQ(s.stations[2].volume_cost, 0.0);
  const Scenario t = parse(tiny("", "volume_vc = [[[1, 1]], [[0.25, 0.5, 0.25]], [[1]]]"));
  EXPECT_EQ(t.stations[0].volume_cost, 2.0);
  EXPECT_EQ(t.stations[1].volume_cost, 4.0);
  EXPECT_EQ(t.stations[2].volume_cost, 1.0);

  EXPECT_THAT(error_of(tiny("", "volume_cost = 1\nvolume_vc = [[1], [1], [1]]")),
              HasSubstr("[stations].volume_vc: give either volume_cost or volume_vc"));
  EXPECT_THAT(error_of(tiny("", "volume_vc = [[[0, 0.5]], [1], [1]]")),
              HasSubstr("[stations].volume_vc[0][0][0]: the major-street V/C ratio must be > 0"));
  EXPECT_THAT(error_of(tiny("", "volume_vc = [[1], [1, -0.5], [1]]")),
              HasSubstr("[stations].volume_vc[1][1]: a V/C ratio must be finite and >= 0"));
  EXPECT_THAT(error_of(tiny("", "volume_vc = [[1], [1]]")),
              HasSubstr("[stations].volume_vc: has 2 entries but run_time has 3"));
  EXPECT_THAT(error_of(tiny("", "volume_vc = 2")), HasSubstr("[stations].volume_vc: expected an array"));
}

TEST(ScenarioIo, IntegersAndFloatsAreTheSame) {
  const Scenario i = parse(tiny("loops = 2", "slack = 10\nsignals = 1"));
  const Scenario f = parse(R"(
[stations]
demand_rate = [0.1, 0.2, 0.0]
signals = 1.0
run_time = [50.0, 60.0, 70.0]
slack = 10.0
[service]
loops = 2.0
headway = 100.0
buses = 3.0
)");
  EXPECT_EQ(f.buses, 3);
  EXPECT_EQ(f.loops, 2);
  EXPECT_EQ(f.headway, 100.0);
  EXPECT_EQ(debunch::scenario_hash(i), debunch::scenario_hash(f));  // 1 vs 1.0, reordered keys
}

TEST(ScenarioHash, IgnoresNameAndTracksModelFields) {
  const std::string base = debunch::scenario_hash(parse(tiny()));
  EXPECT_EQ(base, debunch::scenario_hash(parse("name = \"x\"\ndescription = \"y\"\n" + tiny())));
  EXPECT_NE(base, debunch::scenario_hash(parse(replaced_once(tiny(), "[50, 60, 70]", "[50, 60, 71]"))));
  EXPECT_NE(base, debunch::scenario_hash(parse(tiny("terminal = \"layover\""))));
  EXPECT_NE(base, debunch::scenario_hash(parse(tiny("", "", "[reward]\ncruise = 0.02"))));
  EXPECT_NE(base, debunch::scenario_hash(parse(tiny("", "", "[disturbance.delay]\nstd = 9.5"))));
}

TEST(ScenarioErrors, UnknownKeysAndTables) {
  EXPECT_THAT(error_of(tiny("bus = 3")), HasSubstr("scenario.toml: [service].bus: unknown key"));
  EXPECT_THAT(error_of(tiny("", "slak = 3")), HasSubstr("[stations].slak: unknown key"));
  EXPECT_THAT(error_of("foo = 1\n" + tiny()), HasSubstr("scenario.toml: foo: unknown key"));
  EXPECT_THAT(error_of(tiny("", "", "[servce]\nbuses = 1")), HasSubstr("[servce]: unknown table"));
  EXPECT_THAT(error_of(tiny("", "", "[disturbance.dealy]\nmin = 1")),
              HasSubstr("[disturbance.dealy]: unknown table"));
  EXPECT_THAT(error_of(tiny("", "", "[control]\nhold = 1")), HasSubstr("[control].hold: unknown key"));
  EXPECT_THAT(error_of(tiny("", "", "[reward]\nspeed = 1")), HasSubstr("[reward].speed: unknown key"));
}

TEST(ScenarioErrors, MissingRequired) {
  EXPECT_THAT(error_of("[stations]\nrun_time = [1, 2]\ndemand_rate = 0\n"), HasSubstr("[service]: missing"));
  EXPECT_THAT(error_of(replaced_once(tiny(), "headway = 100\n", "")), HasSubstr("[service].headway: missing"));
  EXPECT_THAT(error_of(replaced_once(tiny(), "demand_rate = [0.1, 0.2, 0.0]\n", "")),
              HasSubstr("[stations].demand_rate: missing"));
  EXPECT_THAT(error_of("[service]\nbuses = 3\nheadway = 100\n[stations]\nrun_time = 50\ndemand_rate = 0\n"),
              HasSubstr("[stations]: give at least one field"));
}

TEST(ScenarioErrors, WrongTypes) {
  EXPECT_THAT(error_of(replaced_once(tiny(), "headway = 100", "headway = \"100\"")),
              HasSubstr("[service].headway: expected a number, got string"));
  EXPECT_THAT(error_of(replaced_once(tiny(), "[50, 60, 70]", "[50, \"x\", 70]")),
              HasSubstr("[stations].run_time[1]: expected a number, got string"));
  EXPECT_THAT(error_of(tiny("", "slack = true")), HasSubstr("[stations].slack: expected a number"));
  EXPECT_THAT(error_of(tiny("terminal = 1")), HasSubstr("[service].terminal: expected a string, got integer"));
  EXPECT_THAT(error_of(tiny("terminal = \"depot\"")), HasSubstr("[service].terminal: must be \"schedule\" or"));
  EXPECT_THAT(error_of(tiny("", "", "[disturbance.delay]\ndistribution = \"gauss\"")),
              HasSubstr("[disturbance.delay].distribution: must be \"truncated_normal\""));
  EXPECT_THAT(error_of(tiny("", "", "[disturbance.demand]\ndistribution = \"normal\"")),
              HasSubstr("[disturbance.demand].distribution: must be \"uniform\" or \"none\""));
  EXPECT_THAT(error_of("control = 3\n" + tiny()), HasSubstr("[control]: expected a table, got integer"));
}

TEST(ScenarioErrors, UnequalArrays) {
  EXPECT_THAT(error_of(replaced_once(tiny(), "[0.1, 0.2, 0.0]", "[0.1, 0.2]")),
              HasSubstr("[stations].demand_rate: has 2 entries but run_time has 3"));
  EXPECT_THAT(error_of(tiny("", "slack = [1, 2, 3, 4]")), HasSubstr("[stations].slack: has 4 entries"));
}

TEST(ScenarioErrors, NegativeTimesAndNaN) {
  EXPECT_EQ(error_of(replaced_once(tiny(), "[50, 60, 70]", "[50, -60, 70]")),
            "scenario.toml: [stations].run_time[1]: must be > 0, got -60");
  EXPECT_THAT(error_of(tiny("", "slack = -1")), HasSubstr("[stations].slack[0]: must be >= 0, got -1"));
  EXPECT_THAT(error_of(replaced_once(tiny(), "headway = 100", "headway = -100")),
              HasSubstr("[service].headway: must be > 0, got -100"));
  EXPECT_THAT(error_of(tiny("", "", "[control]\nhold_max = -1")), HasSubstr("[control].hold_max: must be >= 0"));
  EXPECT_THAT(error_of(replaced_once(tiny(), "headway = 100", "headway = nan")),
              HasSubstr("[service].headway: must be a finite number, got nan"));
  EXPECT_THAT(error_of(tiny("", "slack = [1, nan, 2]")), HasSubstr("[stations].slack[1]: must be a finite number"));
  EXPECT_THAT(error_of(tiny("", "", "[disturbance.delay]\nmean = nan")),
              HasSubstr("[disturbance.delay].mean: must be a finite number"));
  EXPECT_THAT(error_of(tiny("", "", "[reward]\nhold = inf")), HasSubstr("[reward].hold: must be a finite number"));
  EXPECT_THAT(error_of(tiny("", "", "[reward]\nhold = -0.1")), HasSubstr("[reward].hold: must be >= 0"));
}

TEST(ScenarioErrors, ContradictoryBounds) {
  EXPECT_THAT(error_of(tiny("", "", "[disturbance.delay]\nmin = 10\nmax = 5")),
              HasSubstr("[disturbance.delay].min: must be < max (5), got 10"));
  EXPECT_THAT(error_of(tiny("", "", "[disturbance.delay]\ndistribution = \"uniform\"\nmin = 10\nmax = 5")),
              HasSubstr("[disturbance.delay].min: must be <= max"));
  EXPECT_THAT(error_of(tiny("", "", "[disturbance.delay]\nstd = 0")),
              HasSubstr("[disturbance.delay].std: must be > 0"));
  EXPECT_THAT(error_of(tiny("", "", "[disturbance.demand]\nmin = 0.1\nmax = 0.0")),
              HasSubstr("[disturbance.demand].min: must be <= max"));
  EXPECT_THAT(error_of(tiny("", "speed_min = 4.2\nspeed_max = 4.1")),
              HasSubstr("[stations].speed_min[0]: must be <= speed_max (4.1), got 4.2"));
  // 500 m in 50 s is 10 m/s, above speed_max.
  EXPECT_THAT(error_of(tiny("", "length = [500, 240, 280]")),
              HasSubstr("[stations].speed_max[0]: must be >= the mean speed length/run_time = 10 m/s"));
  EXPECT_THAT(error_of(tiny("", "length = [200, 100, 280]")),
              HasSubstr("[stations].speed_min[1]: must be <= the mean speed"));
  EXPECT_THAT(error_of(tiny("", "", "[control]\nvolume_saturation = 0")),
              HasSubstr("[control].volume_saturation: must be > 0"));
  // Uniform with min == max and none are fine.
  EXPECT_EQ(error_of(tiny("", "", "[disturbance.delay]\ndistribution = \"uniform\"\nmin = 3\nmax = 3")), "");
  EXPECT_EQ(error_of(tiny("", "", "[disturbance.delay]\ndistribution = \"none\"\nstd = 0")), "");
}

TEST(ScenarioErrors, TooFewBusesForTwoLoops) {
  // Beijing line 16 with the training fleet of 6 buses on two loops: C = 5659 s.
  const std::string text = replaced_once(builtin_text("beijing-line-16-train"), "loops = 1", "loops = 2");
  try {
    debunch::parse_scenario(text, "scenario.toml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(),
                 "scenario.toml: [service].buses: the loop needs at least 19 buses at headway 300 s "
                 "(cycle 5659 s), got 6");
  }
  // Tiny line: C = 240 s, H = 100 s -> 3 buses; one loop runs as a line.
  EXPECT_THAT(error_of(replaced_once(tiny(), "buses = 3", "buses = 2")), HasSubstr("needs at least 3 buses"));
  EXPECT_EQ(error_of(replaced_once(tiny("loops = 1"), "buses = 3", "buses = 2")), "");
  EXPECT_THAT(error_of(replaced_once(tiny(), "buses = 3", "buses = 0")), HasSubstr("[service].buses: must be >= 1"));
  EXPECT_THAT(error_of(tiny("loops = 0")), HasSubstr("[service].loops: must be >= 1"));
}

TEST(ScenarioErrors, MoveOfNegativeLength) {
  // Segment 0: 50 - 1 x 200 - cruise saving + (-5) < 0.
  const std::string e = error_of(tiny("", "", "[control]\nsignal_max = 200"));
  EXPECT_THAT(e, HasSubstr("segment 0"));
  EXPECT_THAT(e, HasSubstr("[control].signal_max"));
  EXPECT_THAT(e, HasSubstr("a move must take > 0 s"));
  // Delay bound alone: 50 - 20 - 1.68 - 29 < 0 on segment 0.
  EXPECT_THAT(error_of(tiny("", "", "[disturbance.delay]\nmin = -29")), HasSubstr("segment 0"));
  EXPECT_EQ(error_of(tiny("", "signals = 0", "[disturbance.delay]\nmin = -29")), "");
}

TEST(ScenarioErrors, VisitLimitAndItsRange) {
  // 3 buses x (1 loop x 3 stations + 1) = 12 visits.
  const std::string text = tiny("loops = 1");
  EXPECT_NO_THROW(debunch::parse_scenario(text, "s.toml", {}, debunch::ScenarioLimits{12}));
  try {
    debunch::parse_scenario(text, "s.toml", {}, debunch::ScenarioLimits{11});
    ADD_FAILURE() << "11 visits accepted";
  } catch (const debunch::Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("s.toml: [service]: buses x (loops x stations + 1) = 12 visits per run; "
                                    "the limit is 11"));
  }
  EXPECT_THROW(debunch::parse_scenario(text, "s.toml", {}, debunch::ScenarioLimits{0}), debunch::Error);
  EXPECT_THROW(debunch::parse_scenario(text, "s.toml", {}, debunch::ScenarioLimits{debunch::kMaxVisitsAllowed + 1}), debunch::Error);
  EXPECT_NO_THROW(debunch::parse_scenario(text, "s.toml", {}, debunch::ScenarioLimits{debunch::kMaxVisitsAllowed}));
}

TEST(ScenarioErrors, CountsMustBeWhole) {
  EXPECT_THAT(error_of(replaced_once(tiny(), "buses = 3", "buses = 2.5")),
              HasSubstr("[service].buses: must be a whole number, got 2.5"));
  EXPECT_THAT(error_of(tiny("loops = 1.5")), HasSubstr("[service].loops: must be a whole number"));
  EXPECT_THAT(error_of(tiny("", "signals = [1, 1.5, 1]")),
              HasSubstr("[stations].signals[1]: must be a whole number, got 1.5"));
  EXPECT_THAT(error_of(replaced_once(tiny(), "buses = 3", "buses = \"3\"")),
              HasSubstr("[service].buses: expected a whole number, got string"));
  EXPECT_EQ(error_of(replaced_once(tiny(), "buses = 3", "buses = 3.0")), "");
}

TEST(ScenarioErrors, TomlSyntaxNamesLineAndColumn) {
  const std::string e = error_of("name = \"x\"\n[service]\nbuses = = 3\n");
  EXPECT_THAT(e, HasSubstr("scenario.toml:3:"));
  EXPECT_THAT(error_of("[service]\nbuses = 3\n[service]\n"), HasSubstr("scenario.toml:3:"));
}

TEST(ScenarioIo, EmpiricalExampleLoads) {
  const fs::path path = fs::path(DEBUNCH_SOURCE_DIR) / "scenarios" / "examples" / "empirical.toml";
  const Scenario s = debunch::load_scenario(path.string());
  EXPECT_EQ(s.delay.distribution, debunch::DelayDistribution::Empirical);
  ASSERT_EQ(s.delay.samples.size(), 4u);
  EXPECT_EQ(s.delay.samples[0].size(), 6u);
  EXPECT_EQ(s.delay.samples[1].size(), 5u);
  EXPECT_EQ(s.delay.samples[2].size(), 6u);
  EXPECT_EQ(s.delay.samples[3].size(), 4u);
  EXPECT_EQ(s.delay.samples[3][0], -5.0);
  EXPECT_EQ(s.stations[1].signals, 2);
}

TEST(ScenarioIo, EmpiricalFileRelativeToScenario) {
  const fs::path dir = fs::temp_directory_path() / ("debunch-scenario-io-" + std::to_string(::getpid()));
  const std::string scenario = tiny("", "", "[disturbance.delay]\ndistribution = \"empirical\"\nfile = \"d.csv\"");
  debunch::write_file_atomic(dir / "line.toml", scenario);
  debunch::write_file_atomic(dir / "d.csv", "segment,delay\n0,1\n1,2\n2,-3\n2,4\n");
  const Scenario s = debunch::load_scenario((dir / "line.toml").string());
  EXPECT_EQ(s.delay.samples, (std::vector<std::vector<double>>{{1}, {2}, {-3, 4}}));

  // The smallest sample bounds the shortest move: 50 - 20 - 1.68 - 40 < 0 on segment 0.
  debunch::write_file_atomic(dir / "d.csv", "segment,delay\n0,-40\n1,2\n2,-3\n");
  EXPECT_THAT([&] {
    try { debunch::load_scenario((dir / "line.toml").string()); } catch (const Error& e) { return std::string(e.what()); }
    return std::string();
  }(), HasSubstr("segment 0"));

  // A segment without data is refused, naming the key and the segment.
  debunch::write_file_atomic(dir / "d.csv", "segment,delay\n0,1\n1,2\n");
  try {
    debunch::load_scenario((dir / "line.toml").string());
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("[disturbance.delay].file"));
    EXPECT_THAT(e.what(), HasSubstr("segment 2 has no delays"));
  }
  fs::remove(dir / "d.csv");
  try {
    debunch::load_scenario((dir / "line.toml").string());
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("d.csv"));
  }
  fs::remove_all(dir);

  EXPECT_THAT(error_of(tiny("", "", "[disturbance.delay]\ndistribution = \"empirical\"")),
              HasSubstr("[disturbance.delay].file: required"));
  EXPECT_THAT(error_of(tiny("", "", "[disturbance.delay]\nfile = \"d.csv\"")),
              HasSubstr("[disturbance.delay].file: only used with distribution = \"empirical\""));
}

// [stations].timepoint (model.md §2.4, §5): an array of N booleans or the scalar false.
TEST(ScenarioIo, TimepointsAreAnArrayOfBooleansOrTheScalarFalse) {
  const Scenario none = parse(tiny());
  const Scenario off = parse(tiny("", "timepoint = false"));
  const Scenario all_false = parse(tiny("", "timepoint = [false, false, false]"));
  const Scenario one = parse(tiny("", "timepoint = [false, true, false]"));
  for (const Scenario* s : {&none, &off, &all_false})
    for (const auto& st : s->stations) EXPECT_FALSE(st.timepoint);
  EXPECT_TRUE(one.stations[1].timepoint);
  EXPECT_FALSE(one.stations[2].timepoint);
  // Without a timepoint nothing changes by a byte: the hash and the written file.
  EXPECT_EQ(debunch::scenario_hash(off), debunch::scenario_hash(none));
  EXPECT_EQ(debunch::scenario_hash(all_false), debunch::scenario_hash(none));
  EXPECT_EQ(debunch::format_scenario(all_false), debunch::format_scenario(none));
  EXPECT_NE(debunch::scenario_hash(one), debunch::scenario_hash(none));
  // A timepoint is written out and read back.
  const std::string text = debunch::format_scenario(one);
  EXPECT_THAT(text, HasSubstr("timepoint = [false, true, false]"));
  EXPECT_TRUE(parse(text).stations[1].timepoint);
}

TEST(ScenarioErrors, TimepointsNameTheKey) {
  EXPECT_THAT(error_of(tiny("", "timepoint = true")),
              HasSubstr("scenario.toml: [stations].timepoint: a scalar true would make the terminal a timepoint"));
  EXPECT_THAT(error_of(tiny("", "timepoint = [true, false, false]")),
              HasSubstr("[stations].timepoint[0]: station 0 is the terminal"));
  EXPECT_THAT(error_of(tiny("", "timepoint = [false, 1, false]")),
              HasSubstr("[stations].timepoint[1]: expected a boolean"));
  EXPECT_THAT(error_of(tiny("", "timepoint = [false, true]")),
              HasSubstr("[stations].timepoint: has 2 entries but run_time has 3"));
  EXPECT_THAT(error_of(tiny("", "timepoint = \"yes\"")),
              HasSubstr("[stations].timepoint: expected false or an array of booleans"));
  // A scenario built in code is validated too.
  Scenario s = parse(tiny());
  s.stations[0].timepoint = true;
  try {
    debunch::validate(s, "in-code");
    ADD_FAILURE() << "a timepoint at station 0 was accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("[stations].timepoint[0]"));
  }
}
