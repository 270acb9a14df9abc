// Edits of a scenario's TOML table before it is read (the sweep's --set KEY=VALUE):
// internal to the scenario reader, which owns the TOML dependency.
#pragma once

#include <toml++/toml.h>

#include <vector>

#include "debunch/scenario/scenario_io.hpp"

namespace debunch::detail {

// Sets every dotted key of `edits` in `root` (see KeyEdit). Throws debunch::Error naming
// `source` and the key when a key cannot be set (a path through a non-table).
void apply_edits(toml::table& root, const std::vector<KeyEdit>& edits, const std::string& source);

}  // namespace debunch::detail
