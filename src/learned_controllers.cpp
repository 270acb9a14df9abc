#include "debunch/controllers.hpp"
#include "debunch/error.hpp"

namespace debunch {

NamedController make_learned_controller(const std::string& name, const ControllerOptions&) {
  throw Error("controller '" + name + "' needs the learning module, not built yet");
}

}  // namespace debunch
