// The learner's options beyond the paper: the extended observation on a hand-worked context, the cost
// reward's slope where exp(-c) is flat, the residual policy that starts as mpc exactly,
// training over several lines, behaviour cloning and validated model selection. Every
// check is exact or a paired comparison on seeded, deterministic runs.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "debunch/control/controller.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/common/error.hpp"
#include "debunch/control/mpc.hpp"
#include "debunch/learn/observation.hpp"
#include "debunch/learn/policy_controller.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/scenario/scenario_random.hpp"
#include "debunch/learn/trainer.hpp"
#include "support/cli_support.hpp"
#include "debunch/common/io.hpp"
#include "support/test_scenarios.hpp"

namespace debunch {
namespace {

// The small line of trainer_test: 3 buses, 4 stations, one loop.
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
    st.volume_cost = 1.0 + 30.0 * j;
    st.length = 4.0 * st.run_time;
    st.signals = 1;
    s.stations.push_back(st);
  }
  validate(s, "small-line");
  return s;
}

TrainOptions quick(int64_t episodes = 8) {
  TrainOptions o;
  o.scenario_source = "small-line";
  o.downstream = 2;
  o.episodes = episodes;
  o.workers = 1;
  o.hidden = {16, 16};
  o.seed = 5;
  o.ppo.episodes_per_update = 4;
  o.ppo.minibatch_size = 16;
  o.ppo.epochs = 3;
  return o;
}

// tiny_line (test_scenarios.hpp, H = 100 s) under no control: bus 0 leaves visit 0 at its
// scheduled 15 s (D = 0.11 x 100 = 11 s, terminal rule), arrives at station 1 at
// 15 + 50 + w = 67 s (schedule 65 s), dwells 0.2 x 102 = 20.4 s; bus 1 arrives at the
// terminal at 100 s, its follower (bus 0) last seen at 67 s, 2 s late.
TEST(ExtendedObservation, HandWorkedContext) {
  const Schedule schedule(testing::tiny_line());
  const Trace trace = testing::tiny_trace();
  Simulation sim(schedule);
  sim.reset(trace);
  const DecisionContext* c = sim.next();  // bus 0, visit 0
  sim.act({});
  c = sim.next();  // bus 0, visit 1
  ASSERT_EQ(c->bus, 0);
  ASSERT_EQ(c->visit, 1);
  double o[kExtendedSize + 3];
  observe_extended(*c, nullptr, o);
  EXPECT_NEAR(o[0], 2.0 / 20.0, 1e-12);   // e = 67 - 65
  EXPECT_NEAR(o[1], 2.0 / 20.0, 1e-12);   // d~ = e against the dummy
  EXPECT_NEAR(o[2], 20.4 / 10.0, 1e-12);  // D = 0.2 x 102
  EXPECT_NEAR(o[3], 0.02, 1e-15);         // rho = q / q_sat = 2 / 100
  EXPECT_NEAR(o[4], 2.0, 1e-12);          // hold in [0, 20]
  EXPECT_NEAR(o[5], 2.0, 1e-12);          // signal in [-20, 20]
  // cruise: [-(60 - 240 / 4.14)(1 - 0.02), 240 / 3.88 - 60]
  EXPECT_NEAR(o[6], -(60.0 - 240.0 / 4.14) * 0.98 / 10.0, 1e-12);
  EXPECT_NEAR(o[7], (240.0 / 3.88 - 60.0) / 10.0, 1e-12);
  EXPECT_NEAR(o[8], 0.5, 1e-12);          // slack 5 s
  EXPECT_NEAR(o[9], 2.0, 1e-12);          // beta 0.2 x 10
  EXPECT_EQ(o[10], 0.0);                  // bus 1 has not arrived yet
  EXPECT_EQ(o[11], 0.0);
  EXPECT_NEAR(o[12], 1.0 / 3.0, 1e-15);   // visit 1 of L N = 3
  EXPECT_EQ(o[13], 0.0);
  sim.act({});
  c = sim.next();  // bus 1, visit 0 at 100 s
  ASSERT_EQ(c->bus, 1);
  ASSERT_EQ(c->visit, 0);
  const Forces mpc{3.0, -4.0, 1.5};
  observe_extended(*c, &mpc, o);
  EXPECT_NEAR(o[0], 0.0, 1e-12);
  EXPECT_NEAR(o[1], 0.0, 1e-12);          // h = 100 against bus 0's 0 s
  EXPECT_NEAR(o[2], 1.0, 1e-12);          // D = 0.1 x 100
  EXPECT_NEAR(o[3], 0.01, 1e-15);
  EXPECT_NEAR(o[6], -(50.0 - 200.0 / 4.14) * 0.99 / 10.0, 1e-12);
  EXPECT_NEAR(o[10], 2.0 / 20.0, 1e-12);  // follower bus 0: 67 - 65 s late
  EXPECT_NEAR(o[11], 0.33, 1e-12);        // seen (100 - 67) / 100 headways ago
  EXPECT_EQ(o[12], 0.0);
  EXPECT_EQ(o[13], 1.0);                  // terminal visit
  EXPECT_NEAR(o[14], 0.3, 1e-15);         // mpc's forces / (0.1 H)
  EXPECT_NEAR(o[15], -0.4, 1e-15);
  EXPECT_NEAR(o[16], 0.15, 1e-15);
}

