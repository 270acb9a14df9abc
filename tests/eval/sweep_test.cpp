// Sweeps (sweep.hpp): the --set grammar, the grid and its validation, a point against a
// plain evaluation of the hand-edited scenario, and resuming an interrupted sweep.
#include "debunch/eval/sweep.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <regex>

#include "debunch/control/controllers.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/model/schedule.hpp"

namespace fs = std::filesystem;
using debunch::Error;
using debunch::parse_sweep_axis;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

fs::path temp_dir(const std::string& name) {
  auto dir = fs::temp_directory_path() / ("debunch-sweep-test-" + std::to_string(::getpid())) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::vector<debunch::NamedController> controllers() {
  return {debunch::make_controller("none", {}), debunch::make_controller("headway", {})};
}

debunch::SweepOptions options(const fs::path& out, int seeds) {
  debunch::SweepOptions o;
  for (int s = 0; s < seeds; ++s) o.seeds.push_back(static_cast<uint64_t>(s));
  o.threads = 2;
  o.out = out;
  return o;
}

}  // namespace

TEST(SweepAxis, ListsAndRanges) {
  auto a = parse_sweep_axis("stations.volume_cost=1,10,100");
  EXPECT_EQ(a.key, "stations.volume_cost");
  EXPECT_THAT(a.values, ElementsAre("1", "10", "100"));
  EXPECT_THAT(parse_sweep_axis("k=0:1:0.25").values, ElementsAre("0", "0.25", "0.5", "0.75", "1"));
  // 0.1 + 2 * 0.1 is 0.30000000000000004 in doubles: rounded, and the stop is inclusive.
  EXPECT_THAT(parse_sweep_axis("k=0.1:0.3:0.1").values, ElementsAre("0.1", "0.2", "0.3"));
  EXPECT_THAT(parse_sweep_axis("k=0:1:0.1").values.size(), 11U);
  EXPECT_THAT(parse_sweep_axis("k=1:10:3").values, ElementsAre("1", "4", "7", "10"));
  EXPECT_THAT(parse_sweep_axis("k=1:9:3").values, ElementsAre("1", "4", "7"));  // 10 > stop
  EXPECT_THAT(parse_sweep_axis("k=10:1:-4").values, ElementsAre("10", "6", "2"));
  EXPECT_THAT(parse_sweep_axis("k=5:5:1").values, ElementsAre("5"));
  EXPECT_THAT(parse_sweep_axis("k=0,2:4:1,layover").values, ElementsAre("0", "2", "3", "4", "layover"));
}

TEST(SweepAxis, GrammarErrorsNameTheArgument) {
  EXPECT_THAT(error_of([] { parse_sweep_axis("stations.signals"); }),
              HasSubstr("--set stations.signals: expected KEY=VALUE"));
  EXPECT_THAT(error_of([] { parse_sweep_axis("stations..signals=1"); }), HasSubstr("must be dotted names"));
  EXPECT_THAT(error_of([] { parse_sweep_axis("=1"); }), HasSubstr("must be dotted names"));
  EXPECT_THAT(error_of([] { parse_sweep_axis("a b=1"); }), HasSubstr("must be dotted names"));
  EXPECT_THAT(error_of([] { parse_sweep_axis("k=1,,2"); }), HasSubstr("--set k=1,,2: empty value"));
  EXPECT_THAT(error_of([] { parse_sweep_axis("k="); }), HasSubstr("empty value"));
  EXPECT_THAT(error_of([] { parse_sweep_axis("k=1:2"); }), HasSubstr("range \"1:2\": a range is start:stop:step"));
  EXPECT_THAT(error_of([] { parse_sweep_axis("k=1:2:0"); }), HasSubstr("step must not be 0"));
  EXPECT_THAT(error_of([] { parse_sweep_axis("k=1:0:1"); }), HasSubstr("step goes away from stop"));
  EXPECT_THAT(error_of([] { parse_sweep_axis("k=a:2:1"); }), HasSubstr("finite numbers"));
  EXPECT_THAT(error_of([] { parse_sweep_axis("k=0:1e9:1"); }), HasSubstr("more than 10000 values"));
}

