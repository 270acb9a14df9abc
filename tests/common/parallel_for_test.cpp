// parallel_for over the process-wide pool: every index once, the lowest-index error rule,
// and an evaluation that is byte-identical for any thread count.
#include "debunch/common/parallel_for.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "debunch/control/controllers.hpp"
#include "debunch/eval/evaluation.hpp"
#include "support/test_scenarios.hpp"

namespace debunch {
namespace {

TEST(ParallelFor, EveryIndexRunsExactlyOnce) {
  for (const int threads : {1, 2, 7}) {
    for (const size_t count : {size_t{0}, size_t{1}, size_t{1000}}) {
      std::vector<std::atomic<int>> runs(count);
      std::atomic<int> bad_worker{0};
      const int workers = parallel_workers(count, threads);
      parallel_for(count, threads, [&](size_t i, int w) {
        if (w < 0 || w >= workers) ++bad_worker;
        ++runs[i];
      });
      for (size_t i = 0; i < count; ++i) EXPECT_EQ(runs[i].load(), 1) << "threads " << threads << ", index " << i;
      EXPECT_EQ(bad_worker.load(), 0) << "threads " << threads << ", count " << count;
    }
  }
}

TEST(ParallelFor, WorkersAreCappedByCountAndThreads) {
  EXPECT_EQ(parallel_workers(0, 4), 1);
  EXPECT_EQ(parallel_workers(1, 4), 1);
  EXPECT_EQ(parallel_workers(3, 4), 3);
  EXPECT_EQ(parallel_workers(1000, 7), 7);
  EXPECT_EQ(parallel_workers(1000, 0), 1);
  EXPECT_EQ(parallel_workers(1000, -3), 1);
}

TEST(ParallelFor, OneThreadRunsInlineInIndexOrder) {
  std::vector<size_t> order;
  const std::thread::id caller = std::this_thread::get_id();
  bool elsewhere = false;
  parallel_for(50, 1, [&](size_t i, int w) {
    order.push_back(i);
    elsewhere = elsewhere || w != 0 || std::this_thread::get_id() != caller;
  });
  ASSERT_EQ(order.size(), 50u);
  for (size_t i = 0; i < order.size(); ++i) EXPECT_EQ(order[i], i);
  EXPECT_FALSE(elsewhere);
}

TEST(ParallelFor, NoTwoRunningBodiesShareAWorker) {
  std::vector<std::atomic<int>> busy(7);
  std::atomic<int> clashes{0};
  parallel_for(2000, 7, [&](size_t, int w) {
    if (busy[static_cast<size_t>(w)].fetch_add(1) != 0) ++clashes;
    busy[static_cast<size_t>(w)].fetch_sub(1);
  });
  EXPECT_EQ(clashes.load(), 0);
}

TEST(ParallelFor, TheLowestIndexExceptionWins) {
  // Several indices throw, each its own message; whatever the threads, the lowest one's
  // exception comes out, and every index below it has run.
  for (const int threads : {1, 2, 7}) {
    for (int repeat = 0; repeat < 20; ++repeat) {
      std::vector<std::atomic<int>> runs(1000);
      try {
        parallel_for(1000, threads, [&](size_t i, int) {
          ++runs[i];
          if (i == 613 || i == 977) throw std::runtime_error("index " + std::to_string(i));
          if (i == 137) throw std::invalid_argument("index 137");
          if (i == 401) throw std::logic_error("index 401");
        });
        ADD_FAILURE() << "nothing thrown";
      } catch (const std::invalid_argument& e) {
        EXPECT_STREQ(e.what(), "index 137");
      } catch (const std::exception& e) {
        ADD_FAILURE() << "threads " << threads << ": " << e.what();
      }
      for (size_t i = 0; i <= 137; ++i) ASSERT_EQ(runs[i].load(), 1) << "threads " << threads << ", index " << i;
      for (size_t i = 0; i < runs.size(); ++i) ASSERT_LE(runs[i].load(), 1);
    }
  }
}

TEST(ParallelFor, StartedBodiesFinishBeforeTheRethrow) {
  std::atomic<int> running{0}, finished{0};
  std::atomic<int> started{0};
  EXPECT_THROW(parallel_for(100, 4,
                            [&](size_t i, int) {
                              ++started;
                              ++running;
                              if (i == 0) {
                                --running;
                                throw std::runtime_error("first");
                              }
                              std::this_thread::sleep_for(std::chrono::milliseconds(2));
                              --running;
                              ++finished;
                            }),
               std::runtime_error);
  EXPECT_EQ(running.load(), 0);
  EXPECT_EQ(finished.load() + 1, started.load());
}

TEST(ParallelFor, NestedCallsDoNotWaitForEachOther) {
  // Every outer body (on the pool) runs an inner parallel_for: the pool grows instead.
  std::vector<std::atomic<int>> runs(8 * 50);
  parallel_for(8, 4, [&](size_t outer, int) {
    parallel_for(50, 3, [&](size_t inner, int) { ++runs[outer * 50 + inner]; });
  });
  for (const auto& r : runs) EXPECT_EQ(r.load(), 1);
}

#if defined(__SANITIZE_THREAD__)
#define DEBUNCH_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define DEBUNCH_TSAN 1
#endif
#endif

TEST(ParallelFor, AForkedChildStartsItsOwnThreads) {
#ifdef DEBUNCH_TSAN
  GTEST_SKIP() << "ThreadSanitizer does not support threads started after a multi-threaded fork";
#else
  parallel_for(100, 3, [](size_t, int) {});  // the pool has threads now
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {  // the child: the parent's pool threads are not here
    alarm(30);  // a child that waits for its parent's threads dies instead of hanging the test
    std::atomic<int> sum{0};
    parallel_for(100, 3, [&](size_t i, int) { sum += static_cast<int>(i); });
    _exit(sum.load() == 4950 ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
#endif
}

TEST(ParallelFor, EvaluationIsByteIdenticalForOneAndTwoThreads) {
  const Schedule schedule(testing::beijing(19, 2));
  const std::vector<NamedController> controllers = {make_controller("none", {}), make_controller("headway", {}),
                                                    make_controller("mpc", {})};
  const std::vector<uint64_t> seeds = {0, 1, 2, 3, 4, 5, 6, 7};
  const Evaluation one = evaluate(schedule, controllers, seeds, {}, 1);
  const Evaluation two = evaluate(schedule, controllers, seeds, {}, 2);
  EXPECT_EQ(evaluation_seeds_csv(one), evaluation_seeds_csv(two));
  EXPECT_EQ(evaluation_csv(one), evaluation_csv(two));
  ASSERT_EQ(one.measures.size(), controllers.size());
  EXPECT_EQ(one.measures[0].size(), seeds.size());
}

}  // namespace
}  // namespace debunch