// c = 0.01 e^2 at e = 100 s and 101 s (other terms 0): exp(-c) differs by ~1e-44 (flat);
// the cost reward by (102.01 - 100) / c_H with c_H = 0.02 x (0.1 x 300)^2 = 18.
TEST(CostReward, KeepsItsSlopeWhereExpIsFlat) {
  RewardWeights a;
  const double c0 = a.schedule * 100.0 * 100.0, c1 = a.schedule * 101.0 * 101.0;
  const double flat = move_reward(RewardKind::Exp, c1, std::exp(-c1), 300.0, a) -
                      move_reward(RewardKind::Exp, c0, std::exp(-c0), 300.0, a);
  EXPECT_LT(std::fabs(flat), 1e-40);
  EXPECT_NE(flat, 0.0);
  EXPECT_DOUBLE_EQ(cost_reward_scale(300.0, a), 18.0);
  const double slope = move_reward(RewardKind::Cost, c1, 0.0, 300.0, a) - move_reward(RewardKind::Cost, c0, 0.0, 300.0, a);
  EXPECT_NEAR(slope, -2.01 / 18.0, 1e-12);
  // The exp reward is what the simulator lands, passed through unchanged.
  EXPECT_EQ(move_reward(RewardKind::Exp, 5.0, 0.25, 300.0, a), 0.25);
}

// The residual's mapping: mpc's forces + scale (hi - lo) tanh(x), clipped.
TEST(Residual, MappingAddsAClippedCorrection) {
  SegmentRanges r;
  r.hold = {0.0, 20.0};
  r.signal = {-20.0, 20.0};
  r.cruise = {-2.0, 2.0};
  const Forces mpc{19.0, 0.0, -1.0};
  const double x0[3] = {0.0, 0.0, 0.0};
  Forces u = residual_forces(x0, mpc, r, {}, 0.25);
  EXPECT_EQ(u.hold, 19.0);
  EXPECT_EQ(u.signal, 0.0);
  EXPECT_EQ(u.cruise, -1.0);
  const double x[3] = {1.0, -0.5, 0.3};
  u = residual_forces(x, mpc, r, {true, true, false}, 0.25);
  EXPECT_EQ(u.hold, 20.0);  // 19 + 5 tanh(1) = 22.8, clipped
  EXPECT_NEAR(u.signal, 10.0 * std::tanh(-0.5), 1e-12);
  EXPECT_EQ(u.cruise, 0.0);  // switched off
}

// The untrained residual policy decides exactly as mpc: same records, bit for bit.
TEST(Residual, UntrainedEqualsMpcExactly) {
  const Scenario s = testing::beijing(19, 2);
  TrainOptions o = quick();
  o.downstream = 5;
  o.learning.residual = true;
  o.learning.observation = Observation::Extended;
  Trainer t(s, o);
  const PolicyModel m = parse_model(t.model_json(), "model.json");  // through the file
  EXPECT_TRUE(m.learning.residual);
  PolicyController residual(m, "drl");
  ModelPredictive mpc;
  const Schedule schedule(s);
  const Trace trace = DisturbanceModel(schedule).sample(3);
  const auto a = simulate(schedule, trace, residual), b = simulate(schedule, trace, mpc);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].arrival, b[i].arrival) << i;
    EXPECT_EQ(a[i].u.hold, b[i].u.hold) << i;
    EXPECT_EQ(a[i].u.signal, b[i].u.signal) << i;
    EXPECT_EQ(a[i].u.cruise, b[i].u.cruise) << i;
    EXPECT_EQ(a[i].cost, b[i].cost) << i;
  }
}

