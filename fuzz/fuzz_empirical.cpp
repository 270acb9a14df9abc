// libFuzzer target: empirical delay CSV (model.md §2.3) for 3 segments, then validated and
// run as the tiny line's delay source.
// Run: fuzz/run.sh empirical SECONDS (builds build-fuzz).
// Every finding becomes a file in tests/bad_inputs/.
#include <cstddef>
#include <cstdint>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return debunch::fuzz::run_target("fuzz_empirical", debunch::fuzz::check_empirical, data, size);
}
