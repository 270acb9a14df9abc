// Evolution strategies for the residual policy (src/learn/es.cpp): the gradient estimate on a
// quadratic with a closed-form gradient, centered ranks by hand, common random numbers
// (a perturbation that cannot change a decision scores exactly as mpc, for both signs),
// determinism over workers, resume, a small learning run, and the CLI.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "support/cli_support.hpp"
#include "debunch/common/error.hpp"
#include "debunch/learn/es.hpp"
#include "debunch/common/io.hpp"
#include "debunch/learn/policy_controller.hpp"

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

Scenario other_line() {
  Scenario s = small_line();
  s.name = "other-line";
  s.buses = 4;
  s.stations[1].run_time = 140.0;
  s.stations[1].length = 560.0;
  s.stations[2].volume_cost = 90.0;
  validate(s, "other-line");
  return s;
}

TrainOptions residual_options() {
  TrainOptions o;
  o.scenario_source = "small-line";
  o.downstream = 2;
  o.workers = 1;
  o.hidden = {8};
  o.seed = 7;
  o.learning.residual = true;
  o.learning.observation = Observation::Extended;
  o.validate_every = 1;
  o.validate_seeds = 2;
  return o;
}

EsSettings small_es(int64_t updates) {
  EsSettings e;
  e.updates = updates;
  e.directions = 3;
  e.seeds = 2;
  e.sigma = 0.1;
  e.learning_rate = 0.05;
  return e;
}

// f(theta) = 1/2 sum a_i theta_i^2 + b . theta, gradient a .* theta + b. For a quadratic
// the antithetic difference is exact: (f(t + s e) - f(t - s e)) / (2 s) = grad . e.
double quadratic(const Eigen::VectorXd& a, const Eigen::VectorXd& b, const Eigen::VectorXd& t) {
  return 0.5 * (a.array() * t.array().square()).sum() + b.dot(t);
}

TEST(EsGradient, QuadraticKnownAnswer) {
  const Eigen::VectorXd a = (Eigen::VectorXd(4) << 1.0, 2.0, 3.0, 4.0).finished();
  const Eigen::VectorXd b = (Eigen::VectorXd(4) << 0.5, -1.0, 0.25, 2.0).finished();
  const Eigen::VectorXd t = (Eigen::VectorXd(4) << 0.3, -0.2, 1.0, 0.0).finished();
  const Eigen::VectorXd grad = (a.array() * t.array()).matrix() + b;  // (0.8, -1.4, 3.25, 2)
  const std::vector<bool> frozen = {false, false, true, false};      // entry 2 never moves
  const double sigma = 0.3;
  const int p = 5;
  const Eigen::MatrixXd e = es_directions(11, 3, p, frozen);
  Eigen::VectorXd plus(p), minus(p);
  for (int k = 0; k < p; ++k) {
    plus(k) = quadratic(a, b, t + sigma * e.col(k));
    minus(k) = quadratic(a, b, t - sigma * e.col(k));
  }
  const Eigen::VectorXd g = es_gradient(e, plus, minus, sigma, false);
  // Independently: (1/P) sum_p (grad . e_p) e_p.
  Eigen::VectorXd expected = Eigen::VectorXd::Zero(4);
  for (int k = 0; k < p; ++k) expected += grad.dot(e.col(k)) * e.col(k) / p;
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(g(i), expected(i), 1e-12 * (1.0 + std::abs(expected(i)))) << i;
  EXPECT_EQ(g(2), 0.0);
  EXPECT_EQ(e.row(2).norm(), 0.0);

  // With many directions the estimate is the gradient itself (E[e e^T] = I): the
  // directions are seeded, so this is one fixed check, whose error bound is about
  // 4 standard errors (|grad| / sqrt(P) per entry).
  const int many = 40000;
  const Eigen::MatrixXd e2 = es_directions(11, 4, many, {false, false, false, false});
  Eigen::VectorXd p2(many), m2(many);
  for (int k = 0; k < many; ++k) {
    p2(k) = quadratic(a, b, t + sigma * e2.col(k));
    m2(k) = quadratic(a, b, t - sigma * e2.col(k));
  }
  const Eigen::VectorXd g2 = es_gradient(e2, p2, m2, sigma, false);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(g2(i), grad(i), 4.0 * grad.norm() / std::sqrt(many)) << i;
}