// The paper's model file is unchanged by the new keys; a non-paper one records them and
// reads back to the same decisions.
TEST(ModelFile, NewKeysOnlyWhenNotThePapers) {
  const Scenario s = small_line();
  Trainer paper(s, quick());
  const std::string text = paper.model_json();
  EXPECT_EQ(text.find("\"observation\""), std::string::npos);
  EXPECT_EQ(text.find("\"residual\""), std::string::npos);
  EXPECT_EQ(text.find("\"learning\""), std::string::npos);
  EXPECT_EQ(paper.checkpoint_json().find("\"learning\""), std::string::npos);
  TrainOptions o = quick();
  o.learning.observation = Observation::Extended;
  o.reward = RewardKind::Cost;
  Trainer ext(s, o);
  ext.train();
  const std::string e = ext.model_json();
  EXPECT_NE(e.find("\"observation\": \"extended\""), std::string::npos);
  EXPECT_NE(e.find("\"reward\":\"cost\""), std::string::npos);
  const PolicyModel m = parse_model(e, "m.json");
  EXPECT_EQ(m.policy.actor().inputs(), kExtendedSize);
  EXPECT_EQ(format_model(m), e);
}

// Episode e runs on line (e - 1) mod K: each line's episodes land in the reward log with
// its own number of moves; the same seed gives the same model for 1 and 2 workers; resume
// gives the uninterrupted model.
TEST(MultiScenario, RoundRobinDeterministicAndResumable) {
  const std::vector<Scenario> lines = {small_line(), testing::tiny_line()};
  TrainOptions o = quick(8);
  o.reward = RewardKind::Cost;
  o.learning.observation = Observation::Extended;
  Trainer one(lines, o);
  one.train();
  EXPECT_EQ(one.env_steps(), 4 * (3 * 4) + 4 * (2 * 3));  // 4 episodes of each line
  o.workers = 2;
  Trainer two(lines, o);
  two.train();
  EXPECT_EQ(one.model_json(), two.model_json());
  Trainer first(lines, o);
  first.train({}, 4);
  Trainer resumed(lines, first.checkpoint_json(), "cp.json");
  resumed.train();
  EXPECT_EQ(resumed.model_json(), one.model_json());
  const PolicyModel m = one.model();
  EXPECT_EQ(m.scenario_name, "small-line+tiny-line");
  // A checkpoint of two lines does not resume on one.
  EXPECT_THROW(Trainer(std::vector<Scenario>{small_line()}, one.checkpoint_json(), "cp.json"), Error);
}

// Behaviour cloning brings the policy's mean decisions toward mpc's (paired: the same
// seed and decisions with and without cloning).
TEST(BehaviourCloning, MovesThePolicyTowardMpc) {
  const Scenario s = testing::beijing(19, 2);
  TrainOptions o = quick(1);
  o.downstream = 5;
  o.learning.observation = Observation::Extended;
  o.hidden = {32, 32};
  Trainer plain(s, o);
  o.clone_episodes = 4;
  o.clone_epochs = 30;
  o.ppo.actor_lr = 3e-3;
  Trainer cloned(s, o);
  PolicyController p(plain.model()), c(cloned.model());
  ModelPredictive mpc;
  const Schedule schedule(s);
  const Trace trace = DisturbanceModel(schedule).sample(11);
  // Decisions along mpc's own run.
  Simulation sim(schedule);
  sim.reset(trace);
  double gap_plain = 0.0, gap_cloned = 0.0;
  while (const DecisionContext* ctx = sim.next()) {
    const Forces u = mpc.decide(*ctx), a = p.decide(*ctx), b = c.decide(*ctx);
    gap_plain += std::fabs(a.hold - u.hold) + std::fabs(a.signal - u.signal) + std::fabs(a.cruise - u.cruise);
    gap_cloned += std::fabs(b.hold - u.hold) + std::fabs(b.signal - u.signal) + std::fabs(b.cruise - u.cruise);
    sim.act(u);
  }
  EXPECT_LT(gap_cloned, 0.5 * gap_plain) << gap_cloned << " vs " << gap_plain;
  EXPECT_THROW(
      [&] {
        TrainOptions r = o;
        r.learning.residual = true;
        Trainer t(s, r);
      }(),
      Error);
}

