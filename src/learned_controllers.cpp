// The learned controllers by name (SPEC 3): `drl` and the single-strategy models.
#include <memory>

#include "debunch/controllers.hpp"
#include "debunch/error.hpp"
#include "debunch/policy_controller.hpp"

namespace debunch {

NamedController make_learned_controller(const std::string& name, const ControllerOptions& options) {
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
