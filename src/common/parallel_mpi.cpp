// The MPI implementation of parallel.hpp (Open MPI; any MPI-3 library would do).
#include <mpi.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include "debunch/common/parallel.hpp"

namespace debunch::parallel {

namespace {

bool active = false;  // MPI_Init was called by a Session
int my_rank = 0;
int ranks = 1;
int node_ranks = 1;

bool launched_by_mpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"})
    if (std::getenv(v) != nullptr) return true;
  return false;
}

}  // namespace

Session::Session(int& argc, char**& argv) {
  if (!launched_by_mpi()) return;
  int provided = 0;
  // Threads run simulations inside a rank; only the main thread calls MPI.
  MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);
  active = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &my_rank);
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  MPI_Comm node = MPI_COMM_NULL;
  MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, my_rank, MPI_INFO_NULL, &node);
  MPI_Comm_size(node, &node_ranks);
  MPI_Comm_free(&node);
  // Rank 0 speaks for all.
  if (my_rank != 0 && std::freopen("/dev/null", "w", stdout) == nullptr) std::fclose(stdout);
}

Session::~Session() {
  if (!active) return;
  std::fflush(stdout);
  MPI_Finalize();
  active = false;
}

bool built_with_mpi() { return true; }
int rank() { return my_rank; }
int size() { return ranks; }
int local_size() { return node_ranks; }

std::vector<std::vector<double>> all_gather(const std::vector<double>& mine) {
  if (ranks == 1) return {mine};
  const int count = static_cast<int>(mine.size());
  std::vector<int> counts(static_cast<size_t>(ranks));
  MPI_Allgather(&count, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
  std::vector<int> offsets(static_cast<size_t>(ranks), 0);
  for (size_t r = 1; r < offsets.size(); ++r) offsets[r] = offsets[r - 1] + counts[r - 1];
  std::vector<double> all(static_cast<size_t>(offsets.back() + counts.back()));
  MPI_Allgatherv(mine.data(), count, MPI_DOUBLE, all.data(), counts.data(), offsets.data(), MPI_DOUBLE,
                 MPI_COMM_WORLD);
  std::vector<std::vector<double>> out(static_cast<size_t>(ranks));
  for (size_t r = 0; r < out.size(); ++r)
    out[r].assign(all.begin() + offsets[r], all.begin() + offsets[r] + counts[r]);
  return out;
}

int default_threads(int requested) {
  if (requested > 0) return requested;
  const int hw = static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
  return std::max(1, hw / node_ranks);
}

int fail(const std::string& message, int code) {
  if (ranks > 1 && my_rank != 0) std::this_thread::sleep_for(std::chrono::seconds(1));
  std::fprintf(stderr, "debunch: %s\n", message.c_str());
  if (ranks == 1) return code;
  std::fflush(stderr);
  MPI_Abort(MPI_COMM_WORLD, code);
  return code;
}

}  // namespace debunch::parallel
