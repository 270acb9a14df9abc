#include "debunch/control/controllers.hpp"

#include <algorithm>

#include "debunch/control/baselines.hpp"
#include "debunch/common/error.hpp"
#include "debunch/control/mpc.hpp"

namespace debunch {

std::vector<std::string> controller_names() {
  return {"none",         "schedule",    "headway",    "backward", "two-way", "mpc", "drl",
          "holding-only", "cruise-only", "signal-only"};
}

bool is_learned(const std::string& name) {
  return name == "drl" || name == "holding-only" || name == "cruise-only" ||
         name == "signal-only";
}

namespace {
std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}
}  // namespace

void check_model_files(const std::vector<std::string>& names, const ControllerOptions& options) {
  const bool any_learned = std::any_of(names.begin(), names.end(), is_learned);
  for (const auto& [name, file] : options.models) {
    if (name.empty() && !any_learned) {
      throw Error("--model " + file + ": " + joined(names) +
                  " takes no model file; model files are for the learned controllers (drl, "
                  "holding-only, cruise-only, signal-only)");
    }
    if (!name.empty() && (!is_learned(name) || std::find(names.begin(), names.end(), name) == names.end())) {
      throw Error("--model " + name + "=" + file + ": " + name +
                  (is_learned(name) ? " is not among the controllers (" + joined(names) + ")"
                                    : " takes no model file; model files are for the learned "
                                      "controllers (drl, holding-only, cruise-only, signal-only)"));
    }
  }
}

NamedController make_controller(const std::string& name, const ControllerOptions& options) {
  if (name == "none") return {name, [] { return std::make_unique<NoControl>(); }};
  if (name == "schedule") return {name, [] { return std::make_unique<ScheduleHolding>(); }};
  if (name == "headway") {
    const double g = options.headway_gain;
    return {name, [g] { return std::make_unique<HeadwayHolding>(g); }};
  }
  if (name == "backward") {
    const double g = options.backward_gain;
    return {name, [g] { return std::make_unique<BackwardHolding>(g); }};
  }
  if (name == "two-way") {
    const double g = options.two_way_gain;
    return {name, [g] { return std::make_unique<TwoWayCruise>(g); }};
  }
  if (name == "mpc") {
    MpcOptions o;
    o.horizon = options.mpc_horizon;
    return {name, [o] { return std::make_unique<ModelPredictive>(o); }};
  }
  if (is_learned(name) || name == "drl-robust") return make_learned_controller(name, options);
  throw Error("unknown controller '" + name + "'; valid: " + joined(controller_names()) + ", drl-robust");
}

}  // namespace debunch
