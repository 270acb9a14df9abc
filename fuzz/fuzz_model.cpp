// libFuzzer target: model JSON (SPEC 4), its round trip and its decisions on the tiny
// line.
// Run: fuzz/run.sh model SECONDS (builds build-fuzz).
// Every finding becomes a file in tests/bad_inputs/.
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    debunch::fuzz::check_model(std::string_view(reinterpret_cast<const char*>(data), size));
  } catch (const debunch::fuzz::Violation& v) {
    std::fprintf(stderr, "fuzz_model: invariant violated: %s\n", v.what());
    std::abort();
  }
  return 0;
}