TEST(SweepPlan, GridOrderAndEditedScenarios) {
  const auto plan = debunch::plan_sweep(
      "beijing-line-16-train",
      {parse_sweep_axis("stations.volume_cost=2,50"), parse_sweep_axis("disturbance.delay.std=5:15:5")});
  ASSERT_EQ(plan.points.size(), 6U);
  // The first axis varies slowest.
  EXPECT_THAT(plan.points[0], ElementsAre("2", "5"));
  EXPECT_THAT(plan.points[2], ElementsAre("2", "15"));
  EXPECT_THAT(plan.points[3], ElementsAre("50", "5"));
  const debunch::Scenario& s = plan.scenarios[4];  // volume_cost 50, std 10
  ASSERT_EQ(s.station_count(), 20);
  for (const auto& st : s.stations) EXPECT_EQ(st.volume_cost, 50.0);  // a scalar: every station
  EXPECT_EQ(s.delay.std, 10.0);
  EXPECT_EQ(plan.scenarios[5].delay.std, 15.0);
  EXPECT_EQ(s.buses, 6);  // untouched keys keep the file's values
  EXPECT_EQ(debunch::point_label(plan, 4), "stations.volume_cost=50, disturbance.delay.std=10");
  // Counts and strings.
  const auto p2 = debunch::plan_sweep("beijing-line-16-train", {parse_sweep_axis("stations.signals=0,3"),
                                                                parse_sweep_axis("service.terminal=layover")});
  EXPECT_EQ(p2.scenarios[1].stations[7].signals, 3);
  EXPECT_EQ(p2.scenarios[1].terminal, debunch::TerminalRule::Layover);
}

TEST(SweepPlan, EveryPointIsValidatedAndABadOneNamesItsKeyAndValue) {
  auto plan = [](std::vector<std::string> sets) {
    std::vector<debunch::SweepAxis> axes;
    for (const auto& s : sets) axes.push_back(parse_sweep_axis(s));
    return debunch::plan_sweep("beijing-line-16-train", axes);
  };
  // The last point is bad: nothing is returned for the good ones either.
  EXPECT_THAT(error_of([&] { plan({"stations.signals=0,1,-1"}); }),
              HasSubstr("sweep point stations.signals=-1: builtin:beijing-line-16-train: [stations].signals"));
  EXPECT_THAT(error_of([&] { plan({"service.headway=300", "disturbance.delay.min=-5,40"}); }),
              HasSubstr("sweep point service.headway=300, disturbance.delay.min=40:"));
  EXPECT_THAT(error_of([&] { plan({"service.buses=2.5"}); }), HasSubstr("sweep point service.buses=2.5"));
  EXPECT_THAT(error_of([&] { plan({"service.bus=3"}); }), HasSubstr("[service].bus: unknown key"));
  EXPECT_THAT(error_of([&] { plan({"stations.run_time.x=3"}); }), HasSubstr("stations.run_time is not a table"));
  EXPECT_THAT(error_of([&] { plan({"service.buses=3", "service.buses=4"}); }), HasSubstr("given twice"));
  EXPECT_THAT(error_of([&] { plan({"service.terminal=depot"}); }), HasSubstr("must be \"schedule\" or \"layover\""));
}

// A point of the sweep is exactly `evaluate` of the scenario edited by hand.
TEST(Sweep, APointEqualsAPlainEvaluationOfTheEditedFile) {
  const fs::path dir = temp_dir("point");
  const auto plan = debunch::plan_sweep("beijing-line-16-train", {parse_sweep_axis("disturbance.delay.std=4,20")});
  const auto result = debunch::run_sweep(plan, controllers(), options(dir, 3));
  // The file edited as text: std = 10.0 -> 20.0.
  std::string text = debunch::read_file(fs::path(DEBUNCH_SOURCE_DIR) / "scenarios" / "beijing-line-16-train.toml");
  text = std::regex_replace(text, std::regex("\nstd = 10.0"), "\nstd = 20.0");
  const debunch::Scenario edited = debunch::parse_scenario(text, "edited.toml");
  ASSERT_EQ(edited.delay.std, 20.0);
  const debunch::Schedule schedule(edited);
  const auto ev = debunch::evaluate(schedule, controllers(), {0, 1, 2}, {}, 1);
  std::string expect;
  std::string csv = debunch::evaluation_csv(ev);
  for (size_t at = csv.find('\n') + 1; at < csv.size(); at = csv.find('\n', at) + 1)
    expect += "20," + csv.substr(at, csv.find('\n', at) - at + 1);
  const std::string sweep = debunch::sweep_csv(result);
  EXPECT_EQ(sweep.substr(0, sweep.find('\n')), "disturbance.delay.std,controller,measure,mean,ci_low,ci_high");
  EXPECT_THAT(sweep, HasSubstr(expect));
  EXPECT_EQ(std::count(sweep.begin(), sweep.end(), '\n'), 1 + 2 * 2 * 14);  // points x controllers x measures
}

