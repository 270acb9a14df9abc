// The learned multi-strategy controller (model.md §3: `drl`, and the single-strategy
// `holding-only`, `cruise-only`, `signal-only` of Section 4.4): a trained policy's mean
// action, u = squash(mu(s)) on the state [e, d-tilde, D] (policy.hpp), with the model's own
// k and strategy mask. Deterministic. A model trained with the extended observation or as
// a residual on `mpc` (observation.hpp) decides the same way from its own settings. A decision allocates nothing on the heap; one
// controller must not be used from two threads at once (it owns its scratch buffers).
#pragma once

#include <filesystem>
#include <string>

#include "debunch/control/controller.hpp"
#include "debunch/control/mpc.hpp"
#include "debunch/learn/nn.hpp"
#include "debunch/learn/policy.hpp"

namespace debunch {

class PolicyController final : public Controller {
 public:
  // Loads a model file (refused with a debunch::Error naming it when invalid). `name` is
  // "drl" or one of the single-strategy names, which require the model's mask to match.
  explicit PolicyController(const std::filesystem::path& model_file, std::string name = "drl");
  explicit PolicyController(PolicyModel model, std::string name = "drl");

  Forces decide(const DecisionContext& context) override;
  std::string name() const override { return name_; }
  int downstream() const override { return model_.downstream; }
  StrategyMask strategies() const override { return model_.policy.strategies(); }
  void reset() override { mpc_.reset(); }

  const PolicyModel& model() const { return model_; }

 private:
  PolicyModel model_;
  std::string name_;
  Mlp::Workspace workspace_;
  // Beyond the paper: the residual policy's underlying mpc and the observation buffer.
  ModelPredictive mpc_;
  std::vector<double> observation_;
};

}  // namespace debunch
