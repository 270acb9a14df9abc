// The SUMO backend on purpose-built lines (docs/sumo.md, "Lines it runs"): a missed stop
// ends the run with its cause, a timepoint holds in SUMO, stops hold the buses that lay
// over, and no child process outlives an interrupted `debunch sumo`.
// ctest runs every test in its own process (libsumo: one simulation per process).
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include "support/cli_support.hpp"
#include "debunch/control/controller.hpp"
#include "debunch/common/io.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/sumo/sumo_corridor.hpp"

namespace debunch::sumo {
namespace {

namespace fs = std::filesystem;
using debunch::testing::run_cli;

// A controller that does nothing (u = 0).
class Nothing final : public Controller {
 public:
  Forces decide(const DecisionContext&) override { return {}; }
  std::string name() const override { return "nothing"; }
};

// A 3-stop line whose terminal stop holds 5 buses (segment 0 is 80 m: the stop ends 10 m
// before its end), 16 buses at H = 30 s with a layover of about 305 s: 10 buses lay over at
// once, the others queue on the road behind the terminal stop.
const char* kJam =
    "name = \"jam\"\n[service]\nbuses = 16\nheadway = 30\nloops = 2\nterminal = \"layover\"\n\n"
    "[stations]\nrun_time = [20, 60, 60]\nlength = [80, 240, 240]\ndemand_rate = 0.05\nslack = 10\n"
    "signals = 0\n";

// A 3-stop line with a timepoint at station 1 and a 60 s slack there: buses arrive early.
const char* kTimepoint =
    "name = \"timepoint\"\n[service]\nbuses = 3\nheadway = 120\nloops = 2\n\n"
    "[stations]\nrun_time = 60\nlength = 240\ndemand_rate = 0.05\nslack = [5, 60, 5]\n"
    "timepoint = [false, true, false]\nsignals = [1, 0, 0]\n";

fs::path write_scenario(const std::string& name, const char* text) {
  const fs::path dir = debunch::testing::temp_dir(name);
  const fs::path file = dir / (name + ".toml");
  write_file_atomic(file, text);
  return file;
}

TEST(SumoLines, TerminalAndTimepointStopsHoldTheFleetAsFarAsTheEdgeAllows) {
  const Scenario s = load_scenario(write_scenario("room", kJam).string());
  const Network net = plan_network(s);
  EXPECT_DOUBLE_EQ(net.stop_end[0], 80.0 - kStopMargin);  // capped by the 80 m edge
  EXPECT_EQ(net.stop_room[0], 5);  // fronts at 70, 55.5, 41, 26.5, 12 m
  EXPECT_DOUBLE_EQ(net.stop_end[1], kStopEnd);  // an ordinary stop: three buses
  EXPECT_EQ(net.stop_room[1], 3);
  const Scenario t = load_scenario(write_scenario("room-tp", kTimepoint).string());
  const Network tn = plan_network(t);
  // 240 m segments, one signal on segment 0 (120 m edges): room for all 3 buses.
  EXPECT_DOUBLE_EQ(tn.stop_end[0], kStopStart + 2 * kBusSpace + 13.0);  // 47 m
  EXPECT_DOUBLE_EQ(tn.stop_end[1], kStopStart + 2 * kBusSpace + 13.0);  // the timepoint
  EXPECT_EQ(tn.stop_room[1], 3);
}

// Teleports on (30 s): buses queued behind the full terminal stop are teleported past it;
// the run ends at the first missed stop with its bus, visit, stop and cause.
TEST(SumoLines, MissedStopEndsTheRunNamingBusVisitStopAndCause) {
  const fs::path file = write_scenario("jam", kJam);
  const Schedule schedule(load_scenario(file.string()));
  const Network net = plan_network(schedule.scenario());
  const fs::path dir = file.parent_path() / "net";
  const NetworkFiles files = write_network(schedule, net, dir);
  const Trace trace = DisturbanceModel(schedule).sample(1);
  SumoRunOptions run;
  run.seed = 1;
  run.work = dir / "run";
  run.time_to_teleport = 30.0;
  SumoCorridor corridor(schedule, net, files, {}, run);
  corridor.reset(trace);
  Nothing ctl;
  try {
    drive(corridor, ctl);
    FAIL() << "no missed stop";
  } catch (const MissedStop& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bus " + std::to_string(e.bus)), std::string::npos) << what;
    EXPECT_NE(what.find("visit " + std::to_string(e.visit)), std::string::npos) << what;
    EXPECT_EQ(e.stop.rfind("stop" + std::to_string(e.visit % 3), 0), 0U) << what;
    EXPECT_TRUE(e.cause.find("teleported") != std::string::npos || e.cause.find("passed") != std::string::npos)
        << what;
    // The visits before it are recorded; the missed one is not.
    EXPECT_EQ(corridor.last_visits()[static_cast<size_t>(e.bus)], e.visit - 1);
  }
  // With no teleport (the default), the same line runs to the end: the queue waits.
  corridor.finish();
}

// model.md §2.4: no bus leaves a timepoint before its scheduled departure, in SUMO too.
TEST(SumoLines, NoBusLeavesATimepointBeforeItsScheduledDeparture) {
  const fs::path file = write_scenario("timepoint", kTimepoint);
  const Schedule schedule(load_scenario(file.string()));
  const Network net = plan_network(schedule.scenario());
  const fs::path dir = file.parent_path() / "net";
  const NetworkFiles files = write_network(schedule, net, dir);
  SumoRunOptions run;
  run.seed = 2;
  run.work = dir / "run";
  SumoCorridor corridor(schedule, net, files, {}, run);
  const Trace trace = DisturbanceModel(schedule).sample(2);  // the corridor keeps a pointer
  corridor.reset(trace);
  Nothing ctl;
  try {
    drive(corridor, ctl);
  } catch (const std::exception& e) {
    for (int i = 0; i < 3; ++i)
      for (int p = 0; p <= corridor.last_visits()[i]; ++p) {
        const VisitRecord& r = corridor.record(i, p);
        std::fprintf(stderr, "bus %d visit %d a %.1f dwell %.1f dep %.1f sched dep %.1f\n", i, p, r.arrival, r.dwell,
                     r.departure, schedule.departure(i, p));
      }
    throw;
  }
  const double step = 1.0;
  int checked = 0, bound = 0;
  for (int i = 0; i < schedule.scenario().buses; ++i)
    for (int p = 1; p + 1 < schedule.visits_per_bus(); ++p) {
      if (p % 3 != 1) continue;
      const VisitRecord& r = corridor.record(i, p);
      EXPECT_GE(r.departure, schedule.departure(i, p) - step) << "bus " << i << " visit " << p;
      // The rule bound: the bus was ready before its time and waited for it.
      if (r.arrival + r.dwell < schedule.departure(i, p) - 5.0) ++bound;
      ++checked;
    }
  EXPECT_EQ(checked, 6);
  EXPECT_GT(bound, 0);  // the 60 s slack makes buses early: the test tests the rule
}

// A `debunch sumo` interrupted in its calibration leaves no child behind: its forked runs
// die with it (PR_SET_PDEATHSIG), within about a second.
bool alive_in_group(pid_t group, pid_t except) {
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    const pid_t pid = std::stoi(name);
    if (pid == except) continue;
    std::ifstream in(e.path() / "stat");
    std::string stat;
    std::getline(in, stat);
    const size_t close = stat.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(stat.substr(close + 2));
    char state = 0;
    long ppid = 0, pgrp = 0;
    rest >> state >> ppid >> pgrp;
    if (state != 'Z' && pgrp == group) return true;
  }
  return false;
}

int count_children(pid_t parent) {
  int n = 0;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream in(e.path() / "stat");
    std::string stat;
    std::getline(in, stat);
    const size_t close = stat.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(stat.substr(close + 2));
    char state = 0;
    long ppid = 0;
    rest >> state >> ppid;
    if (ppid == parent && state != 'Z') ++n;
  }
  return n;
}

