#include "common/util/background_thread.h"

#include "common/util/parallel.h"

namespace motionsearch {

BackgroundThread::BackgroundThread(std::chrono::milliseconds interval, std::function<void()> step,
                                   bool low_priority)
    : interval_(interval), step_(std::move(step)), thread_([this, low_priority] { Run(low_priority); }) {}

BackgroundThread::~BackgroundThread() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void BackgroundThread::Wake() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    woken_ = true;
  }
  wake_.notify_all();
}

void BackgroundThread::Run(bool low_priority) {
  if (low_priority) LowerThreadPriority();
  const auto ready = [this] { return woken_ || stopping_; };
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    if (interval_ == kOnlyWhenWoken) {
      wake_.wait(lock, ready);
    } else {
      wake_.wait_for(lock, interval_, ready);
    }
    if (stopping_) return;
    woken_ = false;
    lock.unlock();
    step_();
    lock.lock();
  }
}

}  // namespace motionsearch
