// One process-wide thread that runs callbacks at given times: the hedge
// timers of shard calls. (grpc::Alarm's callback form is not safe when Set
// and Cancel race, which they do here.) A callback should be quick and must
// not block; there is no cancellation: a callback checks whether it is
// still wanted (e.g. through a weak pointer).
//
// Thread-safety: At may be called from any thread.
#ifndef MOTIONSEARCH_COORDINATOR_TIMER_THREAD_H_
#define MOTIONSEARCH_COORDINATOR_TIMER_THREAD_H_

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <queue>
#include <vector>

namespace motionsearch::coordinator {

class TimerThread {
 public:
  using Clock = std::chrono::system_clock;

  // The process's timer thread, started on first use and never stopped.
  static TimerThread& Shared();

  // Runs `fn` on the timer thread at `when` (at once if it has passed).
  void At(Clock::time_point when, std::function<void()> fn);

 private:
  TimerThread();
  void Run();

  struct Entry {
    Clock::time_point when;
    uint64_t order;  // FIFO among equal times
    std::function<void()> fn;
    bool operator>(const Entry& other) const {
      return when != other.when ? when > other.when : order > other.order;
    }
  };
  std::mutex mu_;
  std::condition_variable changed_;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> entries_;
  uint64_t next_order_ = 0;
};

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_TIMER_THREAD_H_
