#include "options.hpp"

#include <string>
#include <vector>

namespace debunch::cli {

namespace {

// --horizon's check: ControllerOptions' range and message (CLI11 adds the flag's name).
CLI::Validator horizon_range() {
  return CLI::Validator(
      [](const std::string& text) {
        int n = 0;
        if (!CLI::detail::lexical_cast(text, n))
          return "mpc_horizon must be an integer in [" + std::to_string(ControllerOptions::kMinHorizon) + ", " +
                 std::to_string(ControllerOptions::kMaxHorizon) + "], got " + text;
        return ControllerOptions::horizon_problem(n);
      },
      "INT in [" + std::to_string(ControllerOptions::kMinHorizon) + " - " +
          std::to_string(ControllerOptions::kMaxHorizon) + "]");
}

}  // namespace

void add_controller_options(CLI::App& cmd, ControllerOptions& o) {
  cmd.add_option("--gain", o.headway_gain, "Gain g of the headway controller")->capture_default_str();
  cmd.add_option("--backward-gain", o.backward_gain, "Gain of the backward controller")->capture_default_str();
  cmd.add_option("--two-way-gain", o.two_way_gain, "Gain of the two-way controller")->capture_default_str();
  cmd.add_option("--horizon", o.mpc_horizon, "Stops n in the horizon of the mpc controller")
      ->capture_default_str()
      ->check(horizon_range());
  cmd.add_option_function<std::vector<std::string>>(
      "--model",
      [&o](const std::vector<std::string>& values) {
        o.models.clear();
        o.model_args.clear();
        for (const std::string& v : values) o.add_model(v);
      },
      "Model file of a learned controller: FILE, or NAME=FILE per controller (repeatable)");
}

}  // namespace debunch::cli
