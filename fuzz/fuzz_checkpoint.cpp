// libFuzzer target: training checkpoint JSON (SPEC 4, `debunch train --resume`), resumed
// on the tiny line, and its write/resume round trip.
// Run: fuzz/run.sh checkpoint SECONDS (builds build-fuzz).
// Every finding becomes a file in tests/bad_inputs/.
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    debunch::fuzz::check_checkpoint(std::string_view(reinterpret_cast<const char*>(data), size));
  } catch (const debunch::fuzz::Violation& v) {
    std::fprintf(stderr, "fuzz_checkpoint: invariant violated: %s\n", v.what());
    std::abort();
  }
  return 0;
}
