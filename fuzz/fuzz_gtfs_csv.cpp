// libFuzzer target: the GTFS CSV reader (model.md §10, robust reading): chunked vs byte-by-byte
// reading, the time parser, and the write-back round trip (fuzz_support.hpp).
// Run: fuzz/run.sh gtfs_csv SECONDS (builds build-fuzz).
// Every finding becomes a file in tests/bad_inputs/ (prefix gtfs-csv-).
#include <cstddef>
#include <cstdint>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return debunch::fuzz::run_target("fuzz_gtfs_csv", debunch::fuzz::check_gtfs_csv, data, size);
}
