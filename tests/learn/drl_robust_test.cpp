// The shipped drl-robust model (models/drl-robust.json): embedded in the binary
// byte for byte, its SHA-256 as recorded in models/drl-robust.sha256 (also in
// docs/learning.md), its own parameter checksum accepted, and its total cost on a few seeds as
// recorded in models/drl-robust.scores.csv when it was trained. CI does not retrain it;
// models/README.md gives the command that reproduces it bit for bit.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "support/cli_support.hpp"
#include "learn/builtin_models.hpp"
#include "debunch/control/controllers.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/common/io.hpp"
#include "debunch/eval/measures.hpp"
#include "debunch/learn/policy.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace debunch {
namespace {

const std::filesystem::path kModels = std::filesystem::path(DEBUNCH_SOURCE_DIR) / "models";

const BuiltinModel* shipped() {
  for (const BuiltinModel& b : builtin_models())
    if (std::string(b.name) == "drl-robust") return &b;
  return nullptr;
}

std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

TEST(DrlRobust, EmbeddedFileAndChecksums) {
  const BuiltinModel* b = shipped();
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(std::string(b->json), read_file(kModels / "drl-robust.json"));
  EXPECT_EQ(std::string(b->sha256), trimmed(read_file(kModels / "drl-robust.sha256")));
  // The learner's guide quotes the same digest and, like models/README.md, the command that made it.
  const std::string readme = read_file(std::filesystem::path(DEBUNCH_SOURCE_DIR) / "docs" / "learning.md");
  EXPECT_NE(readme.find(b->sha256), std::string::npos);
  const std::string command = "debunch train --preset robust --workers 2 --out out/drl-robust";
  EXPECT_NE(readme.find(command), std::string::npos);
  EXPECT_NE(read_file(kModels / "README.md").find(command), std::string::npos);
  const PolicyModel m = parse_model(b->json, "builtin:drl-robust");  // refuses a bad parameter checksum
  EXPECT_TRUE(m.learning.residual);
  EXPECT_EQ(m.learning.observation, Observation::Extended);
  EXPECT_EQ(m.downstream, 5);
}

TEST(DrlRobust, ScoresAsRecorded) {
  std::istringstream rows(read_file(kModels / "drl-robust.scores.csv"));
  std::string line;
  std::getline(rows, line);
  ASSERT_EQ(line, "scenario,seed,total_cost");
  const NamedController named = make_controller("drl-robust", {});
  int checked = 0;
  while (std::getline(rows, line)) {
    std::istringstream f(line);
    std::string scenario, seed, cost;
    std::getline(f, scenario, ',');
    std::getline(f, seed, ',');
    std::getline(f, cost, ',');
    const Schedule schedule(load_scenario(scenario));
    const Trace trace = DisturbanceModel(schedule).sample(std::stoull(seed));
    auto c = named.make();
    const Measures m = measure(schedule, simulate(schedule, trace, *c));
    EXPECT_NEAR(m[measure_index("total_cost")], std::stod(cost), 1e-9 * std::stod(cost)) << line;
    ++checked;
  }
  EXPECT_GE(checked, 3);
}

TEST(DrlRobust, WorksFromAnyDirectory) {
  const auto dir = testing::temp_dir("drl-robust-anywhere");
  const std::string cmd = "cd " + dir.string() + " && " + DEBUNCH_CLI +
                          " evaluate -c mpc,drl-robust --seeds 2 --out ev > out.txt 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << read_file(dir / "out.txt");
  const std::string table = read_file(dir / "out.txt");
  EXPECT_NE(table.find("drl-robust"), std::string::npos) << table;
  EXPECT_NE(table.find("noise floor"), std::string::npos) << table;
}

}  // namespace
}  // namespace debunch
