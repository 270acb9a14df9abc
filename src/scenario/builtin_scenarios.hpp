// The scenarios shipped in scenarios/*.toml, embedded in the binary so that they work
// from any directory (model.md §5).
#pragma once

#include <string>
#include <vector>

namespace debunch {

struct BuiltinScenario {
  const char* name;  // file stem, e.g. "beijing-line-16"
  const char* toml;  // the file's text
};

const std::vector<BuiltinScenario>& builtin_scenarios();

}  // namespace debunch
