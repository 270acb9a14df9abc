// `debunch sweep` as a user runs it: files, figures, errors, --resume.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>

#include "support/cli_support.hpp"
#include "debunch/common/io.hpp"

namespace fs = std::filesystem;
using debunch::read_file;
using debunch::testing::run_cli;
using ::testing::HasSubstr;
using ::testing::Not;

namespace {

fs::path temp_dir(const std::string& name) {
  auto dir = fs::temp_directory_path() / ("debunch-sweep-cli-test-" + std::to_string(::getpid())) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

const std::string kSmall = "sweep --scenario beijing-line-16-train -c none,headway -S 2 --threads 1 ";

}  // namespace

TEST(SweepCli, WritesTheCsvFilesAndAFigure) {
  const fs::path dir = temp_dir("files");
  const auto r = run_cli(kSmall + "--set stations.volume_cost=1,50 --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("2 points x 2 controllers x 2 seeds"));
  // Not a terminal: one plain progress line at the end, no redraws.
  EXPECT_THAT(r.output, HasSubstr("100% 2/2 points"));
  EXPECT_EQ(r.output.find('\r'), std::string::npos);
  const std::string csv = read_file(dir / "sweep.csv");
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "stations.volume_cost,controller,measure,mean,ci_low,ci_high");
  EXPECT_THAT(csv, HasSubstr("\n50,headway,rms_headway_deviation,"));
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 2 * 2 * 14);
  const std::string seeds = read_file(dir / "sweep_seeds.csv");
  EXPECT_EQ(seeds.substr(0, seeds.find('\n')), "stations.volume_cost,controller,seed,measure,value");
  EXPECT_EQ(std::count(seeds.begin(), seeds.end(), '\n'), 1 + 2 * 2 * 2 * 14);
  EXPECT_GT(fs::file_size(dir / "sweep.png"), 1000U);
}

TEST(SweepCli, TwoKeysDrawAHeatMap) {
  const fs::path dir = temp_dir("heat");
  const auto r = run_cli(kSmall + "--set stations.signals=0:2:1 --set disturbance.delay.std=5,15 --out " +
                         dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string csv = read_file(dir / "sweep.csv");
  EXPECT_THAT(csv, HasSubstr("\n2,15,none,headway_cv,"));
  EXPECT_GT(fs::file_size(dir / "sweep_heatmap.png"), 1000U);
}

TEST(SweepCli, BadArgumentsAndBadPointsExit2BeforeAnythingRuns) {
  const fs::path dir = temp_dir("bad");
  auto r = run_cli(kSmall + "--set stations.signals --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("debunch: --set stations.signals: expected KEY=VALUE"));
  r = run_cli(kSmall + "--set stations.signals=0:3:0 --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("step must not be 0"));
  r = run_cli(kSmall + "--set service.headway=300,-5 --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("debunch: sweep point service.headway=-5: "));
  EXPECT_THAT(r.output, Not(HasSubstr("points x")));  // nothing started
  EXPECT_FALSE(fs::exists(dir / "points"));
  r = run_cli(kSmall + "--set stations.volume_cost=1 --measure nope --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("--measure nope: not a measure"));
  r = run_cli(kSmall + "--out " + dir.string());  // no --set
  EXPECT_NE(r.status, 0);
  EXPECT_THAT(r.output, HasSubstr("--set is required"));
}

TEST(SweepCli, ResumeOfAKilledSweepGivesTheSameFiles) {
  const fs::path dir = temp_dir("resume");
  const std::string cmd = kSmall + "--no-figures --set service.headway=290:310:10 --out " + dir.string();
  ASSERT_EQ(run_cli(cmd).status, 0);
  const std::string csv = read_file(dir / "sweep.csv"), seeds = read_file(dir / "sweep_seeds.csv");
  // As a sweep killed after its first point leaves it.
  fs::remove(dir / "points" / "000001.csv");
  fs::remove(dir / "points" / "000002.csv");
  fs::remove(dir / "sweep.csv");
  fs::remove(dir / "sweep_seeds.csv");
  const auto r = run_cli(cmd + " --resume");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("(1 of 3 points resumed)"));
  EXPECT_EQ(read_file(dir / "sweep.csv"), csv);
  EXPECT_EQ(read_file(dir / "sweep_seeds.csv"), seeds);
}
