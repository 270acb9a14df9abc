// libFuzzer target: disturbance trace CSV (SPEC 2.7) for the fixed 2-bus, 3-station line
// of fuzz_support.hpp, replayed.
// Run: fuzz/run.sh trace SECONDS (builds build-fuzz).
// Every finding becomes a file in tests/bad_inputs/.
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    debunch::fuzz::check_trace(std::string_view(reinterpret_cast<const char*>(data), size));
  } catch (const debunch::fuzz::Violation& v) {
    std::fprintf(stderr, "fuzz_trace: invariant violated: %s\n", v.what());
    std::abort();
  }
  return 0;
}
