// `debunch reproduce --sumo`: the report's SUMO section, checked against the two
// worlds measured separately — `debunch evaluate` in the abstract corridor and each SUMO
// run's own summary.json.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "support/cli_support.hpp"
#include "debunch/common/io.hpp"

namespace {

namespace fs = std::filesystem;
using debunch::read_file;
using debunch::testing::run_cli;

const std::string kTiny = std::string(DEBUNCH_SOURCE_DIR) + "/scenarios/examples/sumo-tiny-ring.toml";
const std::vector<std::string> kControllers = {"none", "schedule", "headway", "backward",
                                               "two-way", "mpc", "drl", "drl-robust"};

std::vector<std::string> cells(const std::string& row) {
  std::vector<std::string> out;
  std::stringstream ss(row);
  std::string cell;
  while (std::getline(ss, cell, '|')) {
    const auto b = cell.find_first_not_of(' '), e = cell.find_last_not_of(' ');
    out.push_back(b == std::string::npos ? "" : cell.substr(b, e - b + 1));
  }
  return out;  // out[0] is the text before the first '|'
}

TEST(SumoCli, ReproduceSumoSectionAgreesWithEvaluateAndTheSumoRuns) {
  const fs::path root = debunch::testing::temp_dir("repro-sumo");
  const fs::path out = root / "out";
  const auto r = run_cli("reproduce --quick --episodes 2 --seeds 1 --workers 2 --no-figures --sumo --sumo-seeds 2 "
                         "--sumo-scenarios " + kTiny + " --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string report = read_file(out / "report.md");
  const auto at = report.find("## Beyond the paper: the controllers in SUMO");
  ASSERT_NE(at, std::string::npos) << report;
  const std::string section = report.substr(at);

  // The abstract world, second method: `evaluate` with the run's M5 as drl.
  const fs::path ev = root / "evaluate";
  std::string list;
  for (const auto& c : kControllers) list += (list.empty() ? "" : ",") + c;
  const auto e = run_cli("evaluate --scenario " + kTiny + " -c " + list + " --model drl=" +
                         (out / "models" / "M5" / "model.json").string() + " -S 2 --out " + ev.string());
  ASSERT_EQ(e.status, 0) << e.output;
  std::map<std::pair<std::string, std::string>, double> abstract;
  {
    std::stringstream ss(read_file(ev / "evaluation.csv"));
    std::string line;
    std::getline(ss, line);
    ASSERT_EQ(line.substr(0, 24), "controller,measure,mean,");
    while (std::getline(ss, line)) {
      std::stringstream ls(line);
      std::string c, m, mean;
      std::getline(ls, c, ',');
      std::getline(ls, m, ',');
      std::getline(ls, mean, ',');
      abstract[{c, m}] = std::stod(mean);
    }
  }
  // SUMO: the mean of each run's summary.json over seeds 0 and 1.
  const auto sumo_mean = [&](const std::string& c, const std::string& m) {
    double sum = 0;
    for (int s = 0; s < 2; ++s) {
      const fs::path file = out / "sumo" / "sumo-tiny-ring" / "sumo" / "runs" / c / ("seed-" + std::to_string(s)) /
                            "summary.json";
      sum += nlohmann::json::parse(read_file(file)).at(m).get<double>();
    }
    return sum / 2;
  };

  std::vector<std::pair<double, std::string>> by_sumo_cost;
  for (const std::string& c : kControllers) {
    const auto row_at = section.find("\n| " + c + " |");
    ASSERT_NE(row_at, std::string::npos) << c << "\n" << section;
    const auto row = cells(section.substr(row_at + 1, section.find('\n', row_at + 1) - row_at - 1));
    ASSERT_EQ(row.size(), 9u) << c;  // name, 6 measures, cross-street delay
    EXPECT_EQ(row[2], fmt::format("{:.1f} / {:.1f}", abstract[{c, "rms_schedule_deviation"}],
                                  sumo_mean(c, "rms_schedule_deviation")))
        << c;
    EXPECT_EQ(row[7], fmt::format("{:.0f} / {:.0f}", abstract[{c, "total_cost"}], sumo_mean(c, "total_cost"))) << c;
    EXPECT_EQ(row[8], fmt::format("{:.2f}", sumo_mean(c, "mean_cross_street_delay"))) << c;
    by_sumo_cost.emplace_back(sumo_mean(c, "total_cost"), c);
  }
  // The SUMO ranking is the order of the runs' mean total cost.
  std::stable_sort(by_sumo_cost.begin(), by_sumo_cost.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::string ranking;
  for (const auto& [cost, c] : by_sumo_cost) ranking += (ranking.empty() ? "" : " < ") + c;
  EXPECT_NE(section.find("By total cost, SUMO: " + ranking + "."), std::string::npos) << section;
  EXPECT_NE(section.find("`mpc` ranks "), std::string::npos);
}

TEST(SumoCli, ReproduceSumoOptionsNeedSumo) {
  const auto r =
      run_cli("reproduce --quick --sumo-seeds 3 --out " + (debunch::testing::temp_dir("repro-x") / "o").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--sumo-seeds and --sumo-scenarios need --sumo"), std::string::npos) << r.output;
  const auto bad = run_cli("reproduce --quick --sumo --sumo-scenarios no-such-line --out " +
                           (debunch::testing::temp_dir("repro-y") / "o").string());
  EXPECT_EQ(bad.status, 2) << bad.output;
  EXPECT_NE(bad.output.find("no-such-line"), std::string::npos) << bad.output;
}

}  // namespace