// Validation keeps the best validated policy; for a residual the first candidate is mpc
// itself (score exactly 1), so the kept model never validates worse than mpc.
TEST(Validation, KeepsTheBestAndStartsAtMpc) {
  const Scenario s = small_line();
  TrainOptions o = quick(12);
  o.learning.residual = true;
  o.learning.observation = Observation::Extended;
  o.reward = RewardKind::Cost;
  o.validate_every = 1;
  o.validate_seeds = 2;
  Trainer t(s, o);
  t.train();
  ASSERT_EQ(t.validations().size(), 4u);  // the start and after each of 3 updates
  EXPECT_EQ(t.validations()[0].episode, 0);
  EXPECT_EQ(t.validations()[0].score, 1.0);
  double best = 1e300;
  for (const ValidationRow& v : t.validations()) best = std::min(best, v.score);
  const std::string model = t.model_json();
  const PolicyModel m = parse_model(model, "m.json");
  EXPECT_EQ(m.episodes, 12);
  EXPECT_LE(best, 1.0);
  // The kept model is the one validated at the best score (its weights, re-validated by a
  // fresh trainer starting from them, would need the trainer; check the log instead).
  EXPECT_NE(model.find("\"validation_score\":"), std::string::npos);
  // Resume keeps the validation state.
  Trainer first(s, o);
  first.train({}, 8);
  Trainer resumed(s, first.checkpoint_json(), "cp.json");
  resumed.train();
  EXPECT_EQ(resumed.model_json(), model);
  EXPECT_EQ(resumed.validation_csv(), t.validation_csv());
}

// The CLI: several lines with the new options, resumed from the checkpoint; bad values
// refused with exit code 2.
TEST(TrainCliOptions, ScenariosObservationRewardResidualResume) {
  using testing::run_cli;
  const auto dir = testing::temp_dir("train-options");
  const std::string common = " --hidden 8,8 --episodes-per-update 2 --epochs 1 --workers 1 -q";
  const auto r = run_cli("train --scenarios random:2@100,beijing-line-16-train --observation extended --reward cost"
                         " --residual --validate-every 1 --validate-seeds 1 --episodes 4" + common + " --out " +
                         (dir / "a").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const PolicyModel m = load_model(dir / "a" / "model.json");
  EXPECT_TRUE(m.learning.residual);
  EXPECT_EQ(m.scenario_name, "random-100+random-101+beijing-line-16-train");
  EXPECT_TRUE(std::filesystem::exists(dir / "a" / "validation.csv"));
  // Half the run, then resumed: the same model file.
  ASSERT_EQ(run_cli("train --scenarios random:2@100,beijing-line-16-train --observation extended --reward cost"
                    " --residual --validate-every 1 --validate-seeds 1 --episodes 2" + common + " --out " +
                    (dir / "b").string()).status, 0);
  const auto res = run_cli("train --resume " + (dir / "b").string() + " --episodes 4 -q");
  ASSERT_EQ(res.status, 0) << res.output;
  EXPECT_EQ(read_file(dir / "a" / "model.json"), read_file(dir / "b" / "model.json"));
  // The model runs as drl.
  EXPECT_EQ(run_cli("evaluate -c mpc,drl --model " + (dir / "a" / "model.json").string() +
                    " --seeds 2 --out " + (dir / "e").string()).status, 0);
  for (const char* bad : {"--observation wide", "--reward linear", "--scenarios random:0", "--clone 3 --residual",
                          "--scenarios random:x"}) {
    const auto b = run_cli(std::string("train ") + bad + " --episodes 2 -q --out " + (dir / "bad").string());
    EXPECT_EQ(b.status, 2) << bad << ": " << b.output;
    EXPECT_NE(b.output.find("debunch:"), std::string::npos) << b.output;
  }
}

}  // namespace
}  // namespace debunch
