// libFuzzer target: model JSON (model.md §4), its round trip and its decisions on the tiny
// line.
// Run: fuzz/run.sh model SECONDS (builds build-fuzz).
// Every finding becomes a file in tests/bad_inputs/.
#include <cstddef>
#include <cstdint>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return debunch::fuzz::run_target("fuzz_model", debunch::fuzz::check_model, data, size);
}
