// libFuzzer target: scenario TOML (SPEC 5), through parse_scenario and, when it
// validates, a run under each classic controller.
// Run: fuzz/run.sh scenario SECONDS (builds build-fuzz).
// Every finding becomes a file in tests/bad_inputs/.
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    debunch::fuzz::check_scenario(std::string_view(reinterpret_cast<const char*>(data), size));
  } catch (const debunch::fuzz::Violation& v) {
    std::fprintf(stderr, "fuzz_scenario: invariant violated: %s\n", v.what());
    std::abort();
  }
  return 0;
}
