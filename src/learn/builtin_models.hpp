// The models shipped in models/*.json (drl-robust), embedded in the binary so
// that their controllers work from any directory.
#pragma once

#include <string>
#include <vector>

namespace debunch {

struct BuiltinModel {
  const char* name;    // file stem, e.g. "drl-robust"
  const char* sha256;  // of the file, hex
  const char* json;    // the file's text
};

const std::vector<BuiltinModel>& builtin_models();

}  // namespace debunch
