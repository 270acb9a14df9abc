// Work spread over processes with MPI (mpirun, srun), behind one small interface so that
// nothing else in the library knows about MPI. Built with Open MPI when CMake finds it
// (src/common/parallel_mpi.cpp); otherwise, or when the process was not started by an MPI
// launcher, there is one process of rank 0 (src/common/parallel_serial.cpp) and every call
// below is trivial.
//
// The pattern every user follows: every rank does the same deterministic set-up, works on
// its share of the units (share()), and all_gather() gives every rank every result, in
// rank order, so that results are assembled exactly as one process would (byte-identical
// outputs). Only rank 0 writes files and prints (the others' stdout goes to /dev/null).
#pragma once

#include <algorithm>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace debunch::parallel {

// Starts MPI for the life of the object when the build has MPI and the environment shows
// an MPI launcher (OMPI_COMM_WORLD_SIZE, PMIX_RANK or PMI_RANK); else does nothing.
class Session {
 public:
  Session(int& argc, char**& argv);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
};

bool built_with_mpi();
int rank();        // 0 ... size() - 1
int size();        // processes working together (1 without MPI)
int local_size();  // of them, on this machine (to share its cores between them)
inline bool root() { return rank() == 0; }

// Rank r's contiguous share [begin, end) of n units: the first n % size ranks take one
// more. Equal-cost units give every rank the same work.
inline std::pair<size_t, size_t> share(size_t n, int r, int ranks) {
  const size_t k = static_cast<size_t>(ranks), q = n / k, extra = n % k, i = static_cast<size_t>(r);
  const size_t begin = i * q + std::min(i, extra);
  return {begin, begin + q + (i < extra ? 1 : 0)};
}
inline std::pair<size_t, size_t> share(size_t n) { return share(n, rank(), size()); }

// Every rank passes its values and gets every rank's, indexed by rank. One collective:
// every rank must call it the same number of times.
std::vector<std::vector<double>> all_gather(const std::vector<double>& mine);

// Threads a rank should use when the user asked for `requested` (<= 0: all): the
// machine's hardware threads divided among the ranks on it.
int default_threads(int requested);

// Ends the command after an error: prints "debunch: <message>" to stderr and returns
// `code` with one process; with several, ends every rank (MPI_Abort with `code`) after
// printing. A rank other than 0 waits a moment first, so that an error every rank meets
// (a bad input) is printed once, by rank 0.
int fail(const std::string& message, int code);

}  // namespace debunch::parallel
