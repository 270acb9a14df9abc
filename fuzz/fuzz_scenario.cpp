// libFuzzer target: scenario TOML (model.md §5), through parse_scenario and, when it
// validates, a run under each classic controller.
// Run: fuzz/run.sh scenario SECONDS (builds build-fuzz).
// Every finding becomes a file in tests/bad_inputs/.
#include <cstddef>
#include <cstdint>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return debunch::fuzz::run_target("fuzz_scenario", debunch::fuzz::check_scenario, data, size);
}
