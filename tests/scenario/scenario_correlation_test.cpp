// [disturbance.delay].correlation (model.md §2.3, §5): read, validated with the key named,
// hashed and written only when non-zero, set by `scenario random --correlation`, swept as
// disturbance.delay.correlation, and reported as not applied when a trace is replayed.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <string>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/control/controller.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/eval/sweep.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/scenario/scenario_random.hpp"
#include "support/cli_support.hpp"

namespace debunch {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

const std::string kLine =
    "[service]\nbuses = 4\nheadway = 300\nloops = 1\n"
    "[stations]\nrun_time = [200, 210, 190]\ndemand_rate = 0.05\n";

std::string with_delay_table(const std::string& body) { return kLine + "[disturbance.delay]\n" + body + "\n"; }

TEST(ScenarioCorrelation, ReadHashedAndWrittenOnlyWhenNonZero) {
  const Scenario none = parse_scenario(kLine, "a.toml");
  EXPECT_EQ(none.delay.correlation, 0.0);
  const Scenario zero = parse_scenario(with_delay_table("correlation = 0"), "a.toml");
  const Scenario zero_f = parse_scenario(with_delay_table("correlation = 0.0"), "a.toml");
  EXPECT_EQ(scenario_hash(zero), scenario_hash(none));
  EXPECT_EQ(scenario_hash(zero_f), scenario_hash(none));
  EXPECT_THAT(format_scenario(zero), Not(HasSubstr("correlation")));

  const Scenario c = parse_scenario(with_delay_table("correlation = 0.3"), "d.toml");
  EXPECT_EQ(c.delay.correlation, 0.3);
  EXPECT_NE(scenario_hash(c), scenario_hash(none));
  EXPECT_NE(scenario_hash(c), scenario_hash(parse_scenario(with_delay_table("correlation = 0.31"), "e.toml")));
  const std::string text = format_scenario(c);
  EXPECT_THAT(text, HasSubstr("\ncorrelation = 0.3\n"));
  const Scenario back = parse_scenario(text, "f.toml");
  EXPECT_EQ(back.delay.correlation, 0.3);
  EXPECT_EQ(scenario_hash(back), scenario_hash(c));
  // Without the key the formatted file is the one of the scenario without it.
  EXPECT_EQ(format_scenario(zero), format_scenario(none));
}

TEST(ScenarioCorrelation, OutOfRangeOrWrongTypeNamesTheKey) {
  for (const char* bad : {"1", "1.0", "1.5", "-0.1", "-1e-300", "nan", "inf"}) {
    const std::string e = error_of([&] { parse_scenario(with_delay_table(std::string("correlation = ") + bad), "g.toml"); });
    EXPECT_THAT(e, HasSubstr("g.toml")) << bad;
    EXPECT_THAT(e, HasSubstr("[disturbance.delay].correlation")) << bad;
  }
  EXPECT_THAT(error_of([] { parse_scenario(with_delay_table("correlation = 1.0"), "h.toml"); }),
              HasSubstr("[disturbance.delay].correlation: must be in [0, 1), got 1"));
  EXPECT_THAT(error_of([] { parse_scenario(with_delay_table("correlation = -0.25"), "h.toml"); }),
              HasSubstr("must be in [0, 1), got -0.25"));
  EXPECT_THAT(error_of([] { parse_scenario(with_delay_table("correlation = \"high\""), "i.toml"); }),
              HasSubstr("[disturbance.delay].correlation"));
  // The largest double below 1 is allowed.
  EXPECT_EQ(parse_scenario(with_delay_table("correlation = 0.9999999999999999"), "j.toml").delay.correlation,
            0.9999999999999999);
}

TEST(ScenarioCorrelation, RandomScenarioSetsItWithoutChangingAnyDraw) {
  for (uint64_t seed : {1ULL, 17ULL, 123ULL}) {
    const Scenario plain = random_scenario(seed);
    RandomScenarioOptions o;
    o.correlation = 0.0;
    EXPECT_EQ(format_scenario(random_scenario(seed, o)), format_scenario(plain)) << seed;
    o.correlation = 0.45;
    const Scenario c = random_scenario(seed, o);
    EXPECT_EQ(c.delay.correlation, 0.45);
    // Everything but phi and the description's flag is the plain line.
    Scenario undone = c;
    undone.delay.correlation = 0.0;
    undone.description = plain.description;
    EXPECT_EQ(format_scenario(undone), format_scenario(plain)) << seed;
    EXPECT_THAT(c.description, HasSubstr("--seed " + std::to_string(seed) + " --correlation 0.45 ("));
    EXPECT_EQ(scenario_hash(parse_scenario(format_scenario(c), "k.toml")), scenario_hash(c));
  }
  for (double bad : {-0.5, 1.0, 3.0}) {
    RandomScenarioOptions o;
    o.correlation = bad;
    EXPECT_THAT(error_of([&] { random_scenario(1, o); }), HasSubstr("--correlation must be in [0, 1)")) << bad;
  }
}

TEST(ScenarioCorrelation, CommandLineRandomScenario) {
  // --correlation 0 prints exactly the file of the line without the flag.
  const Scenario plain = random_scenario(9);
  const auto zero = testing::run_cli("scenario random --seed 9 --correlation 0");
  ASSERT_EQ(zero.status, 0) << zero.output;
  EXPECT_EQ(zero.output, "# " + plain.description + "\n" + format_scenario(plain));
  const auto c = testing::run_cli("scenario random --seed 9 --correlation 0.6");
  ASSERT_EQ(c.status, 0) << c.output;
  EXPECT_THAT(c.output, HasSubstr("\ncorrelation = 0.6\n"));
  const auto bad = testing::run_cli("scenario random --seed 9 --correlation 1");
  EXPECT_NE(bad.status, 0);
  EXPECT_THAT(bad.output, HasSubstr("--correlation must be in [0, 1)"));
}

TEST(ScenarioCorrelation, SweepKey) {
  const auto plan = plan_sweep("beijing-line-16-train", {parse_sweep_axis("disturbance.delay.correlation=0:0.5:0.25")});
  ASSERT_EQ(plan.scenarios.size(), 3U);
  EXPECT_EQ(plan.scenarios[0].delay.correlation, 0.0);
  EXPECT_EQ(plan.scenarios[1].delay.correlation, 0.25);
  EXPECT_EQ(plan.scenarios[2].delay.correlation, 0.5);
  EXPECT_EQ(scenario_hash(plan.scenarios[0]), scenario_hash(load_scenario("beijing-line-16-train")));
  EXPECT_THAT(error_of([] { plan_sweep("beijing-line-16-train", {parse_sweep_axis("disturbance.delay.correlation=0.5,1")}); }),
              HasSubstr("sweep point disturbance.delay.correlation=1: builtin:beijing-line-16-train: "
                        "[disturbance.delay].correlation: must be in [0, 1), got 1"));
}

TEST(ScenarioCorrelation, SummarySaysAReplayedTraceIgnoresIt) {
  RunInfo info{"s", "0123456789abcdef", "none", 1, 5};
  const Measures m{};
  EXPECT_THAT(summary_json(info, m), Not(HasSubstr("correlation")));
  info.correlation_not_applied = 0.4;
  const std::string j = summary_json(info, m);
  EXPECT_THAT(j, HasSubstr("\"correlation\": 0.4"));
  EXPECT_THAT(j, HasSubstr("\"correlation_applied\": false"));
}

// The CSV of a trace (model.md §2.7).
std::string trace_csv(const Trace& t) {
  std::string out = "bus,visit,delay,demand_noise\n";
  for (int i = 0; i < t.buses; ++i)
    for (int p = 0; p < t.moves; ++p)
      out += std::to_string(i) + "," + std::to_string(p) + "," + format_double(t.delay[t.index(i, p)]) + "," +
             format_double(t.demand_noise[t.index(i, p)]) + "\n";
  return out;
}

// `debunch simulate --trace` on a scenario with phi > 0: the trace's delays, exactly as on
// the line without phi, and the summary says phi was not applied.
TEST(ScenarioCorrelation, SimulateWithATraceIgnoresPhi) {
  namespace fs = std::filesystem;
  const fs::path dir = testing::temp_dir("corr-trace");
  const std::string base = read_file(fs::path(DEBUNCH_SOURCE_DIR) / "scenarios" / "beijing-line-16-train.toml");
  const std::string corr =
      testing::replaced_once(base, "[disturbance.delay]\n", "[disturbance.delay]\ncorrelation = 0.7\n");
  write_file_atomic(dir / "corr.toml", corr);
  const Scenario plain = parse_scenario(base, "plain.toml");
  const Schedule schedule(plain);
  const Trace trace = DisturbanceModel(schedule).sample(4);  // the independent draws of seed 4
  write_file_atomic(dir / "trace.csv", trace_csv(trace));
  NoControl none;
  const std::string expect = visits_csv(schedule, simulate(schedule, trace, none));

  const auto r = testing::run_cli("simulate --scenario " + (dir / "corr.toml").string() + " --trace " +
                                  (dir / "trace.csv").string() + " --seed 4 --out " + (dir / "b").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("correlation = 0.7 is not applied"));
  EXPECT_EQ(read_file(dir / "b" / "visits.csv"), expect);
  const std::string summary = read_file(dir / "b" / "summary.json");
  EXPECT_THAT(summary, HasSubstr("\"correlation\": 0.7"));
  EXPECT_THAT(summary, HasSubstr("\"correlation_applied\": false"));
  // Drawn from the seed instead, phi applies and the delays change.
  const Scenario c = parse_scenario(corr, "corr.toml");
  const Schedule cs(c);
  EXPECT_NE(visits_csv(cs, simulate(cs, DisturbanceModel(cs).sample(4), none)), expect);
}

}  // namespace
}  // namespace debunch
