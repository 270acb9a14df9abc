// The DPPO trainer (trainer.hpp): bit-for-bit determinism, resume equivalence, checkpoint
// checks, outputs, and a seeded learning test on a small scenario built in code.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "debunch/control/controller.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/learn/policy_controller.hpp"
#include "debunch/learn/trainer.hpp"

namespace debunch {
namespace {

// 3 buses, 4 stations, one loop (M H = 360 s < C = 444 s: runs as a line), built by hand.
Scenario small_line() {
  Scenario s;
  s.name = "small-line";
  s.buses = 3;
  s.headway = 120.0;
  s.loops = 1;
  for (int j = 0; j < 4; ++j) {
    Station st;
    st.run_time = 100.0;
    st.demand_rate = 0.05;
    st.slack = 5.0;
    st.volume_cost = 1.0;
    st.length = 4.0 * st.run_time;
    st.signals = 1;
    s.stations.push_back(st);
  }
  validate(s, "small-line");
  return s;
}

TrainOptions quick_options(int workers, int64_t episodes = 12) {
  TrainOptions o;
  o.scenario_source = "small-line";
  o.downstream = 2;
  o.episodes = episodes;
  o.workers = workers;
  o.hidden = {16, 16};
  o.seed = 21;
  o.ppo.episodes_per_update = 4;
  o.ppo.minibatch_size = 16;
  o.ppo.epochs = 3;
  return o;
}

std::filesystem::path temp_dir(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() / ("debunch-trainer-test-" + std::to_string(::getpid())) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

TEST(Trainer, SameSeedSameModelBitForBit) {
  const Scenario s = small_line();
  Trainer a(s, quick_options(2)), b(s, quick_options(2)), one(s, quick_options(1));
  a.train();
  b.train();
  one.train();
  EXPECT_EQ(a.episode(), 12);
  EXPECT_EQ(a.env_steps(), 12 * 3 * 4);
  EXPECT_EQ(a.model_json(), b.model_json());
  EXPECT_EQ(a.rewards_csv(), b.rewards_csv());
  // Episodes are keyed by (seed, episode), not by worker: W changes only the speed.
  EXPECT_EQ(a.model_json(), one.model_json());
  TrainOptions other = quick_options(2);
  other.seed = 22;
  Trainer c(s, other);
  c.train();
  EXPECT_NE(a.model_json(), c.model_json());
}

TEST(Trainer, ResumeGivesTheUninterruptedModel) {
  const Scenario s = small_line();
  const auto dir = temp_dir("resume");
  TrainOptions full_opts = quick_options(2);
  full_opts.checkpoint_every = 4;
  full_opts.checkpoint_file = dir / "checkpoint.json";
  Trainer full(s, full_opts);
  std::string at_four;
  full.train([&](const TrainProgress& p) {
    if (p.episode == 4) at_four = read_file(dir / "checkpoint.json");  // written by the trainer
  });

  // Interrupted after 8 episodes, continued in a new trainer from the checkpoint text.
  Trainer first(s, quick_options(2));
  first.train({}, 8);
  EXPECT_EQ(first.episode(), 8);
  Trainer resumed(s, first.checkpoint_json(), "checkpoint.json", 1);
  EXPECT_EQ(resumed.episode(), 8);
  resumed.train();
  EXPECT_EQ(resumed.model_json(), full.model_json());
  EXPECT_EQ(resumed.rewards_csv(), full.rewards_csv());

  // From the periodic checkpoint file written at episode 4.
  ASSERT_FALSE(at_four.empty());
  Trainer from_file(s, at_four, "checkpoint.json", 2);
  EXPECT_EQ(from_file.episode(), 4);
  from_file.train();
  EXPECT_EQ(from_file.model_json(), full.model_json());
}

TEST(Trainer, RefusesBadCheckpoints) {
  const Scenario s = small_line();
  Trainer t(s, quick_options(1, 4));
  t.train();
  const std::string cp = t.checkpoint_json();
  Scenario changed = s;
  changed.headway = 121.0;
  try {
    Trainer r(changed, cp, "cp.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("hashes to"), std::string::npos) << e.what();
  }
  try {
    Trainer r(s, cp.substr(0, cp.size() - 100), "cp.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cp.json: truncated"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Trainer(s, "{\"format\": \"debunch-model\"}", "cp.json"), Error);
  EXPECT_EQ(checkpoint_options(cp, "cp.json").scenario_source, "small-line");
}

TEST(Trainer, WritesModelRewardsAndCheckpoint) {
  const Scenario s = small_line();
  const auto dir = temp_dir("outputs");
  Trainer t(s, quick_options(2, 6));  // 6 episodes: updates of 4 and 2
  int calls = 0;
  int64_t last = 0;
  t.train([&](const TrainProgress& p) {
    ++calls;
    EXPECT_GT(p.episode, last);
    last = p.episode;
    EXPECT_EQ(p.episodes, 6);
    EXPECT_GT(p.steps_per_second, 0.0);
  });
  EXPECT_EQ(calls, 2);
  t.write_outputs(dir);
  const PolicyModel m = load_model(dir / "model.json");
  EXPECT_EQ(m.downstream, 2);
  EXPECT_EQ(m.scenario_name, "small-line");
  EXPECT_EQ(m.scenario_hash, scenario_hash(s));
  EXPECT_EQ(m.seed, 21u);
  EXPECT_EQ(m.episodes, 6);
  EXPECT_NE(m.hyperparameters.find("\"clip_epsilon\":0.2"), std::string::npos) << m.hyperparameters;
  std::istringstream csv(read_file(dir / "rewards.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "episode,mean_reward,min_reward,max_reward");
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 6);
  EXPECT_TRUE(std::filesystem::exists(dir / "checkpoint.json"));
}

// The mean reward per move of each seed 1 ... seeds.
std::vector<double> seed_rewards(const Schedule& schedule, Controller& c, int seeds) {
  const DisturbanceModel dist(schedule);
  Simulation sim(schedule, {2, c.strategies()});
  std::vector<double> out;
  for (int seed = 1; seed <= seeds; ++seed) {
    const Trace trace = dist.sample(static_cast<uint64_t>(seed));
    run(sim, trace, c);
    double total = 0.0;
    int moves = 0;
    for (const VisitRecord& r : sim.records())
      if (r.has_move) {
        total += r.reward;
        ++moves;
      }
    out.push_back(total / moves);
  }
  return out;
}

// A few seconds of training beat no control on the same evaluation seeds. The claim is
// statistical, not a fixed margin of one build's numbers (another compiler or flag set
// trains a slightly different model): over 50 paired seeds the mean improvement exceeds
// three standard errors of the paired differences, which any learner that learned
// something passes and a policy no better than no control fails. The line has no slack, so without control the delays
// (mean about 5 s a move) accumulate along the 6 stations; the policy must spend signal
// priority and cruise speed to stay on schedule.
TEST(Trainer, LearnsToBeatNoControl) {
  Scenario s = small_line();
  s.stations.resize(6, s.stations[0]);
  for (Station& st : s.stations) st.slack = 0.0;
  validate(s, "small-line-no-slack");
  TrainOptions o;
  o.downstream = 2;
  o.episodes = 1200;
  o.workers = 2;
  o.seed = 3;
  o.ppo.episodes_per_update = 16;
  Trainer t(s, o);
  t.train();
  const Schedule schedule(s);
  NoControl none;
  PolicyController drl(t.model());
  const std::vector<double> r_none = seed_rewards(schedule, none, 50);
  const std::vector<double> r_drl = seed_rewards(schedule, drl, 50);
  double mean = 0.0, sq = 0.0;
  for (size_t k = 0; k < r_none.size(); ++k) mean += (r_drl[k] - r_none[k]) / 50;
  for (size_t k = 0; k < r_none.size(); ++k) sq += (r_drl[k] - r_none[k] - mean) * (r_drl[k] - r_none[k] - mean);
  const double standard_error = std::sqrt(sq / 49 / 50);
  EXPECT_GT(mean, 3 * standard_error) << "mean improvement " << mean << ", standard error " << standard_error;
  EXPECT_GT(mean, 0.0);
  // The reward log's last episodes beat its first ones.
  const auto& log = t.rewards();
  double early = 0.0, late = 0.0;
  for (int i = 0; i < 50; ++i) {
    early += log[static_cast<size_t>(i)].mean_reward / 50;
    late += log[log.size() - 1 - static_cast<size_t>(i)].mean_reward / 50;
  }
  EXPECT_GT(late, early);
}

#ifdef DEBUNCH_CLI
// `debunch train` end to end: outputs, exit code 2 with a message on bad flags, and a run
// resumed with --resume ending with the model of an uninterrupted one.
TEST(TrainCli, TrainsResumesAndRefusesBadFlags) {
  const auto dir = temp_dir("cli");
  const std::string cli = DEBUNCH_CLI;
  auto run_cli = [&](const std::string& args) {
    const std::string cmd = cli + " train " + args + " > " + (dir / "stdout.txt").string() + " 2> " +
                            (dir / "stderr.txt").string();
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  const std::string common = " --episodes 64 --workers 2 --hidden 16,16 --seed 5";
  ASSERT_EQ(run_cli(common + " --out " + (dir / "full").string()), 0) << read_file(dir / "stderr.txt");
  const PolicyModel m = load_model(dir / "full" / "model.json");
  EXPECT_EQ(m.downstream, 5);
  EXPECT_EQ(m.scenario_name, "beijing-line-16-train");
  EXPECT_EQ(m.episodes, 64);
  EXPECT_TRUE(std::filesystem::exists(dir / "full" / "rewards.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir / "full" / "checkpoint.json"));

  const std::string half = " --episodes 32 --workers 1 --hidden 16,16 --seed 5 --out " + (dir / "half").string();
  ASSERT_EQ(run_cli(half), 0) << read_file(dir / "stderr.txt");
  ASSERT_EQ(run_cli("--resume " + (dir / "half").string() + " --episodes 64"), 0) << read_file(dir / "stderr.txt");
  EXPECT_EQ(read_file(dir / "half" / "model.json"), read_file(dir / "full" / "model.json"));
  EXPECT_EQ(read_file(dir / "half" / "rewards.csv"), read_file(dir / "full" / "rewards.csv"));

  EXPECT_EQ(run_cli("--strategies hold,brake --out " + (dir / "bad").string()), 2);
  EXPECT_NE(read_file(dir / "stderr.txt").find("debunch: --strategies: unknown strategy 'brake'"), std::string::npos);
  EXPECT_EQ(run_cli("--resume " + (dir / "half").string() + " --seed 9"), 2);
  EXPECT_NE(read_file(dir / "stderr.txt").find("--seed cannot be combined with --resume"), std::string::npos);
  EXPECT_EQ(run_cli("--resume " + (dir / "nowhere").string()), 2);
  EXPECT_NE(read_file(dir / "stderr.txt").find("checkpoint.json"), std::string::npos);
}
#endif

}  // namespace
}  // namespace debunch