TEST(SumoLines, InterruptDuringCalibrationLeavesNoChild) {
  const fs::path file = write_scenario("interrupt", kJam);
  const fs::path out = file.parent_path() / "out";
  const std::string cli = DEBUNCH_CLI;
  const std::string log = (file.parent_path() / "log.txt").string();
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    setpgid(0, 0);  // its own group: every process it starts is in group `pid`
    signal(SIGINT, SIG_DFL);  // as from a terminal (a background job may have SIGINT ignored)
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    execl(cli.c_str(), cli.c_str(), "sumo", "--scenario", file.c_str(), "-c", "none", "--out", out.c_str(),
          "--calibration-rounds", "20", "--calibration-seeds", "4", static_cast<char*>(nullptr));
    _exit(127);
  }
  setpgid(pid, pid);
  // Wait until the calibration runs as child processes.
  const auto start = std::chrono::steady_clock::now();
  while (count_children(pid) == 0 && std::chrono::steady_clock::now() - start < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_GT(count_children(pid), 0) << "no calibration child seen";
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the children are in SUMO now
  ASSERT_EQ(kill(pid, SIGINT), 0);
  const auto sent = std::chrono::steady_clock::now();
  int status = 0;
  while (waitpid(pid, &status, WNOHANG) == 0 && std::chrono::steady_clock::now() - sent < std::chrono::seconds(2))
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  bool gone = false;
  while (std::chrono::steady_clock::now() - sent < std::chrono::milliseconds(1500)) {
    if (!alive_in_group(pid, getpid())) {
      gone = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
  EXPECT_TRUE(gone) << "a process of the interrupted debunch sumo is still running after " << took << " s";
  EXPECT_LT(took, 1.5);
  kill(-pid, SIGKILL);  // whatever is left, so the test leaves nothing behind
  waitpid(pid, &status, WNOHANG);
}

}  // namespace
}  // namespace debunch::sumo
