#include "debunch/common/parallel_for.hpp"

#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

namespace debunch {

namespace {

// One call of parallel_for: lives on the caller's stack until every helper has finished.
struct Job {
  size_t count = 0;
  const std::function<void(size_t, int)>* body = nullptr;
  std::atomic<size_t> next{0};
  std::atomic<bool> failed{false};
  std::mutex mutex;  // guards the fields below
  std::condition_variable finished;
  int helpers_running = 0;
  size_t error_index = std::numeric_limits<size_t>::max();
  std::exception_ptr error;

  void work(int worker) {
    while (!failed.load(std::memory_order_acquire)) {
      const size_t i = next.fetch_add(1);
      if (i >= count) return;
      try {
        (*body)(i, worker);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(mutex);
        if (i < error_index) {
          error_index = i;
          error = std::current_exception();
        }
        failed.store(true, std::memory_order_release);
      }
    }
  }
};

// The process-wide pool: each thread waits for a job of its own (a (job, worker) pair
// handed to it by a caller); a call takes idle threads, starting new ones when too few are
// idle, so a body that calls parallel_for never waits for a thread busy with its own call.
//
// A fork()ed child has none of the pool's threads: it forgets them (never joins them) and
// starts its own on its first parallel_for, so that a program that forks after using the
// pool (Python's multiprocessing) does not hand work to threads that are not there.
class Pool {
 public:
  Pool() {
    instance_ = this;
    static const bool registered = [] {
      pthread_atfork(&Pool::before_fork, &Pool::after_fork_parent, &Pool::after_fork_child);
      return true;
    }();
    (void)registered;
  }
  ~Pool() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
      instance_ = nullptr;
      for (const auto& s : slots_) s->wake.notify_one();
    }
    for (const auto& s : slots_) s->thread.join();
  }
  Pool(const Pool&) = delete;
  Pool& operator=(const Pool&) = delete;

  // Hands `job` to `helpers` threads as workers 1 ... helpers; returns how many it could
  // start (fewer only when the system refuses a new thread: the caller then does more).
  int start(Job& job, int helpers) {
    const std::lock_guard<std::mutex> lock(mutex_);
    for (int w = 1; w <= helpers; ++w) {
      if (idle_.empty()) {
        auto slot = std::make_unique<Slot>();
        Slot* s = slot.get();
        try {
          s->thread = std::thread([this, s] { loop(*s); });
        } catch (const std::system_error&) {
          return w - 1;
        }
        slots_.push_back(std::move(slot));
        idle_.push_back(s);
      }
      Slot* s = idle_.back();
      idle_.pop_back();
      s->job = &job;
      s->worker = w;
      s->wake.notify_one();
    }
    return helpers;
  }

 private:
  struct Slot {
    std::thread thread;
    std::condition_variable wake;
    Job* job = nullptr;  // guarded by Pool::mutex_
    int worker = 0;
  };

  void loop(Slot& s) {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      s.wake.wait(lock, [&] { return s.job != nullptr || stop_; });
      if (s.job == nullptr) return;  // stopping
      Job& job = *s.job;
      const int worker = s.worker;
      lock.unlock();
      job.work(worker);
      lock.lock();
      s.job = nullptr;
      idle_.push_back(&s);  // idle before the caller hears of it: its next call may reuse it
      lock.unlock();
      {
        // Notified under the job's lock: the caller cannot return (and free the job) until
        // this thread has let go of it.
        const std::lock_guard<std::mutex> job_lock(job.mutex);
        if (--job.helpers_running == 0) job.finished.notify_one();
      }
      lock.lock();
    }
  }

  // The pool's lock is held across fork(), so the child's copy is in a known state.
  static void before_fork() {
    if (instance_ != nullptr) instance_->mutex_.lock();
  }
  static void after_fork_parent() {
    if (instance_ != nullptr) instance_->mutex_.unlock();
  }
  static void after_fork_child() {
    if (instance_ == nullptr) return;
    for (auto& s : instance_->slots_) (void)s.release();  // their threads are the parent's: leaked, not joined
    instance_->slots_.clear();
    instance_->idle_.clear();
    instance_->mutex_.unlock();
  }

  static inline Pool* instance_ = nullptr;
  std::mutex mutex_;
  std::vector<std::unique_ptr<Slot>> slots_;
  std::vector<Slot*> idle_;
  bool stop_ = false;
};

Pool& pool() {
  static Pool p;
  return p;
}

}  // namespace

int parallel_workers(size_t count, int threads) {
  if (threads <= 1 || count <= 1) return 1;
  return static_cast<int>(std::min(count, static_cast<size_t>(threads)));
}

void parallel_for(size_t count, int threads, const std::function<void(size_t index, int worker)>& body) {
  const int workers = parallel_workers(count, threads);
  if (workers == 1) {
    for (size_t i = 0; i < count; ++i) body(i, 0);
    return;
  }
  Job job;
  job.count = count;
  job.body = &body;
  job.helpers_running = workers - 1;
  const int started = pool().start(job, workers - 1);
  if (started < workers - 1) {
    const std::lock_guard<std::mutex> lock(job.mutex);
    job.helpers_running -= workers - 1 - started;
  }
  job.work(0);
  std::unique_lock<std::mutex> lock(job.mutex);
  job.finished.wait(lock, [&] { return job.helpers_running == 0; });
  if (job.error) std::rethrow_exception(job.error);
}

}  // namespace debunch
