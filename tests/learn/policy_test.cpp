// The squashed Gaussian policy, its model file and the learned controller
// (policy.hpp, policy_controller.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "debunch/common/error.hpp"
#include "debunch/learn/policy.hpp"
#include "debunch/learn/policy_controller.hpp"
#include "debunch/model/schedule.hpp"
#include "support/test_scenarios.hpp"

namespace debunch {
namespace {

SegmentRanges ranges(Range hold, Range signal, Range cruise) { return {hold, signal, cruise}; }

GaussianPolicy initialized_policy(StrategyMask mask = {}, uint64_t seed = 5) {
  GaussianPolicy p({16, 16}, {}, mask);
  Rng rng(seed);
  p.initialize(rng);
  return p;
}

TEST(Squash, MapsIntoTheRange) {
  const Range r{-8.0, 6.0};
  EXPECT_DOUBLE_EQ(squash(0.0, r), -1.0);  // the middle
  EXPECT_NEAR(squash(40.0, r), 6.0, 1e-12);
  EXPECT_NEAR(squash(-40.0, r), -8.0, 1e-12);
  for (double x = -5; x <= 5; x += 0.25) {
    const double u = squash(x, r);
    EXPECT_GE(u, r.lo);
    EXPECT_LE(u, r.hi);
  }
  // log |du/dx| against the direct formula, and stays finite far out.
  for (double x : {-3.0, -0.5, 0.0, 0.7, 2.5}) {
    const double t = std::tanh(x);
    EXPECT_NEAR(squash_log_jacobian(x, r), std::log(7.0 * (1 - t * t)), 1e-12);
  }
  EXPECT_TRUE(std::isfinite(squash_log_jacobian(400.0, r)));
  EXPECT_NEAR(squash_log_jacobian(400.0, r), std::log(7.0) + 2 * std::numbers::ln2 - 800.0, 1e-9);
}

// The density of u = squash(x), x ~ N(mu, sigma), integrates to 1 over [lo, hi]:
// midpoint rule in u-space with x(u) = atanh(2 (u - lo) / (hi - lo) - 1).
TEST(GaussianPolicy, SquashedDensityIntegratesToOne) {
  GaussianPolicy p({4}, {}, {true, false, false});  // hold only: one active force
  const SegmentRanges r = ranges({0.0, 20.0}, {-20.0, 20.0}, {-8.0, 7.0});
  for (double mu : {0.0, 0.3, -1.2}) {
    for (double sigma : {0.3, 0.8, 1.5}) {
      p.log_std()(0) = std::log(sigma);
      const Action mean(mu, 0.0, 0.0);
      const int n = 40000;
      const double du = 20.0 / n;
      double integral = 0.0, mean_u = 0.0;
      for (int i = 0; i < n; ++i) {
        const double u = (i + 0.5) * du;
        const Action x(std::atanh(2.0 * u / 20.0 - 1.0), 0.0, 0.0);
        const double density = std::exp(p.log_prob_forces(x, mean, r));
        integral += density * du;
        mean_u += u * density * du;
      }
      EXPECT_NEAR(integral, 1.0, 2e-4) << "mu " << mu << " sigma " << sigma;
      // A second method in x-space: E[u] = 10 + 10 E[tanh(x)], x ~ N(mu, sigma), by the
      // midpoint rule over mu +- 12 sigma with the normal density written out.
      double e_tanh = 0.0;
      const int m = 40000;
      const double dx = 24.0 * sigma / m;
      for (int i = 0; i < m; ++i) {
        const double x = mu - 12.0 * sigma + (i + 0.5) * dx;
        const double z = (x - mu) / sigma;
        e_tanh += std::tanh(x) * std::exp(-0.5 * z * z) / (sigma * std::sqrt(2 * std::numbers::pi)) * dx;
      }
      EXPECT_NEAR(mean_u, 10.0 + 10.0 * e_tanh, 5e-3) << "mu " << mu << " sigma " << sigma;
    }
  }
}

TEST(GaussianPolicy, LogProbabilityClosedForm) {
  GaussianPolicy p({4});
  p.log_std() << std::log(0.5), 0.0, std::log(2.0);
  const SegmentRanges r = ranges({0.0, 20.0}, {-20.0, 20.0}, {-8.0, 7.0});
  const Action mean(0.1, -0.2, 0.3), x(0.4, 0.5, -1.0);
  const double sig[3] = {0.5, 1.0, 2.0}, half_width[3] = {10.0, 20.0, 7.5};
  double gaussian = 0.0, jacobian = 0.0;
  for (int d = 0; d < 3; ++d) {
    const double z = (x(d) - mean(d)) / sig[d];
    gaussian += -0.5 * z * z - std::log(sig[d]) - 0.5 * std::log(2 * std::numbers::pi);
    const double t = std::tanh(x(d));
    jacobian += std::log(half_width[d] * (1 - t * t));
  }
  EXPECT_NEAR(p.log_prob_x(x, mean, {true, true, true}), gaussian, 1e-12);
  EXPECT_NEAR(p.log_prob_forces(x, mean, r), gaussian - jacobian, 1e-12);
  // Entropy of N(mu, sigma^2): log(sigma sqrt(2 pi e)) per force.
  double h = 0.0;
  for (double s : sig) h += std::log(s * std::sqrt(2 * std::numbers::pi * std::numbers::e));
  EXPECT_NEAR(p.entropy_x({true, true, true}), h, 1e-12);
}

TEST(GaussianPolicy, MaskedAndDegenerateForcesAreFixed) {
  // Signal switched off; cruise range degenerate (lo == hi = 2).
  GaussianPolicy p({4}, {}, {true, false, true});
  const SegmentRanges r = ranges({0.0, 20.0}, {-20.0, 20.0}, {2.0, 2.0});
  const Action x(0.5, 3.0, -1.0), mean(0.0, 0.0, 0.0);
  const Forces u = p.to_forces(x, r);
  EXPECT_NEAR(u.hold, 10.0 + 10.0 * std::tanh(0.5), 1e-12);  // [0, 20]: 10 + 10 tanh x
  EXPECT_EQ(u.signal, 0.0);
  EXPECT_EQ(u.cruise, 2.0);
  const ActiveForces a = p.active(r);
  EXPECT_TRUE(a[0]);
  EXPECT_FALSE(a[1]);
  EXPECT_FALSE(a[2]);
  // Only the hold force contributes to log-probability and entropy.
  const double one_d = -0.5 * 0.25 - 0.5 * std::log(2 * std::numbers::pi);
  EXPECT_NEAR(p.log_prob_x(x, mean, a), one_d, 1e-14);
  const double t = std::tanh(0.5);  // du/dx = 10 (1 - tanh^2 x) on [0, 20]
  EXPECT_NEAR(p.log_prob_forces(x, mean, r), one_d - std::log(10.0 * (1 - t * t)), 1e-12);
  EXPECT_NEAR(p.entropy_x(a), 0.5 + 0.5 * std::log(2 * std::numbers::pi), 1e-14);
  // A segment without signals: the signal force is lo = hi = 0.
  GaussianPolicy all({4});
  EXPECT_FALSE(all.active(ranges({0, 20}, {0, 0}, {-8, 7}))[1]);
  EXPECT_EQ(all.to_forces(x, ranges({0, 20}, {0, 0}, {-8, 7})).signal, 0.0);
}

TEST(GaussianPolicy, SamplingAndMeanAction) {
  const GaussianPolicy p = initialized_policy();
  const SegmentRanges r = ranges({0.0, 20.0}, {-20.0, 20.0}, {-8.0, 7.0});
  Mlp::Workspace ws(p.actor());
  const State s = p.normalize(30.0, -12.0, 15.0);
  EXPECT_DOUBLE_EQ(s(0), 0.5);
  EXPECT_DOUBLE_EQ(s(1), -0.2);
  EXPECT_DOUBLE_EQ(s(2), 0.5);
  const Action mu = p.mean(s, ws);
  EXPECT_LT(mu.cwiseAbs().maxCoeff(), 0.1);  // output gain 0.01: near the middle
  const Forces m = p.mean_forces(s, r, ws);
  EXPECT_DOUBLE_EQ(m.hold, squash(mu(0), r.hold));
  EXPECT_DOUBLE_EQ(m.cruise, squash(mu(2), r.cruise));
  // x = mu + sigma z with three rng.normal() draws, whatever the mask.
  Rng a(9), b(9);
  const auto sample = p.sample(s, r, a, ws);
  for (int d = 0; d < 3; ++d) EXPECT_DOUBLE_EQ(sample.x(d), mu(d) + std::exp(p.log_std()(d)) * b.normal());
  EXPECT_EQ(a.state(), b.state());
  EXPECT_DOUBLE_EQ(sample.forces.signal, squash(sample.x(1), r.signal));
}

TEST(Strategies, ParseAndFormat) {
  const StrategyMask m = parse_strategies("cruise, hold");
  EXPECT_TRUE(m.hold);
  EXPECT_FALSE(m.signal);
  EXPECT_TRUE(m.cruise);
  EXPECT_EQ(format_strategies(m), "hold,cruise");
  EXPECT_EQ(format_strategies({}), "hold,signal,cruise");
  EXPECT_THROW(parse_strategies("hold,brake"), Error);
  EXPECT_THROW(parse_strategies("hold,hold"), Error);
  EXPECT_THROW(parse_strategies(""), Error);
  try {
    parse_strategies("speed");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("unknown strategy 'speed'"), std::string::npos);
  }
}

// ---------------------------------------------------------------------------------------
// Model files

PolicyModel sample_model() {
  PolicyModel m;
  m.policy = initialized_policy({true, true, true}, 3);
  m.policy.log_std() << -0.5, -1.25, 0.1;
  m.critic = Mlp(3, {16, 16}, 1);
  Rng rng(4);
  m.critic.initialize_orthogonal(rng, std::sqrt(2.0), 1.0);
  m.downstream = 3;
  m.scenario_name = "tiny";
  m.scenario_hash = "0123456789abcdef";
  m.seed = 77;
  m.episodes = 12;
  m.hyperparameters = R"({"ppo":{"gamma":0.99}})";
  return m;
}

std::string message_of(const std::string& text) {
  try {
    parse_model(text, "model.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

void replace_once(std::string& s, const std::string& from, const std::string& to) {
  const size_t at = s.find(from);
  ASSERT_NE(at, std::string::npos) << from;
  s.replace(at, from.size(), to);
}

TEST(ModelFile, RoundTripIsExact) {
  const PolicyModel m = sample_model();
  const std::string text = format_model(m);
  const PolicyModel back = parse_model(text, "model.json");
  EXPECT_EQ(back.policy.actor().parameters(), m.policy.actor().parameters());
  EXPECT_EQ(back.policy.log_std(), m.policy.log_std());
  EXPECT_EQ(back.critic.parameters(), m.critic.parameters());
  EXPECT_EQ(back.downstream, 3);
  EXPECT_EQ(back.seed, 77u);
  EXPECT_EQ(back.scenario_hash, m.scenario_hash);
  EXPECT_EQ(format_model(back), text);  // byte for byte
  EXPECT_NE(text.find("\"version\": 1"), std::string::npos);
}

TEST(ModelFile, RefusesBrokenFiles) {
  const std::string good = format_model(sample_model());

  // Truncated.
  std::string msg = message_of(good.substr(0, good.size() / 2));
  EXPECT_NE(msg.find("model.json"), std::string::npos);
  EXPECT_NE(msg.find("truncated or corrupted"), std::string::npos) << msg;
  EXPECT_NE(message_of("").find("empty model file"), std::string::npos);

  // Corrupted: garbage in the middle; a changed weight (valid JSON, checksum catches it).
  std::string bad = good;
  bad[bad.size() / 3] = '#';
  EXPECT_NE(message_of(bad).find("truncated or corrupted"), std::string::npos);
  bad = good;
  const size_t w = bad.find("\"weight\"");
  const size_t digit = bad.find_first_of("123456789", w + 12);
  bad[digit] = bad[digit] == '9' ? '8' : static_cast<char>(bad[digit] + 1);
  msg = message_of(bad);
  EXPECT_NE(msg.find("checksum mismatch"), std::string::npos) << msg;

  // Wrong version, wrong format.
  bad = good;
  replace_once(bad, "\"version\": 1", "\"version\": 2");
  msg = message_of(bad);
  EXPECT_NE(msg.find("version 2 is not supported"), std::string::npos) << msg;
  bad = good;
  replace_once(bad, "\"debunch-model\"", "\"something-else\"");
  EXPECT_NE(message_of(bad).find("not a debunch model file"), std::string::npos);

  // Wrong sizes: a declared size that the weights do not have, a missing bias value,
  // a network with the wrong number of outputs.
  bad = good;
  replace_once(bad, "\"sizes\":[3,16,", "\"sizes\":[3,17,");
  msg = message_of(bad);
  EXPECT_NE(msg.find("wrong network size"), std::string::npos) << msg;
  PolicyModel m = sample_model();
  m.critic = Mlp(3, {16, 16}, 2);
  msg = message_of(format_model(m));
  EXPECT_NE(msg.find("critic.sizes"), std::string::npos) << msg;
  EXPECT_NE(msg.find("wrong network size"), std::string::npos) << msg;

  // A missing key.
  bad = good;
  replace_once(bad, "\"log_std\"", "\"log_sd\"");
  EXPECT_NE(message_of(bad).find("missing key 'log_std'"), std::string::npos);
}

TEST(ModelFile, LoadNamesTheFile) {
  try {
    load_model("/nonexistent/model.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/model.json"), std::string::npos);
  }
}

// ---------------------------------------------------------------------------------------
// The controller

TEST(PolicyController, MeanActionOfTheModel) {
  const PolicyModel m = sample_model();
  PolicyController c(m);
  EXPECT_EQ(c.name(), "drl");
  EXPECT_EQ(c.downstream(), 3);
  const StrategyMask mask = c.strategies();
  EXPECT_TRUE(mask.hold && mask.signal && mask.cruise);

  const Schedule schedule(testing::tiny_line());
  Simulation sim(schedule, {3, mask});
  const Trace trace(2, 3);
  sim.reset(trace);
  Mlp::Workspace ws(m.policy.actor());
  int decisions = 0;
  while (const DecisionContext* ctx = sim.next()) {
    const Forces u = c.decide(*ctx);
    const Forces expected = m.policy.mean_forces(m.policy.normalize(*ctx), *ctx->ranges, ws);
    EXPECT_EQ(u.hold, expected.hold);
    EXPECT_EQ(u.signal, expected.signal);
    EXPECT_EQ(u.cruise, expected.cruise);
    sim.act(u);
    ++decisions;
  }
  EXPECT_EQ(decisions, 6);
}

TEST(PolicyController, SingleStrategyNamesNeedMatchingModels) {
  PolicyModel m = sample_model();
  EXPECT_THROW(PolicyController(m, "holding-only"), Error);
  m.policy = GaussianPolicy({16, 16}, {}, {true, false, false});
  PolicyController c(m, "holding-only");
  EXPECT_EQ(c.name(), "holding-only");
  EXPECT_FALSE(c.strategies().signal);
  try {
    PolicyController(m, "cruise-only");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--strategies cruise"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace debunch
