// The one thread loop: a TaskRunner whose helper threads live as long as it
// does, and ParallelFor / ParallelForStatus, which run one batch on a runner
// of their own. Results are deterministic when fn(i) writes only to slot i
// of its output. Every call returns when all its tasks are done.
#ifndef MOTIONSEARCH_COMMON_UTIL_PARALLEL_H_
#define MOTIONSEARCH_COMMON_UTIL_PARALLEL_H_

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/status/status.h"

namespace motionsearch {

// Lowers the calling thread's scheduling priority (nice 10, Linux's
// per-thread nice; threads it starts inherit it), so that background CPU
// work (a writer's encoding and merging, a replica's refresh) yields to
// searches on a busy machine instead of raising their latency. Best effort:
// a failure is ignored.
void LowerThreadPriority();

// Runs batches of tasks on the calling thread and `threads - 1` helpers that
// live as long as the runner. Run returns once every task has run; a helper
// that wakes late finds nothing left, so the caller never waits on a helper
// that had not started (spawning and joining threads per batch did: about a
// scheduler delay per batch on a busy machine, more than the work saved).
// One Run at a time.
class TaskRunner {
 public:
  explicit TaskRunner(int threads);
  ~TaskRunner();
  TaskRunner(const TaskRunner&) = delete;
  TaskRunner& operator=(const TaskRunner&) = delete;

  // fn(0) .. fn(tasks - 1), in any order and on any thread.
  void Run(int64_t tasks, const std::function<void(int64_t)>& fn);

 private:
  void Work(std::unique_lock<std::mutex>& lock);
  void Help();

  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable finished_;
  const std::function<void(int64_t)>* fn_ = nullptr;  // the batch being run, if any
  int64_t tasks_ = 0;
  int64_t next_ = 0;
  int64_t unfinished_ = 0;
  bool stopping_ = false;
  std::vector<std::thread> helpers_;
};

// Runs fn(0) .. fn(n-1) on `threads` threads (the caller's among them),
// handing out indices one at a time.
void ParallelFor(int64_t n, int threads, const std::function<void(int64_t)>& fn);

// As ParallelFor, for work that can fail: after the first error no further
// body is started, and the result is the error of the lowest failed index
// (OK when every body returned OK).
absl::Status ParallelForStatus(int64_t n, int threads, const std::function<absl::Status(int64_t)>& body);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_UTIL_PARALLEL_H_