TEST(Sweep, ResumeKeepsFinishedPointsAndGivesTheSameFiles) {
  const fs::path dir = temp_dir("resume");
  const auto plan = debunch::plan_sweep("beijing-line-16-train", {parse_sweep_axis("stations.volume_cost=1,30,90"),
                                                                  parse_sweep_axis("stations.signals=0,2")});
  auto o = options(dir, 2);
  const auto full = debunch::run_sweep(plan, controllers(), o);
  const std::string csv = debunch::sweep_csv(full), seeds = debunch::sweep_seeds_csv(full);
  ASSERT_TRUE(fs::exists(dir / "points" / "000005.csv"));
  // A killed sweep: points 1 and 4 never finished.
  fs::remove(dir / "points" / "000001.csv");
  fs::remove(dir / "points" / "000004.csv");
  o.resume = true;
  size_t reports = 0;
  o.progress = [&](const debunch::SweepProgress& p) {
    ++reports;
    EXPECT_EQ(p.resumed, 4U);
    EXPECT_EQ(p.total, 6U);
  };
  const auto resumed = debunch::run_sweep(plan, controllers(), o);
  EXPECT_EQ(resumed.resumed, 4U);
  EXPECT_EQ(reports, 3U);  // the start, then each of the two points computed
  EXPECT_EQ(debunch::sweep_csv(resumed), csv);
  EXPECT_EQ(debunch::sweep_seeds_csv(resumed), seeds);
  EXPECT_TRUE(fs::exists(dir / "points" / "000004.csv"));
  o.progress = {};

  // Finished points are read, not recomputed: a value changed in one shows in the output.
  const fs::path p0 = dir / "points" / "000000.csv";
  std::string text = debunch::read_file(p0);
  const size_t row = text.find("none,0,max_abs_schedule_deviation,");
  ASSERT_NE(row, std::string::npos);
  const size_t value = text.find(',', text.find(',', text.find(',', row) + 1) + 1) + 1;
  text.replace(value, text.find('\n', value) - value, "12345.5");
  debunch::write_file_atomic(p0, text);
  EXPECT_THAT(debunch::sweep_seeds_csv(debunch::run_sweep(plan, controllers(), o)),
              HasSubstr("1,0,none,0,max_abs_schedule_deviation,12345.5\n"));

  // A resume of another sweep (other seeds) is refused, naming the file.
  auto other = options(dir, 3);
  other.resume = true;
  EXPECT_THAT(error_of([&] { debunch::run_sweep(plan, controllers(), other); }),
              HasSubstr("000000.csv:1: this point was computed by another sweep"));
  // Without --resume the old points go and everything is computed afresh.
  o.resume = false;
  EXPECT_EQ(debunch::sweep_seeds_csv(debunch::run_sweep(plan, controllers(), o)), seeds);
}

TEST(Sweep, ResumeWithNothingFinishedStartsAfresh) {
  const fs::path dir = temp_dir("fresh");
  const auto plan = debunch::plan_sweep("beijing-line-16-train", {parse_sweep_axis("service.headway=280,320")});
  auto o = options(dir, 2);
  o.resume = true;
  const auto r = debunch::run_sweep(plan, controllers(), o);
  EXPECT_EQ(r.resumed, 0U);
  o.resume = false;
  EXPECT_EQ(debunch::sweep_csv(r), debunch::sweep_csv(debunch::run_sweep(plan, controllers(), o)));
  // Seeds and points are as evaluate gives them at each headway.
  EXPECT_EQ(r.evaluations[1].measures.size(), 2U);
  EXPECT_EQ(r.evaluations[1].measures[0].size(), 2U);
}
