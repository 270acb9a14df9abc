// Work spread over the threads of one process: one parallel_for over one persistent,
// process-wide thread pool (src/common/parallel_for.cpp). Every fan-out of the library
// (seeds, bound jobs, episodes, ES tasks, models) goes through it; work spread over
// processes (MPI ranks) is parallel.hpp's.
//
// The pattern every user follows: results go to slots preallocated by index, so they do not
// depend on which thread ran which index, and outputs are byte-identical whatever the
// thread count. State a body reuses across indices (simulators, controllers) is kept per
// worker: `worker` is in [0, parallel_workers(count, threads)) and no two bodies running at
// the same time share it.
#pragma once

#include <cstddef>
#include <functional>

namespace debunch {

// The number of distinct workers parallel_for(count, threads, ...) uses:
// min(threads, count), at least 1. The caller is worker 0.
int parallel_workers(size_t count, int threads);

// Calls body(index, worker) once for every index in [0, count).
//
// threads <= 1 (or count <= 1): inline in the caller, in index order, as worker 0.
// Otherwise the caller (worker 0) and parallel_workers(count, threads) - 1 threads of the
// pool claim indices in order from one atomic counter. The pool is created on first use,
// grown when a call needs more idle threads than it has (a body may call parallel_for
// itself: the inner call takes other threads), and joined at exit.
//
// The error rule: once a body throws, no further index is claimed; every body already
// started runs to its end, and then the exception of the lowest index that threw is
// rethrown (the others are dropped). Indices are claimed in order, so every index below
// one that threw has run: with deterministic bodies the exception is the one a serial loop
// would have thrown, whatever the thread count.
void parallel_for(size_t count, int threads, const std::function<void(size_t index, int worker)>& body);

}  // namespace debunch
