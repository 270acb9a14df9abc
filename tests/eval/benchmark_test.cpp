// The benchmark of controllers (benchmark.hpp, `debunch benchmark`): its cells against
// second methods (single simulations averaged by hand, `debunch evaluate`, the bound's own
// cost), its files, and its refusals.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <set>
#include <sstream>

#include "support/cli_support.hpp"
#include "debunch/eval/benchmark.hpp"
#include "debunch/eval/bounds.hpp"
#include "debunch/control/controllers.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/learn/trainer.hpp"

namespace fs = std::filesystem;
using namespace debunch;
using debunch::testing::run_cli;
using ::testing::HasSubstr;

namespace {

BenchmarkLine builtin_line(const std::string& name) {
  BenchmarkLine l;
  l.scenario = load_scenario(name);
  l.name = l.scenario.name;
  l.origin = "built-in";
  return l;
}

const BenchmarkCell& cell(const BenchmarkResult& r, const std::string& line, const std::string& controller) {
  for (const BenchmarkCell& c : r.cells)
    if (c.line == line && c.controller == controller) return c;
  throw std::runtime_error("no cell " + line + " / " + controller);
}

// The CSV's field `column` of the row whose first three fields are line,origin,controller.
std::string csv_field(const std::string& csv, const std::string& prefix, size_t column) {
  std::istringstream in(csv);
  std::string row;
  while (std::getline(in, row)) {
    if (row.rfind(prefix, 0) != 0) continue;
    std::vector<std::string> f;
    std::string item;
    std::istringstream fields(row);
    while (std::getline(fields, item, ',')) f.push_back(item);
    return column < f.size() ? f[column] : std::string();
  }
  return "(no row " + prefix + ")";
}

}  // namespace

// Every cell is the mean over seeds of single runs, each controller on the seed's own
// draws; the bound's cell is the replayed clairvoyant cost of those seeds.
TEST(Benchmark, CellsAreMeansOfSingleRunsAndTheBoundsOwnCost) {
  const std::vector<BenchmarkLine> lines{builtin_line("beijing-line-16-train")};
  const ControllerOptions copts;
  const std::vector<NamedController> controllers{make_controller("none", copts), make_controller("mpc", copts)};
  BenchmarkOptions o;
  o.seeds = {4, 5, 6};
  o.bound_seeds = 2;
  o.threads = 2;
  const BenchmarkResult r = run_benchmark(lines, controllers, o);
  ASSERT_EQ(r.cells.size(), 3U);
  EXPECT_EQ(r.controllers, (std::vector<std::string>{"none", "mpc", "clairvoyant"}));

  const Schedule schedule(lines[0].scenario);
  const DisturbanceModel draws(schedule);
  double cost[2] = {0, 0}, rms_e[2] = {0, 0}, bound = 0, mpc_first_two = 0;
  for (uint64_t seed : o.seeds) {
    const Trace trace = draws.sample(seed);
    for (int c = 0; c < 2; ++c) {
      auto ctl = controllers[static_cast<size_t>(c)].make();
      const Measures m = measure(schedule, simulate(schedule, trace, *ctl));
      cost[c] += m[measure_index("total_cost")] / 3.0;
      rms_e[c] += m[measure_index("rms_schedule_deviation")] / 3.0;
      if (c == 1 && seed < 6) mpc_first_two += m[measure_index("total_cost")] / 2.0;
    }
    if (seed < 6) bound += clairvoyant_cost(schedule, trace) / 2.0;
  }
  const BenchmarkCell& none = cell(r, "beijing-line-16-train", "none");
  const BenchmarkCell& mpc = cell(r, "beijing-line-16-train", "mpc");
  const BenchmarkCell& clair = cell(r, "beijing-line-16-train", "clairvoyant");
  EXPECT_NEAR(none.total_cost.mean, cost[0], 1e-9 * cost[0]);
  EXPECT_NEAR(mpc.total_cost.mean, cost[1], 1e-9 * cost[1]);
  EXPECT_NEAR(none.rms_schedule_deviation, rms_e[0], 1e-9 * rms_e[0]);
  EXPECT_NEAR(mpc.rms_schedule_deviation, rms_e[1], 1e-9 * rms_e[1]);
  EXPECT_EQ(none.seeds, 3U);
  EXPECT_EQ(clair.seeds, 2U);
  EXPECT_NEAR(clair.total_cost.mean, bound, 1e-9 * bound);
  EXPECT_NEAR(clair.cost_over_mpc, bound / mpc_first_two, 1e-12);
  EXPECT_NEAR(none.cost_over_mpc, cost[0] / cost[1], 1e-12);
  EXPECT_DOUBLE_EQ(mpc.cost_over_mpc, 1.0);
  // The floor is the line's (evaluation.hpp); the bound sits far below no control.
  EXPECT_DOUBLE_EQ(none.noise_floor, noise_floor(schedule));
  EXPECT_LT(clair.total_cost.mean, none.total_cost.mean);
}

