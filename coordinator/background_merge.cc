#include "coordinator/background_merge.h"

#include <cstdio>

#include "absl/strings/str_format.h"

namespace motionsearch::coordinator {

BackgroundMerge::BackgroundMerge(IndexWriter* writer)
    : writer_(writer), thread_(BackgroundThread::kOnlyWhenWoken, [this] { MergeOnce(); }, /*low_priority=*/true) {}

void BackgroundMerge::MergeOnce() {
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
}

}  // namespace motionsearch::coordinator
