#include "coordinator/background_merge.h"

#include <cstdio>

#include "absl/strings/str_format.h"

namespace motionsearch::coordinator {

BackgroundMerge::BackgroundMerge(IndexWriter* writer) : writer_(writer), thread_([this] { Run(); }) {}

BackgroundMerge::~BackgroundMerge() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void BackgroundMerge::Wake() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    pending_ = true;
  }
  wake_.notify_all();
}

void BackgroundMerge::Run() {
  LowerThreadPriority();
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    wake_.wait(lock, [this] { return pending_ || stopping_; });
    if (stopping_) return;
    pending_ = false;
    lock.unlock();
    absl::StatusOr<int> merged = writer_->MergeIfNeeded();
    // A failed merge loses nothing (the segments it would replace stay
    // named by the current generation); the next commit tries again.
    if (!merged.ok()) {
      absl::FPrintF(stderr, "motionsearch-coordinator: merge failed, will retry after the next commit: %s\n",
                    merged.status().message());
    } else if (*merged > 0) {
      absl::FPrintF(stderr, "motionsearch-coordinator: merged segments in %d commit(s), generation %d\n", *merged,
                    writer_->current().number);
    }
    lock.lock();
  }
}

}  // namespace motionsearch::coordinator
