// The learned controller (see policy_controller.hpp).
#include "debunch/learn/policy_controller.hpp"

#include "debunch/common/error.hpp"

namespace debunch {

namespace {
// Section 4.4's single-strategy controllers and the one force each uses.
void check_name(const std::string& name, const StrategyMask& m, const std::string& source) {
  struct Single {
    const char* name;
    StrategyMask mask;
  };
  static const Single singles[] = {{"holding-only", {true, false, false}},
                                   {"signal-only", {false, true, false}},
                                   {"cruise-only", {false, false, true}}};
  for (const Single& s : singles) {
    if (name != s.name) continue;
    if (m.hold != s.mask.hold || m.signal != s.mask.signal || m.cruise != s.mask.cruise) {
      throw Error(source + ": the model was trained with strategies " + format_strategies(m) + ", but " + name +
                  " needs a model trained with " + format_strategies(s.mask) + " only (--strategies " +
                  format_strategies(s.mask) + ")");
    }
  }
}
}  // namespace

namespace {
MpcOptions mpc_options(const PolicyModel& m) {
  MpcOptions o;
  o.horizon = m.learning.mpc_horizon;
  return o;
}
}  // namespace

PolicyController::PolicyController(const std::filesystem::path& model_file, std::string name)
    : model_(load_model(model_file)),
      name_(std::move(name)),
      workspace_(model_.policy.actor()),
      mpc_(mpc_options(model_)),
      observation_(static_cast<size_t>(observation_size(model_.learning))) {
  check_name(name_, model_.policy.strategies(), model_file.string());
}

PolicyController::PolicyController(PolicyModel model, std::string name)
    : model_(std::move(model)),
      name_(std::move(name)),
      workspace_(model_.policy.actor()),
      mpc_(mpc_options(model_)),
      observation_(static_cast<size_t>(observation_size(model_.learning))) {
  check_name(name_, model_.policy.strategies(), "model");
}

Forces PolicyController::decide(const DecisionContext& c) {
  const GaussianPolicy& p = model_.policy;
  const LearnSettings& l = model_.learning;
  if (l.is_paper()) return p.mean_forces(p.normalize(c), *c.ranges, workspace_);  // u = squash(mu(s))
  const Forces base = l.residual ? mpc_.decide(c) : Forces{};
  observe(p, l, c, &base, observation_.data());
  return policy_forces(p, l, p.mean(observation_.data(), workspace_), base, *c.ranges, c.schedule->rho(c.station));
}

}  // namespace debunch
