// The one-process implementation of parallel.hpp (a build without MPI).
#include <cstdio>
#include <thread>

#include "debunch/common/parallel.hpp"

namespace debunch::parallel {

Session::Session(int& /*argc*/, char**& /*argv*/) {}
Session::~Session() = default;

bool built_with_mpi() { return false; }
int rank() { return 0; }
int size() { return 1; }
int local_size() { return 1; }

std::vector<std::vector<double>> all_gather(const std::vector<double>& mine) { return {mine}; }

int default_threads(int requested) {
  if (requested > 0) return requested;
  return static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
}

int fail(const std::string& message, int code) {
  std::fprintf(stderr, "debunch: %s\n", message.c_str());
  return code;
}

}  // namespace debunch::parallel
