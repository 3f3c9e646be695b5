// A thread that runs one step of background work over and over: every
// `interval`, and at once when woken, until it is destroyed. The writer's
// merges, a replica's refreshes and a coordinator's library follower are
// each one step on one of these.
// Thread-safety: Wake may be called from any thread; the step runs only on
// this thread, so state only the step touches needs no lock.
#ifndef MOTIONSEARCH_COMMON_UTIL_BACKGROUND_THREAD_H_
#define MOTIONSEARCH_COMMON_UTIL_BACKGROUND_THREAD_H_

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

namespace motionsearch {

class BackgroundThread {
 public:
  // Only when woken: no interval.
  static constexpr std::chrono::milliseconds kOnlyWhenWoken = std::chrono::milliseconds::max();

  // Starts the thread; `step` runs first after `interval` (or a Wake). With
  // `low_priority` the thread runs at nice 10 (LowerThreadPriority), so that
  // its work yields to searches.
  BackgroundThread(std::chrono::milliseconds interval, std::function<void()> step, bool low_priority);
  // Finishes the step that runs, if any, and starts no other.
  ~BackgroundThread();
  BackgroundThread(const BackgroundThread&) = delete;
  BackgroundThread& operator=(const BackgroundThread&) = delete;

  // Runs the step once more soon (once however often it is called before).
  void Wake();

 private:
  void Run(bool low_priority);

  const std::chrono::milliseconds interval_;
  const std::function<void()> step_;
  std::mutex mu_;
  std::condition_variable wake_;
  bool woken_ = false;     // guarded by mu_
  bool stopping_ = false;  // guarded by mu_
  std::thread thread_;     // last: started once the rest is set
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_UTIL_BACKGROUND_THREAD_H_
