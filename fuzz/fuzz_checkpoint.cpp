// libFuzzer target: training checkpoint JSON (model.md §4, `debunch train --resume`), resumed
// on the tiny line, and its write/resume round trip.
// Run: fuzz/run.sh checkpoint SECONDS (builds build-fuzz).
// Every finding becomes a file in tests/bad_inputs/.
#include <cstddef>
#include <cstdint>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return debunch::fuzz::run_target(
      "fuzz_checkpoint", [](std::string_view text) { debunch::fuzz::check_checkpoint(text); }, data, size);
}
