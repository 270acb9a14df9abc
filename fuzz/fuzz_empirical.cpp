// libFuzzer target: empirical delay CSV (SPEC 2.3) for 3 segments, then validated and
// run as the tiny line's delay source.
// Run: fuzz/run.sh empirical SECONDS (builds build-fuzz).
// Every finding becomes a file in tests/bad_inputs/.
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    debunch::fuzz::check_empirical(std::string_view(reinterpret_cast<const char*>(data), size));
  } catch (const debunch::fuzz::Violation& v) {
    std::fprintf(stderr, "fuzz_empirical: invariant violated: %s\n", v.what());
    std::abort();
  }
  return 0;
}
