// The debunch command as a user runs it (model.md §6): files, bytes, errors.
#include <gtest/gtest.h>
#include <gmock/gmock.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <string>

#include "support/cli_support.hpp"
#include "debunch/common/io.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace debunch {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using testing::run_cli;
using testing::temp_dir;

TEST(Cli, SimulateWritesTheSpecColumnsAndTheSameBytesForASeed) {
  const auto dir = temp_dir("simulate");
  const auto a = run_cli("simulate --controller headway --seed 11 --out " + (dir / "a").string());
  ASSERT_EQ(a.status, 0) << a.output;
  const auto b = run_cli("simulate --controller headway --seed 11 --out " + (dir / "b").string());
  ASSERT_EQ(b.status, 0) << b.output;
  const std::string csv = read_file(dir / "a" / "visits.csv");
  EXPECT_EQ(csv, read_file(dir / "b" / "visits.csv"));
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "bus,visit,trip,station,scheduled_arrival,arrival,departure,headway,"
            "schedule_deviation,headway_deviation,weighted_headway_deviation,dwell,hold,"
            "signal,cruise,delay,demand_noise,reward");
  // 19 buses x 41 visits + header; the final visit of a bus has empty decision fields.
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 19 * 41 + 1);
  EXPECT_THAT(csv, HasSubstr("\n0,40,2,0,"));
  const std::string json = read_file(dir / "a" / "summary.json");
  EXPECT_THAT(json, HasSubstr("\"controller\": \"headway\""));
  EXPECT_THAT(json, HasSubstr("\"rms_headway_deviation\""));
  EXPECT_THAT(json, HasSubstr("\"scenario_hash\""));
}

TEST(Cli, ReplayedTraceGivesTheSameRunAsItsSeed) {
  const auto dir = temp_dir("replay");
  const Scenario sc = load_scenario("beijing-line-16");
  const Schedule schedule(sc);
  write_file_atomic(dir / "trace.csv", format_trace(DisturbanceModel(schedule).sample(5)));
  ASSERT_EQ(run_cli("simulate -c schedule --seed 5 --out " + (dir / "seed").string()).status, 0);
  const auto r = run_cli("simulate -c schedule --trace " + (dir / "trace.csv").string() +
                         " --out " + (dir / "trace").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(read_file(dir / "seed" / "visits.csv"), read_file(dir / "trace" / "visits.csv"));
}

TEST(Cli, EvaluationIsTheSameForAnyThreadCount) {
  const auto dir = temp_dir("threads");
  const std::string common = "evaluate --seeds 8 --controllers none,schedule,headway ";
  ASSERT_EQ(run_cli(common + "--threads 1 --out " + (dir / "one").string()).status, 0);
  ASSERT_EQ(run_cli(common + "--threads 2 --out " + (dir / "two").string()).status, 0);
  for (const char* file : {"evaluation_seeds.csv", "evaluation.csv", "evaluation.md"})
    EXPECT_EQ(read_file(dir / "one" / file), read_file(dir / "two" / file)) << file;
  const std::string csv = read_file(dir / "one" / "evaluation.csv");
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "controller,measure,mean,ci_low,ci_high");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 3 * 14);
}

TEST(Cli, ControllerFlagsAreTheSameEverywhere) {
  for (const char* command : {"simulate", "evaluate", "bound", "sweep", "benchmark", "serve", "replay"}) {
    const auto r = run_cli(std::string(command) + " --help");
    const bool http = std::string(command) == "serve" || std::string(command) == "replay";
    if (http && r.status != 0) continue;  // a build without the HTTP stack has no serve, replay
    ASSERT_EQ(r.status, 0) << command;
    for (const char* flag : {"--gain FLOAT=0.5", "--backward-gain FLOAT=0.5", "--two-way-gain FLOAT=1",
                             "--horizon INT:INT in [1 - 100]=5", "--model TEXT ..."})
      EXPECT_THAT(r.output, HasSubstr(flag)) << command;
  }
}

TEST(Cli, TrainHorizonIsThePpoHorizonUnderItsOldName) {
  const auto dir = temp_dir("ppo-horizon");
  auto r = run_cli("train --horizon 8 --ppo-horizon 8 --out " + (dir / "x").string());
  EXPECT_NE(r.status, 0);
  EXPECT_THAT(r.output, HasSubstr("not both"));
  r = run_cli("train --horizon 8 --resume " + (dir / "none").string());
  EXPECT_NE(r.status, 0);
  EXPECT_THAT(r.output, HasSubstr("--horizon is deprecated; it is now --ppo-horizon"));
  EXPECT_THAT(r.output, HasSubstr("--horizon cannot be combined with --resume"));
  r = run_cli("train --ppo-horizon 8 --resume " + (dir / "none").string());
  EXPECT_THAT(r.output, HasSubstr("--ppo-horizon cannot be combined with --resume"));
  EXPECT_THAT(r.output, Not(HasSubstr("deprecated")));
}

TEST(Cli, UnknownNamesListTheValidOnesAndWriteNothing) {
  const auto dir = temp_dir("unknown");
  auto r = run_cli("simulate --controller nonsense --out " + (dir / "x").string());
  EXPECT_NE(r.status, 0);
  EXPECT_THAT(r.output, HasSubstr("unknown controller 'nonsense'"));
  EXPECT_THAT(r.output, HasSubstr("headway"));
  EXPECT_FALSE(std::filesystem::exists(dir / "x"));
  r = run_cli("evaluate --scenario no-such-line --out " + (dir / "y").string());
  EXPECT_NE(r.status, 0);
  EXPECT_THAT(r.output, HasSubstr("beijing-line-16-high-volume"));
  EXPECT_FALSE(std::filesystem::exists(dir / "y"));
}