TEST(EsGradient, AdamOnTheEstimateFindsTheMinimum) {
  const Eigen::VectorXd a = (Eigen::VectorXd(3) << 1.0, 4.0, 9.0).finished();
  const Eigen::VectorXd b = (Eigen::VectorXd(3) << -1.0, 2.0, -3.0).finished();
  const Eigen::VectorXd minimum = (-b.array() / a.array()).matrix();  // (1, -0.5, 1/3)
  Eigen::VectorXd t = Eigen::VectorXd::Zero(3);
  Adam adam(3, AdamConfig{0.02, 0.9, 0.999, 1e-8, 0.0});
  for (int u = 1; u <= 1500; ++u) {
    const Eigen::MatrixXd e = es_directions(5, u, 4, {false, false, false});
    Eigen::VectorXd plus(4), minus(4);
    for (int k = 0; k < 4; ++k) {
      plus(k) = quadratic(a, b, t + 0.1 * e.col(k));
      minus(k) = quadratic(a, b, t - 0.1 * e.col(k));
    }
    adam.step(t, es_gradient(e, plus, minus, 0.1, false));
  }
  // Adam's steps near the optimum are about lr = 0.02 per entry.
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(t(i), minimum(i), 0.05) << i;
}

TEST(EsGradient, CenteredRanksByHand) {
  const Eigen::VectorXd s = (Eigen::VectorXd(4) << 3.0, 1.0, 2.0, 1.0).finished();
  const Eigen::VectorXd u = centered_ranks(s);  // order: 1 (idx 1), 1 (idx 3), 2, 3
  EXPECT_DOUBLE_EQ(u(1), -0.5);
  EXPECT_DOUBLE_EQ(u(3), -0.5 + 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(u(2), -0.5 + 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(u(0), 0.5);
  // Ranked, the gradient only depends on the order of the scores.
  const Eigen::MatrixXd e = es_directions(1, 1, 2, {false, false});
  const Eigen::VectorXd g1 = es_gradient(e, Eigen::Vector2d(3.0, 1.0), Eigen::Vector2d(2.0, 1.5), 0.5, true);
  const Eigen::VectorXd g2 = es_gradient(e, Eigen::Vector2d(300.0, 1.0), Eigen::Vector2d(20.0, 1.5), 0.5, true);
  EXPECT_EQ(g1, g2);
}

// The three ways lines' ratios combine (es.hpp), on ratios worked by hand.
TEST(EsScore, MeanMaxAndHingeByHand) {
  const std::vector<double> r = {0.9, 1.01, 1.0};
  EXPECT_NEAR(es_combine(EsScore::Mean, r, 10.0, 0.0), 2.91 / 3.0, 1e-15);
  EXPECT_EQ(es_combine(EsScore::Max, r, 10.0, 0.0), 1.01);
  // Only the line above 1 pays: (0.9 + 1.01 + 1.0 + 10 x 0.01) / 3 = 3.01 / 3.
  EXPECT_NEAR(es_combine(EsScore::Hinge, r, 10.0, 0.0), 3.01 / 3.0, 1e-15);
  // Margin 0.005: the hinge starts at 0.995, so 1.01 pays 0.015 and 1.0 pays 0.005.
  EXPECT_NEAR(es_combine(EsScore::Hinge, r, 10.0, 0.005), (2.91 + 10.0 * 0.02) / 3.0, 1e-15);
  // Weight 0 is the mean; lines all below 1 - m pay nothing.
  EXPECT_EQ(es_combine(EsScore::Hinge, r, 0.0, 0.0), es_combine(EsScore::Mean, r, 10.0, 0.0));
  EXPECT_NEAR(es_combine(EsScore::Hinge, {0.95, 0.97}, 100.0, 0.02), 0.96, 1e-15);
  // The gradient the hinge gives where the mean trades lines: moving line 2 from 1.01 to
  // 1.00 at the cost of line 1 from 0.9 to 0.915 lowers the hinge score, not the mean.
  const std::vector<double> traded = {0.915, 1.0, 1.0};
  EXPECT_GT(es_combine(EsScore::Mean, traded, 10.0, 0.0), es_combine(EsScore::Mean, r, 10.0, 0.0));
  EXPECT_LT(es_combine(EsScore::Hinge, traded, 10.0, 0.0), es_combine(EsScore::Hinge, r, 10.0, 0.0));
  EXPECT_EQ(parse_es_score("hinge", "x"), EsScore::Hinge);
  EXPECT_EQ(es_score_name(EsScore::Max), "max");
  EXPECT_THROW(parse_es_score("median", "--es-objective"), Error);
}

TEST(EsCommonRandomNumbers, PerturbationsThatChangeNoDecisionScoreAsMpc) {
  EsTrainer t({small_line(), other_line()}, residual_options(), small_es(2));
  const Eigen::VectorXd theta0 = t.theta();
  // theta_0 is mpc: J = 1 exactly on any update's draws (cost / mpc's cost on the same draws).
  EXPECT_EQ(t.score(theta0, 1), 1.0);
  EXPECT_EQ(t.score(theta0, 9), 1.0);
  EXPECT_EQ(t.validations().at(0).score, 1.0);
  // theta +- 0 eps: the same scores, twice over.
  Eigen::VectorXd theta = theta0;
  const Eigen::MatrixXd e = es_directions(3, 1, 1, std::vector<bool>(static_cast<size_t>(theta0.size()), false));
  theta += 0.3 * e.col(0);  // a policy that does change decisions
  const double once = t.score(theta, 1);
  EXPECT_EQ(t.score(theta + 0.0 * e.col(0), 1), once);
  EXPECT_EQ(t.score(theta - 0.0 * e.col(0), 1), once);
  EXPECT_NE(once, 1.0);
  EXPECT_NE(t.score(theta, 2), once);  // another update: other draws
  // Trained on the worst line (--es-objective max): mpc still scores 1, and the largest of
  // the two lines' ratios is at least their mean on the same draws.
  EsSettings worst = small_es(2);
  worst.objective = EsScore::Max;
  EsTrainer tm({small_line(), other_line()}, residual_options(), worst);
  EXPECT_EQ(tm.score(theta0, 1), 1.0);
  EXPECT_GE(tm.score(theta, 1), once);
  // The hinge score (--es-objective hinge, w = 10, m = 0.01): mpc scores 1 + w m, and a
  // policy never scores below its mean on the same draws.
  EsSettings hinge = small_es(2);
  hinge.objective = EsScore::Hinge;
  hinge.hinge_margin = 0.01;
  EsTrainer th({small_line(), other_line()}, residual_options(), hinge);
  EXPECT_NEAR(th.score(theta0, 1), 1.1, 1e-12);
  EXPECT_GE(th.score(theta, 1), once);
  // With the output layer at 0, moving only the hidden layer changes no decision: both
  // signs score exactly as mpc on the shared draws, so J+ - J- = 0, no noise left.
  Eigen::VectorXd hidden_only = 0.5 * e.col(0);
  const PolicyModel m = parse_model(t.model_json(), "m");
  const Mlp& actor = m.policy.actor();
  hidden_only.tail(hidden_only.size() - actor.weight_offset(actor.layers() - 1)).setZero();
  EXPECT_EQ(t.score(theta0 + hidden_only, 1), 1.0);
  EXPECT_EQ(t.score(theta0 - hidden_only, 1), 1.0);
}

TEST(EsTrainer, SameModelForAnyWorkersAndAfterResume) {
  const std::vector<Scenario> lines = {small_line(), other_line()};
  TrainOptions o = residual_options();
  EsTrainer one(lines, o, small_es(4));
  one.train();
  o.workers = 2;
  EsTrainer two(lines, o, small_es(4));
  two.train();
  EXPECT_EQ(one.model_json(), two.model_json());
  EXPECT_EQ(one.log_csv(), two.log_csv());
  // Stopped after 2 updates, resumed from the checkpoint text (with another worker count).
  EsTrainer first(lines, residual_options(), small_es(4));
  first.train({}, 2);
  EXPECT_EQ(first.update(), 2);
  EsTrainer resumed(lines, first.checkpoint_json(), "cp.json", 2);
  resumed.train();
  EXPECT_EQ(resumed.model_json(), one.model_json());
  EXPECT_EQ(resumed.log_csv(), one.log_csv());
  EXPECT_EQ(resumed.validation_csv(), one.validation_csv());
  // A hinge run resumes exactly too, and records its hinge settings.
  EsSettings hinge = small_es(3);
  hinge.objective = EsScore::Hinge;
  hinge.validate = EsScore::Hinge;
  hinge.hinge_weight = 4.0;
  hinge.hinge_margin = 0.002;
  EsTrainer whole(lines, residual_options(), hinge);
  whole.train();
  EsTrainer part(lines, residual_options(), hinge);
  part.train({}, 1);
  EsTrainer rest(lines, part.checkpoint_json(), "cp.json");
  EXPECT_EQ(rest.settings().objective, EsScore::Hinge);
  EXPECT_EQ(rest.settings().hinge_weight, 4.0);
  rest.train();
  EXPECT_EQ(rest.model_json(), whole.model_json());
  EXPECT_NE(whole.model_json().find("\"hinge_weight\":4.0"), std::string::npos);
  EXPECT_EQ(one.model_json().find("hinge"), std::string::npos);  // recorded only when used
  // A damaged checkpoint: an unknown score, or a hinge without its weight, names the entry.
  const std::string cp = part.checkpoint_json();
  const auto edited = [&](const std::string& from, const std::string& to) {
    return testing::replaced_once(cp, from, to);
  };
  for (const auto& [text, key] : {std::pair{edited("\"objective\":\"hinge\"", "\"objective\":\"median\""), "es.objective"},
                                  std::pair{edited("\"hinge_weight\":4.0,", ""), "hinge_weight"}}) {
    try {
      EsTrainer broken(lines, text, "cp.json");
      ADD_FAILURE() << "accepted a checkpoint without a valid " << key;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("cp.json"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
  EsSettings bad = hinge;
  bad.hinge_margin = 1.0;
  EXPECT_THROW(EsTrainer(lines, residual_options(), bad), Error);
  // The checkpoint refuses other lines.
  EXPECT_THROW(EsTrainer({small_line()}, first.checkpoint_json(), "cp.json"), Error);
  // A non-residual run is refused.
  TrainOptions plain = residual_options();
  plain.learning.residual = false;
  EXPECT_THROW(EsTrainer({small_line()}, plain, small_es(1)), Error);
}

// A few updates on one line: the kept model validates at most as mpc (theta_0 = mpc is
// the first candidate, score 1) and its recorded score is what re-validating its weights
// gives; below 1 exactly when a later update was kept.
TEST(EsTrainer, SmallLearningRunNeverValidatesWorseThanMpc) {
  EsSettings es = small_es(6);
  es.directions = 4;
  EsTrainer t({small_line()}, residual_options(), es);
  t.train();
  ASSERT_EQ(t.validations().size(), 7u);
  EXPECT_EQ(t.validations()[0].score, 1.0);
  double best = 1e300;
  int64_t best_update = -1;
  for (const ValidationRow& v : t.validations())
    if (v.score < best) best = v.score, best_update = v.episode;
  EXPECT_LE(best, 1.0);
  const PolicyModel m = parse_model(t.model_json(), "m.json");
  EXPECT_EQ(t.validation_score(m.policy.actor().parameters()), best);
  EXPECT_EQ(best < 1.0, best_update > 0);
  EXPECT_NE(m.hyperparameters.find("\"algorithm\":\"es\""), std::string::npos);
  EXPECT_NE(m.hyperparameters.find("\"validation_score\":"), std::string::npos);
  // The model runs as a controller (a residual on mpc) and decides within the ranges.
  PolicyController c(m);
  EXPECT_TRUE(c.model().learning.residual);
}

TEST(EsTrainer, CorrectionOnChosenForcesOnly) {
  EsSettings es = small_es(3);
  es.forces = parse_strategies("signal");
  TrainOptions o = residual_options();
  o.validate_every = 0;  // keep the last theta (moved by every update)
  EsTrainer t({small_line()}, o, es);
  t.train();
  const PolicyModel m = parse_model(t.model_json(), "m.json");
  const Mlp& actor = m.policy.actor();
  const int last = actor.layers() - 1;
  EXPECT_EQ(actor.weight(last).row(0).norm(), 0.0);  // hold: mpc's
  EXPECT_EQ(actor.weight(last).row(2).norm(), 0.0);  // cruise: mpc's
  EXPECT_EQ(actor.bias(last)(0), 0.0);
  EXPECT_EQ(actor.bias(last)(2), 0.0);
  EXPECT_GT(actor.weight(last).row(1).norm(), 0.0);  // signal: learned
}

TEST(EsCli, TrainResumeAndBadInput) {
  using testing::run_cli;
  const auto dir = testing::temp_dir("train-es");
  const std::string common =
      " --algorithm es --scenarios random:1@100 --residual --observation extended --hidden none --es-directions 2"
      " --es-seeds 1 --validate-every 1 --validate-seeds 1 --workers 1 -q";
  const auto r = run_cli("train" + common + " --es-updates 2 --out " + (dir / "a").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const PolicyModel m = load_model(dir / "a" / "model.json");
  EXPECT_TRUE(m.learning.residual);
  EXPECT_EQ(m.scenario_name, "random-100");
  EXPECT_EQ(m.policy.actor().sizes(), (std::vector<int>{kExtendedSize + kResidualInputs, 3}));  // --hidden none: linear
  for (const char* f : {"es.csv", "validation.csv", "checkpoint.json"}) EXPECT_TRUE(std::filesystem::exists(dir / "a" / f)) << f;
  EXPECT_EQ(read_file(dir / "a" / "es.csv").rfind("update,episodes,mean_score,gradient_norm\n1,", 0), 0u);
  // One update, then resumed to two: the same model file.
  ASSERT_EQ(run_cli("train" + common + " --es-updates 1 --out " + (dir / "b").string()).status, 0);
  const auto res = run_cli("train --resume " + (dir / "b").string() + " --es-updates 2 -q");
  ASSERT_EQ(res.status, 0) << res.output;
  EXPECT_EQ(read_file(dir / "a" / "model.json"), read_file(dir / "b" / "model.json"));
  EXPECT_EQ(run_cli("evaluate -c mpc,drl --model " + (dir / "a" / "model.json").string() + " --seeds 1 --out " +
                    (dir / "e").string())
                .status,
            0);
  // --preset robust trains with ES on its recipe (es.hpp robust_es_settings), any flag
  // given beside it wins; with --algorithm ppo it is the PPO residual recipe.
  const std::string small = " --scenarios random:1@100 --validate-seeds 1 --workers 1 -q";
  ASSERT_EQ(run_cli("train --preset robust --es-updates 1 --es-directions 1 --es-seeds 1" + small + " --out " +
                    (dir / "robust").string())
                .status,
            0);
  const PolicyModel robust = load_model(dir / "robust" / "model.json");
  EXPECT_EQ(robust.policy.actor().sizes(), (std::vector<int>{kExtendedSize + kResidualInputs, 3}));
  EXPECT_EQ(robust.learning.residual_gate, ResidualGate::Volume);
  EXPECT_EQ(robust.learning.residual_gate_threshold, 0.05);
  for (const char* key : {"\"algorithm\":\"es\"", "\"objective\":\"hinge\"", "\"validate\":\"hinge\"",
                          "\"hinge_weight\":10.0", "\"hinge_margin\":0.002", "\"sigma\":0.01", "\"directions\":1,"})
    EXPECT_NE(robust.hyperparameters.find(key), std::string::npos) << key << " in " << robust.hyperparameters;
  ASSERT_EQ(run_cli("train --preset robust --algorithm ppo --episodes 2" + small + " --out " + (dir / "ppo").string())
                .status,
            0);
  const PolicyModel ppo = load_model(dir / "ppo" / "model.json");
  EXPECT_EQ(ppo.policy.actor().sizes(), (std::vector<int>{kExtendedSize + kResidualInputs, 32, 32, 3}));
  EXPECT_EQ(ppo.learning.residual_gate, ResidualGate::None);
  EXPECT_EQ(ppo.hyperparameters.find("\"algorithm\":\"es\""), std::string::npos);
  for (const std::string& bad :
       {std::string("--algorithm es --es-updates 1"), std::string("--preset robust --episodes 3"), std::string("--es-sigma 0.1 --episodes 2"),
        std::string("--algorithm es --residual --episodes 3"), std::string("--algorithm ga"),
        std::string("--algorithm es --residual --es-forces wheel"), std::string("--resume ") + (dir / "b").string() +
        " --es-sigma 0.2", std::string("--resume ") + (dir / "b").string() + " --episodes 9",
        std::string("--algorithm es --residual --es-hinge-weight 3"),
        std::string("--algorithm es --residual --es-objective hinge --es-hinge-margin 1")}) {  // [0, 1)
    const auto b = run_cli("train " + bad + " -q --out " + (dir / "bad").string());
    EXPECT_EQ(b.status, 2) << bad << ": " << b.output;
    EXPECT_NE(b.output.find("debunch:"), std::string::npos) << b.output;
  }
}

}  // namespace
}  // namespace debunch
