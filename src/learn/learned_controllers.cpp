// The learned controllers by name (model.md §3): `drl` and the single-strategy models, and
// `drl-robust`, the model shipped in the binary (models/drl-robust.json).
#include <memory>

#include "learn/builtin_models.hpp"
#include "debunch/control/controllers.hpp"
#include "debunch/common/error.hpp"
#include "debunch/learn/policy_controller.hpp"

namespace debunch {

NamedController make_learned_controller(const std::string& name, const ControllerOptions& options) {
  if (name == "drl-robust") {
    for (const BuiltinModel& b : builtin_models()) {
      if (name != b.name) continue;
      const auto loaded = std::make_shared<const PolicyController>(parse_model(b.json, "builtin:" + name), name);
      return {name, [loaded] { return std::make_unique<PolicyController>(*loaded); }};
    }
    throw Error("controller 'drl-robust': this build ships no models/drl-robust.json");
  }
  auto it = options.models.find(name);
  if (it == options.models.end()) it = options.models.find("");
  if (it == options.models.end() || it->second.empty()) {
    throw Error("controller '" + name + "' needs a trained model: --model FILE (or --model " +
                name + "=FILE); train one with `debunch train`");
  }
  // Load and check the file once; every thread then gets its own copy (scratch buffers).
  const auto loaded = std::make_shared<const PolicyController>(it->second, name);
  return {name, [loaded] { return std::make_unique<PolicyController>(*loaded); }};
}

}  // namespace debunch
