#include "debunch/control/controllers.hpp"

#include <algorithm>
#include <string>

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

void ControllerOptions::add_model(const std::string& value) {
  model_args.push_back(value);
  const auto eq = value.find('=');
  if (eq == std::string::npos) models[""] = value;
  else models[value.substr(0, eq)] = value.substr(eq + 1);
}

std::string ControllerOptions::horizon_problem(int n) {
  if (n >= kMinHorizon && n <= kMaxHorizon) return "";
  return "mpc_horizon must be in [" + std::to_string(kMinHorizon) + ", " + std::to_string(kMaxHorizon) +
         "] stops, got " + std::to_string(n);
}

void ControllerOptions::validate() const {
  const std::string problem = horizon_problem(mpc_horizon);
  if (!problem.empty()) throw Error("--horizon: " + problem);
}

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
    options.validate();
    MpcOptions o;
    o.horizon = options.mpc_horizon;
    return {name, [o] { return std::make_unique<ModelPredictive>(o); }};
  }
  if (is_learned(name) || name == "drl-robust") return make_learned_controller(name, options);
  throw Error("unknown controller '" + name + "'; valid: " + joined(controller_names()) + ", drl-robust");
}

}  // namespace debunch
