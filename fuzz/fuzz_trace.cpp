// libFuzzer target: disturbance trace CSV (model.md §2.7) for the fixed 2-bus, 3-station line
// of fuzz_support.hpp, replayed.
// Run: fuzz/run.sh trace SECONDS (builds build-fuzz).
// Every finding becomes a file in tests/bad_inputs/.
#include <cstddef>
#include <cstdint>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return debunch::fuzz::run_target("fuzz_trace", debunch::fuzz::check_trace, data, size);
}
