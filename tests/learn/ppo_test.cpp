// PPO (ppo.hpp): gradients of both losses against finite differences, the clipped loss
// and the returns worked out by hand, presets, and a one-step learning problem.
#include <gtest/gtest.h>

#include <cmath>

#include "debunch/common/error.hpp"
#include "debunch/learn/ppo.hpp"

namespace debunch {
namespace {

Eigen::MatrixXd random_matrix(Eigen::Index r, Eigen::Index c, uint64_t seed, double scale = 1.0) {
  Rng rng(seed);
  Eigen::MatrixXd m(r, c);
  for (Eigen::Index j = 0; j < c; ++j)
    for (Eigen::Index i = 0; i < r; ++i) m(i, j) = scale * rng.normal();
  return m;
}

GaussianPolicy random_policy(uint64_t seed) {
  GaussianPolicy p({6, 5});
  Rng rng(seed);
  for (Eigen::Index i = 0; i < p.actor().parameter_count(); ++i) p.actor().parameters()(i) = 0.4 * rng.normal();
  p.log_std() << -0.3, 0.2, -0.7;
  return p;
}

// The actor loss's gradient with respect to every network parameter and each log-std,
// on a batch with masked forces and with ratios inside, below and above the clip range
// (offsets chosen so that no ratio sits near 1 +- epsilon).
TEST(ActorLoss, GradientMatchesFiniteDifferences) {
  const GaussianPolicy policy = random_policy(3);
  const int n = 8;
  const Eigen::MatrixXd states = random_matrix(3, n, 4);
  const Eigen::MatrixXd actions = random_matrix(3, n, 5);
  Eigen::MatrixXd active = Eigen::MatrixXd::Ones(3, n);
  active(1, 2) = active(2, 5) = active(0, 7) = active(1, 7) = 0.0;
  const Eigen::VectorXd logp = log_probs(policy, states, actions, active);
  Eigen::VectorXd offsets(n), adv(n);
  offsets << 0.0, 0.5, -0.5, 0.1, -0.1, 0.6, -0.45, 0.05;  // ratio = exp(-offset)
  adv << 1.0, -2.0, 0.5, -1.5, 2.0, 1.0, -0.7, 0.3;
  const Eigen::VectorXd old = logp + offsets;
  const double eps = 0.2, ent = 0.05;

  Eigen::VectorXd g_net;
  Eigen::Vector3d g_ls;
  actor_loss(policy, states, actions, active, old, adv, eps, ent, &g_net, &g_ls);
  auto loss = [&](const GaussianPolicy& p) {
    return actor_loss(p, states, actions, active, old, adv, eps, ent, nullptr, nullptr).loss;
  };
  const double h = 1e-6;
  for (Eigen::Index i = 0; i < policy.actor().parameter_count(); ++i) {
    GaussianPolicy plus = policy, minus = policy;
    plus.actor().parameters()(i) += h;
    minus.actor().parameters()(i) -= h;
    const double fd = (loss(plus) - loss(minus)) / (2 * h);
    EXPECT_NEAR(g_net(i), fd, 1e-7 * (1 + std::fabs(fd))) << "parameter " << i;
  }
  for (int d = 0; d < 3; ++d) {
    GaussianPolicy plus = policy, minus = policy;
    plus.log_std()(d) += h;
    minus.log_std()(d) -= h;
    const double fd = (loss(plus) - loss(minus)) / (2 * h);
    EXPECT_NEAR(g_ls(d), fd, 1e-7 * (1 + std::fabs(fd))) << "log_std " << d;
  }
}

TEST(CriticLoss, GradientMatchesFiniteDifferences) {
  Mlp critic(3, {7, 4}, 1);
  Rng rng(8);
  critic.initialize_orthogonal(rng, std::sqrt(2.0), 1.0);
  const Eigen::MatrixXd states = random_matrix(3, 9, 9);
  const Eigen::VectorXd returns = random_matrix(9, 1, 10, 3.0);
  Eigen::VectorXd grad;
  critic_loss(critic, states, returns, &grad);
  const double h = 1e-6;
  for (Eigen::Index i = 0; i < critic.parameter_count(); ++i) {
    Mlp plus = critic, minus = critic;
    plus.parameters()(i) += h;
    minus.parameters()(i) -= h;
    const double fd = (critic_loss(plus, states, returns, nullptr) - critic_loss(minus, states, returns, nullptr)) / (2 * h);
    EXPECT_NEAR(grad(i), fd, 1e-7 * (1 + std::fabs(fd))) << "parameter " << i;
  }
}

// Eq. 23 on three samples by hand. The network's parameters are all zero, so mu = 0;
// log sigma = 0 (sigma = 1). Only the hold force is active, x_hold = (1, 1, 2):
//   log pi(x) = -x^2 / 2 - log(2 pi) / 2:  -1.418939, -1.418939, -2.918939.
// Old log-probabilities are set so that the ratios are p = (1.5, 0.5, 1.1); A = (2, -1, 1):
//   sample 1: p A = 3.0, clip(1.5) A = 1.2 * 2 = 2.4     -> min 2.4 (clipped, no gradient)
//   sample 2: p A = -0.5, clip(0.5) A = 0.8 * -1 = -0.8  -> min -0.8 (clipped, no gradient)
//   sample 3: p A = 1.1, clip(1.1) A = 1.1               -> min 1.1 (gradient flows)
//   surrogate = (2.4 - 0.8 + 1.1) / 3 = 0.9
//   entropy per sample = log 1 + 1/2 + log(2 pi)/2 = 1.418939; with coefficient 0.01:
//   loss = -0.9 - 0.01 * 1.418939 = -0.91418939
//   approx KL = mean((p - 1) - log p) = (0.094535 + 0.193147 + 0.004690) / 3 = 0.097457
//   clip fraction = 2/3 (samples 1 and 2 have |p - 1| > 0.2)
// Gradients: only sample 3, dL/dlog pi = -A p / n = -1.1 / 3; z = 2:
//   dL/dmu_hold = -1.1/3 * z / sigma = -0.733333 = dL/d(output bias of hold)
//   dL/dlog sigma_hold = -1.1/3 * (z^2 - 1) - 0.01 * 1 = -1.1 - 0.01 = -1.11
//   dL/dlog sigma_signal = dL/dlog sigma_cruise = 0 (never active).
TEST(ActorLoss, ClippedObjectiveByHand) {
  GaussianPolicy p({4}, {}, {true, false, false});
  Eigen::MatrixXd states = Eigen::MatrixXd::Zero(3, 3), actions = Eigen::MatrixXd::Zero(3, 3);
  actions.row(0) << 1.0, 1.0, 2.0;
  Eigen::MatrixXd active = Eigen::MatrixXd::Zero(3, 3);
  active.row(0).setOnes();
  const double c = 0.5 * std::log(2 * M_PI);
  Eigen::VectorXd logp(3), old(3), adv(3);
  logp << -0.5 - c, -0.5 - c, -2.0 - c;
  EXPECT_TRUE(log_probs(p, states, actions, active).isApprox(logp, 1e-14));
  old << logp(0) - std::log(1.5), logp(1) - std::log(0.5), logp(2) - std::log(1.1);
  adv << 2.0, -1.0, 1.0;
  Eigen::VectorXd g_net;
  Eigen::Vector3d g_ls;
  const ActorLoss l = actor_loss(p, states, actions, active, old, adv, 0.2, 0.01, &g_net, &g_ls);
  EXPECT_NEAR(l.surrogate, 0.9, 1e-12);
  EXPECT_NEAR(l.entropy, 1.4189385332046727, 1e-12);
  EXPECT_NEAR(l.loss, -0.91418938533204673, 1e-12);
  EXPECT_NEAR(l.approx_kl, 0.0974573, 1e-6);
  EXPECT_NEAR(l.clip_fraction, 2.0 / 3.0, 1e-15);
  const Eigen::Index hold_bias = p.actor().bias_offset(1);  // output layer, row 0
  EXPECT_NEAR(g_net(hold_bias), -2.2 / 3.0, 1e-12);
  EXPECT_NEAR(g_net(hold_bias + 1), 0.0, 1e-15);
  EXPECT_NEAR(g_ls(0), -1.11, 1e-12);
  EXPECT_EQ(g_ls(1), 0.0);
  EXPECT_EQ(g_ls(2), 0.0);
}

// Two trajectories: r = (1, 2, 3) and (4); V = 0.5 everywhere; gamma = 0.5.
// Eq. 25 with T = 2:
//   R_0 = 1 + 0.5 * 2 + 0.25 * V(s_2) = 2.125   (t + T = 2 inside: bootstrap)
//   R_1 = 2 + 0.5 * 3 = 3.5                      (t + T = 3 = end: terminal, no bootstrap)
//   R_2 = 3;  second trajectory R_3 = 4.   A = R - 0.5.
// GAE with lambda = 0.5 (gamma lambda = 0.25), delta_t = r_t + 0.5 V_{t+1} - V_t:
//   delta = (0.75, 1.75, 2.5 | 3.5);  A_2 = 2.5, A_1 = 1.75 + 0.25 * 2.5 = 2.375,
//   A_0 = 0.75 + 0.25 * 2.375 = 1.34375;  A_3 = 3.5.
TEST(Returns, BootstrappedAndGaeByHand) {
  Rollout b;
  b.states = Eigen::MatrixXd::Zero(3, 4);
  b.actions = b.active = b.states;
  b.rewards.resize(4);
  b.rewards << 1, 2, 3, 4;
  b.starts = {0, 3, 4};
  const Eigen::VectorXd v = Eigen::VectorXd::Constant(4, 0.5);
  PpoConfig c;
  c.gamma = 0.5;
  c.horizon = 2;
  c.use_gae = false;
  Eigen::VectorXd ret, adv;
  compute_returns(b, v, c, ret, adv);
  EXPECT_DOUBLE_EQ(ret(0), 2.125);
  EXPECT_DOUBLE_EQ(ret(1), 3.5);
  EXPECT_DOUBLE_EQ(ret(2), 3.0);
  EXPECT_DOUBLE_EQ(ret(3), 4.0);
  EXPECT_DOUBLE_EQ(adv(0), 1.625);
  c.use_gae = true;
  c.gae_lambda = 0.5;
  compute_returns(b, v, c, ret, adv);
  EXPECT_DOUBLE_EQ(adv(0), 1.34375);
  EXPECT_DOUBLE_EQ(adv(1), 2.375);
  EXPECT_DOUBLE_EQ(adv(2), 2.5);
  EXPECT_DOUBLE_EQ(adv(3), 3.5);
  EXPECT_DOUBLE_EQ(ret(0), 1.84375);
  // A long horizon gives the plain discounted sum to the end: 1 + 1 + 0.75.
  c.use_gae = false;
  c.horizon = 256;
  compute_returns(b, v, c, ret, adv);
  EXPECT_DOUBLE_EQ(ret(0), 2.75);
}

TEST(Presets, PaperAndDefault) {
  const PpoConfig paper = ppo_preset("paper");
  EXPECT_EQ(paper.clip_epsilon, 0.2);
  EXPECT_EQ(paper.horizon, 256);
  EXPECT_EQ(paper.gamma, 0.99);
  EXPECT_EQ(paper.actor_lr, 1e-5);
  EXPECT_EQ(paper.critic_lr, 1e-5);
  EXPECT_FALSE(paper.use_gae);
  EXPECT_FALSE(paper.normalize_advantages);
  const PpoConfig def = ppo_preset("default");
  EXPECT_TRUE(def.use_gae);
  EXPECT_TRUE(def.normalize_advantages);
  EXPECT_THROW(ppo_preset("fast"), Error);
  // JSON round trip keeps every field.
  const PpoConfig back = parse_ppo_config(ppo_config_json(paper), "x");
  EXPECT_EQ(ppo_config_json(back), ppo_config_json(paper));
  EXPECT_THROW(parse_ppo_config("{\"preset\": \"paper\"}", "x"), Error);
}

// A one-step problem: every trajectory is one decision from the same state, hold only,
// reward exp(-(u - 15)^2 / 50). PPO must move the mean hold from 10 s towards 15 s.
// Also: the update with the critic on its own thread gives the same bits as without.
TEST(PpoLearner, LearnsAOneStepProblemAndParallelIsIdentical) {
  auto train = [](bool parallel) {
    GaussianPolicy policy({16}, {}, {true, false, false});
    Mlp critic(3, {16}, 1);
    Rng init(1);
    policy.initialize(init);
    critic.initialize_orthogonal(init, std::sqrt(2.0), 1.0);
    PpoConfig c = ppo_preset("default");
    c.minibatch_size = 32;
    c.actor_lr = c.critic_lr = 3e-3;
    PpoLearner learner(policy, critic, c);
    Rng noise(2), shuffle(3);
    Mlp::Workspace ws(policy.actor());
    const SegmentRanges r{{0.0, 20.0}, {-20.0, 20.0}, {-8.0, 7.0}};
    const State s(0.2, -0.1, 0.3);
    for (int update = 0; update < 40; ++update) {
      Rollout b;
      const int n = 64;
      b.states = s.replicate(1, n);
      b.actions.resize(3, n);
      b.active = Eigen::MatrixXd::Zero(3, n);
      b.active.row(0).setOnes();
      b.rewards.resize(n);
      b.starts.clear();
      for (int i = 0; i < n; ++i) {
        const auto a = policy.sample(s, r, noise, ws);
        b.actions.col(i) = a.x;
        b.rewards(i) = std::exp(-(a.forces.hold - 15.0) * (a.forces.hold - 15.0) / 50.0);
        b.starts.push_back(i);
      }
      b.starts.push_back(n);
      learner.update(b, shuffle, update / 40.0, parallel);
    }
    return std::pair{policy, critic};
  };
  const auto [policy, critic] = train(false);
  Mlp::Workspace ws(policy.actor());
  const double hold = policy.mean_forces({0.2, -0.1, 0.3}, {{0.0, 20.0}, {0, 0}, {0, 0}}, ws).hold;
  EXPECT_NEAR(hold, 15.0, 1.5);
  const auto [policy2, critic2] = train(true);
  EXPECT_EQ(policy2.actor().parameters(), policy.actor().parameters());
  EXPECT_EQ(policy2.log_std(), policy.log_std());
  EXPECT_EQ(critic2.parameters(), critic.parameters());
}

}  // namespace
}  // namespace debunch