TEST(Cli, EveryUsageErrorExits2WithAPrefixAndAHint) {
  // CLI11's own codes were 105 (validation), 106 (required), 109 (extras).
  const auto dir = temp_dir("usage");
  const std::string out = " --out " + (dir / "x").string();
  struct Case {
    std::string args, expect;
  };
  const std::array<Case, 8> cases = {{
      {"simulat" + out, "did you mean simulate?"},
      {"evalute" + out, "did you mean evaluate?"},
      {"", "debunch --help"},
      {"simulate --no-such-flag" + out, "debunch simulate --help"},
      {"evaluate --seeds 0" + out, "--seeds"},
      {"simulate --seed -1" + out, "--seed"},
      {"train --seed -3 --episodes 1 -q" + out, "--seed"},
      {"bound --horizon 0" + out, "--horizon"},
  }};
  for (const Case& c : cases) {
    SCOPED_TRACE("debunch " + c.args);
    const auto r = run_cli(c.args);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_EQ(r.output.rfind("debunch: ", 0), 0U) << r.output;
    EXPECT_THAT(r.output, HasSubstr(c.expect));
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "x"));
  // Help and version are not errors.
  EXPECT_EQ(run_cli("--help").status, 0);
  EXPECT_EQ(run_cli("simulate --help").status, 0);
  EXPECT_EQ(run_cli("--version").status, 0);
}

TEST(Cli, AModelFileForAControllerThatTakesNoneIsRefused) {
  const auto dir = temp_dir("stray-model");
  const std::string out = " --out " + (dir / "x").string();
  // Even a missing file: the mistake is the flag, not the file.
  auto r = run_cli("simulate -c headway --model m.json" + out);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("--model m.json: headway takes no model file"));
  r = run_cli("evaluate -c none,schedule --model m.json --seeds 1" + out);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("none, schedule takes no model file"));
  r = run_cli("bound -c none --model mpc=m.json" + out);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("mpc takes no model file"));
  r = run_cli("evaluate -c none --model drl=m.json --seeds 1" + out);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("drl is not among the controllers (none)"));
  EXPECT_FALSE(std::filesystem::exists(dir / "x"));
}

TEST(CliSupport, TwoProcessesGetDifferentTempDirs) {
  // Two suites on one machine must not share (and delete) each other's directories.
  const auto mine = temp_dir("same");
  std::array<int, 2> fds{};
  ASSERT_EQ(pipe(fds.data()), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    close(fds[0]);
    const std::string theirs = temp_dir("same").string();
    const bool ok = write(fds[1], theirs.data(), theirs.size()) == static_cast<ssize_t>(theirs.size());
    close(fds[1]);
    std::error_code ec;
    std::filesystem::remove_all(testing::process_temp_root(), ec);
    _exit(ok ? 0 : 1);
  }
  close(fds[1]);
  std::string theirs;
  std::array<char, 512> buf{};
  ssize_t n = 0;
  while ((n = read(fds[0], buf.data(), buf.size())) > 0) theirs.append(buf.data(), static_cast<size_t>(n));
  close(fds[0]);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  EXPECT_NE(theirs, mine.string());
  EXPECT_TRUE(std::filesystem::is_directory(mine));  // the child's cleanup left ours alone
}

TEST(Cli, BadScenarioFileNamesTheKey) {
  const auto dir = temp_dir("badscenario");
  write_file_atomic(dir / "bad.toml",
                    "[service]\nbuses = 3\nheadway = 100.0\nloops = 1\n"
                    "[stations]\nrun_time = [50.0, -60.0]\ndemand_rate = 0.1\n");
  const auto r = run_cli("simulate --scenario " + (dir / "bad.toml").string() + " --out " +
                         (dir / "out").string());
  EXPECT_NE(r.status, 0);
  EXPECT_THAT(r.output, HasSubstr("bad.toml"));
  EXPECT_THAT(r.output, HasSubstr("run_time"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
}

TEST(Cli, MaxVisitsIsTheLimitOfARun) {
  // 2 buses x (1 loop x 3 stations + 1) = 8 visits.
  const auto dir = temp_dir("maxvisits");
  write_file_atomic(dir / "tiny.toml",
                    "[service]\nbuses = 2\nheadway = 100.0\nloops = 1\n"
                    "[stations]\nrun_time = [50.0, 60.0, 70.0]\ndemand_rate = 0.1\n");
  const std::string scenario = "--scenario " + (dir / "tiny.toml").string();
  auto r = run_cli("simulate " + scenario + " --max-visits 7 --out " + (dir / "refused").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("tiny.toml: [service]: buses x (loops x stations + 1) = 8 visits per run; "
                                  "the limit is 7 (--max-visits raises it)"));
  EXPECT_FALSE(std::filesystem::exists(dir / "refused"));
  r = run_cli("train " + scenario + " --max-visits 7 --episodes 1 -q --out " + (dir / "train").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("the limit is 7"));
  EXPECT_FALSE(std::filesystem::exists(dir / "train"));

  r = run_cli("simulate " + scenario + " --max-visits 8 --out " + (dir / "ok").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string csv = read_file(dir / "ok" / "visits.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 8);  // header + 8 visits
  r = run_cli("simulate --max-visits 0 --out " + (dir / "zero").string());
  EXPECT_NE(r.status, 0);
  EXPECT_THAT(r.output, HasSubstr("--max-visits"));
}

}  // namespace
}  // namespace debunch