TEST(Benchmark, ResultsDoNotDependOnTheThreadCount) {
  const std::vector<BenchmarkLine> lines{builtin_line("beijing-line-16-train")};
  const std::vector<NamedController> controllers{make_controller("headway", {})};
  BenchmarkOptions o;
  o.seeds = {0, 1, 2, 3, 4};
  o.bound_seeds = 3;
  o.threads = 1;
  const std::string one = benchmark_csv(run_benchmark(lines, controllers, o));
  o.threads = 3;
  EXPECT_EQ(benchmark_csv(run_benchmark(lines, controllers, o)), one);
}

TEST(Benchmark, NoBoundInPassengerModeAndBadOptionsRefused) {
  const std::vector<NamedController> controllers{make_controller("none", {})};
  BenchmarkOptions o;
  o.seeds = {0};
  o.bound_seeds = 1;
  const BenchmarkResult r = run_benchmark({builtin_line("beijing-line-16-passengers")}, controllers, o);
  const BenchmarkCell& clair = cell(r, "beijing-line-16-passengers", "clairvoyant");
  EXPECT_FALSE(std::isfinite(clair.total_cost.mean));
  EXPECT_THAT(clair.note, HasSubstr("passenger mode"));
  EXPECT_THAT(benchmark_markdown(r), HasSubstr("| beijing-line-16-passengers |"));

  o.bound_seeds = 2;  // more than the seeds
  EXPECT_THROW(run_benchmark({builtin_line("beijing-line-16-train")}, controllers, o), debunch::Error);
  o.bound_seeds = 0;
  EXPECT_THROW(run_benchmark({}, controllers, o), debunch::Error);
  EXPECT_THROW(run_benchmark({builtin_line("beijing-line-16-train")}, {}, o), debunch::Error);
}

TEST(Benchmark, MarkdownSummarizesCostOverMpc) {
  BenchmarkResult r;
  r.controllers = {"schedule", "mpc", "x"};
  r.seeds = 10;
  auto add = [&](const std::string& line, bool generated, double schedule, double mpc, double x) {
    for (auto [name, cost] : {std::pair{"schedule", schedule}, {"mpc", mpc}, {"x", x}}) {
      BenchmarkCell c;
      c.line = line;
      c.generated = generated;
      c.controller = name;
      c.total_cost = {cost, cost, cost};
      c.noise_floor = 10;
      c.rms_schedule_deviation = 11;
      c.rms_headway_deviation = 12;
      c.cost_over_mpc = cost / mpc;
      r.cells.push_back(c);
    }
  };
  add("a", true, 300, 100, 50);   // x / mpc = 0.5, below schedule
  add("b", true, 300, 100, 200);  // 2.0, below schedule
  add("c", true, 150, 100, 160);  // 1.6, above schedule
  add("d", false, 300, 100, 90);  // built-in: only in "all lines"
  const std::string md = benchmark_markdown(r);
  EXPECT_THAT(md, HasSubstr("| a | 300 · 1.10 · 1.20 | 100 · 1.10 · 1.20 | 50.0 · 1.10 · 1.20 |"));
  // x over the generated lines: median of 0.5, 2.0, 1.6 is 1.6, worst 2.0, 2 of 3 below
  // schedule; over all four lines: median (0.9 + 1.6) / 2 = 1.25, 3 of 4.
  EXPECT_THAT(md, HasSubstr("| x | 1.60 | 2.00 | 2/3 | 1.25 | 2.00 | 3/4 |"));
  EXPECT_THAT(md, HasSubstr("| mpc | 1.00 | 1.00 | 3/3 | 1.00 | 1.00 | 4/4 |"));
}

