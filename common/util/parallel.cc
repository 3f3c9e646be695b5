#include "common/util/parallel.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>

namespace motionsearch {

void LowerThreadPriority() {
  // On Linux a thread id names one thread for setpriority.
  setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
}

TaskRunner::TaskRunner(int threads) {
  for (int i = 1; i < threads; ++i) helpers_.emplace_back([this] { Help(); });
}

TaskRunner::~TaskRunner() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (std::thread& helper : helpers_) helper.join();
}

void TaskRunner::Run(int64_t tasks, const std::function<void(int64_t)>& fn) {
  if (helpers_.empty() || tasks <= 1) {
    for (int64_t t = 0; t < tasks; ++t) fn(t);
    return;
  }
  std::unique_lock<std::mutex> lock(mutex_);
  fn_ = &fn;
  tasks_ = tasks;
  next_ = 0;
  unfinished_ = tasks;
  wake_.notify_all();
  Work(lock);
  finished_.wait(lock, [&] { return unfinished_ == 0; });
  fn_ = nullptr;
}

// Called with the lock held; runs (unlocked) tasks until none is left.
void TaskRunner::Work(std::unique_lock<std::mutex>& lock) {
  while (fn_ != nullptr && next_ < tasks_) {
    const std::function<void(int64_t)>& fn = *fn_;
    const int64_t task = next_++;
    lock.unlock();
    fn(task);
    lock.lock();
    if (--unfinished_ == 0) finished_.notify_one();
  }
}

void TaskRunner::Help() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    wake_.wait(lock, [&] { return stopping_ || (fn_ != nullptr && next_ < tasks_); });
    if (stopping_) return;
    Work(lock);
  }
}

void ParallelFor(int64_t n, int threads, const std::function<void(int64_t)>& fn) {
  TaskRunner runner(static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(threads, n))));
  runner.Run(n, fn);
}

absl::Status ParallelForStatus(int64_t n, int threads, const std::function<absl::Status(int64_t)>& body) {
  std::vector<absl::Status> results(static_cast<size_t>(std::max<int64_t>(n, 0)));
  std::atomic<bool> failed{false};
  ParallelFor(n, threads, [&](int64_t i) {
    if (failed) return;
    results[i] = body(i);
    if (!results[i].ok()) failed = true;
  });
  for (const absl::Status& s : results) {
    if (!s.ok()) return s;
  }
  return absl::OkStatus();
}

}  // namespace motionsearch
