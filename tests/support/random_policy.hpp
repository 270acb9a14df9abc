// A small learned controller for tests that need one without a model file: a random
// policy of the given strategy mask and downstream k (fixed seed, so runs repeat).
#pragma once

#include <memory>
#include <string>

#include "debunch/common/random.hpp"
#include "debunch/learn/policy_controller.hpp"

namespace debunch::testing {

inline std::unique_ptr<Controller> random_policy(const StrategyMask& mask, int k, const std::string& name) {
  PolicyModel m;
  m.policy = GaussianPolicy({8, 8}, {}, mask);
  Rng rng(11);
  m.policy.initialize(rng);
  m.critic = Mlp(kStateSize, {8, 8}, 1);
  m.critic.initialize_orthogonal(rng, 1.0, 1.0);
  m.downstream = k;
  return std::make_unique<PolicyController>(std::move(m), name);
}

}  // namespace debunch::testing