// The table's cells equal what `debunch evaluate` prints for the same seeds.
TEST(BenchmarkCli, CellsEqualEvaluateOnTheSameSeeds) {
  const fs::path dir = debunch::testing::temp_dir("benchmark-cli");
  const auto b = run_cli("benchmark --generated none --lines beijing-line-16-train -c none,mpc -S 3 --seed 7 --bound-seeds 1 "
                         "--threads 2 --out " + (dir / "b").string());
  ASSERT_EQ(b.status, 0) << b.output;
  EXPECT_THAT(b.output, HasSubstr("| beijing-line-16-train |"));
  EXPECT_THAT(b.output, HasSubstr("Run time:"));
  const auto e = run_cli("evaluate --scenario beijing-line-16-train -c none,mpc -S 3 --seed 7 --out " +
                         (dir / "e").string());
  ASSERT_EQ(e.status, 0) << e.output;
  const std::string bench = read_file(dir / "b" / "benchmark.csv");
  const std::string eval = read_file(dir / "e" / "evaluation.csv");
  EXPECT_EQ(bench.substr(0, bench.find('\n')),
            "line,origin,controller,seeds,total_cost,total_cost_ci_low,total_cost_ci_high,rms_schedule_deviation,"
            "rms_headway_deviation,noise_floor,rms_schedule_over_floor,rms_headway_over_floor,cost_over_mpc,note");
  for (const std::string c : {"none", "mpc"}) {
    const std::string row = "beijing-line-16-train,built-in," + c + ",";
    EXPECT_EQ(csv_field(bench, row, 3), "3");
    EXPECT_EQ(csv_field(bench, row, 4), csv_field(eval, c + ",total_cost,", 2)) << c;
    EXPECT_EQ(csv_field(bench, row, 5), csv_field(eval, c + ",total_cost,", 3)) << c;
    EXPECT_EQ(csv_field(bench, row, 7), csv_field(eval, c + ",rms_schedule_deviation,", 2)) << c;
    EXPECT_EQ(csv_field(bench, row, 8), csv_field(eval, c + ",rms_headway_deviation,", 2)) << c;
  }
  EXPECT_EQ(csv_field(bench, "beijing-line-16-train,built-in,clairvoyant,", 3), "1");
  EXPECT_TRUE(fs::exists(dir / "b" / "benchmark.md"));
}

