// The writer coordinator's merging (docs/repository.md): one thread that
// runs IndexWriter::MergeIfNeeded each time it is woken (after a commit),
// so that adds are acknowledged without waiting for a merge, and small
// segments do not pile up. Wakes that come while a merge runs fold into one
// more pass.
//
// Thread-safety: Wake may be called from any thread.
#ifndef MOTIONSEARCH_COORDINATOR_BACKGROUND_MERGE_H_
#define MOTIONSEARCH_COORDINATOR_BACKGROUND_MERGE_H_

#include "common/index/index_writer.h"
#include "common/util/background_thread.h"

namespace motionsearch::coordinator {

class BackgroundMerge {
 public:
  // `writer` must outlive this.
  explicit BackgroundMerge(IndexWriter* writer);

  void Wake() { thread_.Wake(); }

 private:
  void MergeOnce();

  IndexWriter* const writer_;
  // Last: destroyed first, finishing the merge that runs, if any.
  BackgroundThread thread_;
};

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_BACKGROUND_MERGE_H_
