// Flags bound once for every command that takes them.
#pragma once

#include <CLI/CLI.hpp>

#include "debunch/control/controllers.hpp"

namespace debunch::cli {

// The controller flags --gain, --backward-gain, --two-way-gain, --horizon and --model,
// bound to `o`'s fields: the defaults shown in the help are `o`'s values, the ranges and
// messages ControllerOptions' own. simulate, evaluate, bound, sweep, sumo (add_common),
// benchmark, serve and replay all call it.
void add_controller_options(CLI::App& cmd, ControllerOptions& o);

}  // namespace debunch::cli
