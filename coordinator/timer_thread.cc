#include "coordinator/timer_thread.h"

#include <thread>

namespace motionsearch::coordinator {

TimerThread& TimerThread::Shared() {
  // Never destroyed: calls may still arm timers while the process exits.
  static TimerThread* const timers = new TimerThread();
  return *timers;
}

TimerThread::TimerThread() { std::thread([this] { Run(); }).detach(); }

void TimerThread::At(Clock::time_point when, std::function<void()> fn) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    entries_.push({when, next_order_++, std::move(fn)});
  }
  changed_.notify_one();
}

void TimerThread::Run() {
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    if (entries_.empty()) {
      changed_.wait(lock);
      continue;
    }
    const Clock::time_point when = entries_.top().when;
    if (Clock::now() < when) {
      changed_.wait_until(lock, when);
      continue;
    }
    std::function<void()> fn = std::move(const_cast<Entry&>(entries_.top()).fn);
    entries_.pop();
    lock.unlock();
    fn();
    fn = nullptr;  // what it holds is released outside the lock too
    lock.lock();
  }
}

}  // namespace motionsearch::coordinator