TEST(Benchmark, HeldOutSeedsAreTheDocumentedOnesAndLargerThanTrainingSeeds) {
  const std::vector<uint64_t> seeds = held_out_seeds();
  ASSERT_EQ(seeds.size(), 20U);
  EXPECT_EQ(seeds.front(), 1000001U);
  EXPECT_EQ(seeds.back(), 1000020U);
  EXPECT_EQ(parse_seed_list("1000001:1000020", "--generated"), seeds);
  // docs/benchmark.md lists them.
  const std::string doc = read_file(fs::path(DEBUNCH_SOURCE_DIR) / "docs" / "benchmark.md");
  EXPECT_THAT(doc, HasSubstr("1000001 … 1000020"));
  // Disjoint from the generated lines the shipped model trained on: --preset robust's
  // scenarios, each random:K item being seeds 1 ... K and random:K@S seeds S ... S+K-1
  // (docs/learning.md).
  std::set<uint64_t> trained;
  for (const std::string& item : split_list(kRobustScenarios)) {
    if (item.rfind("random:", 0) != 0) continue;
    const std::string spec = item.substr(7);
    const auto at = spec.find('@');
    const uint64_t k = std::stoull(spec.substr(0, at));
    const uint64_t first = at == std::string::npos ? 1 : std::stoull(spec.substr(at + 1));
    for (uint64_t s = first; s < first + k; ++s) trained.insert(s);
  }
  ASSERT_FALSE(trained.empty());  // the preset does train on generated lines
  for (uint64_t s : seeds) EXPECT_EQ(trained.count(s), 0U) << s;
  // Twenty different lines, each valid (random_scenario validates) and named by its seed.
  std::set<std::string> hashes;
  for (uint64_t s : seeds) {
    const BenchmarkLine l = generated_line(s);
    EXPECT_EQ(l.name, "random-" + std::to_string(s));
    EXPECT_TRUE(l.generated);
    hashes.insert(scenario_hash(l.scenario));
  }
  EXPECT_EQ(hashes.size(), 20U);
}

TEST(Benchmark, SeedListsParseAndBadOnesAreRefused) {
  EXPECT_EQ(parse_seed_list("3,5:7,2", "--generated"), (std::vector<uint64_t>{3, 5, 6, 7, 2}));
  EXPECT_TRUE(parse_seed_list("none", "--generated").empty());
  EXPECT_TRUE(parse_seed_list("", "--generated").empty());
  for (const char* bad : {"x", "5:3", "-1", "1:", "1,,2", "0:200000"}) {
    try {
      parse_seed_list(bad, "--generated");
      ADD_FAILURE() << bad << " was accepted";
    } catch (const debunch::Error& e) {
      EXPECT_THAT(e.what(), HasSubstr("--generated"));
    }
  }
}

// The default controllers: the classic ones and mpc, drl only with its model, and the
// shipped drl-robust.
TEST(BenchmarkCli, DefaultControllersIncludeTheShippedModel) {
  const fs::path dir = debunch::testing::temp_dir("benchmark-default");
  const auto r = run_cli("benchmark --generated none --lines beijing-line-16-train -S 1 --bound-seeds 0 --out " +
                         dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("| line | none | schedule | headway | backward | two-way | mpc | drl-robust |"));
}

TEST(BenchmarkCli, BadInputExits2WithAClearMessageAndWritesNothing) {
  const fs::path dir = debunch::testing::temp_dir("benchmark-bad");
  const std::string out = " --out " + (dir / "out").string();
  auto r = run_cli("benchmark --generated none --lines no-such-line -c none -S 1" + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("debunch:"));
  EXPECT_THAT(r.output, HasSubstr("no-such-line"));
  r = run_cli("benchmark --generated none --lines beijing-line-16-train -c none -S 2 --bound-seeds 3" + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("--bound-seeds must be in 0 ... 2"));
  r = run_cli("benchmark --generated none --lines beijing-line-16-train -c none,nope -S 1" + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("unknown controller 'nope'"));
  r = run_cli("benchmark --generated none --lines beijing-line-16-train -c drl -S 1" + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("drl"));
  r = run_cli("benchmark --generated 5:x --lines beijing-line-16-train -c none -S 1" + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("--generated 5:x"));
  r = run_cli("benchmark --generated none --lines none -c none -S 1" + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("no line to run"));
  r = run_cli("benchmark --generated none --lines beijing-line-16-train -c none -S 0" + out);
  EXPECT_EQ(r.status, 2);
  EXPECT_FALSE(fs::exists(dir / "out"));
}
