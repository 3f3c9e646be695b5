// The writer coordinator's merging (docs/repository.md): one thread that
// runs IndexWriter::MergeIfNeeded each time it is woken (after a commit),
// so that adds are acknowledged without waiting for a merge, and small
// segments do not pile up. Wakes that come while a merge runs fold into one
// more pass.
//
// Thread-safety: Wake may be called from any thread.
#ifndef MOTIONSEARCH_COORDINATOR_BACKGROUND_MERGE_H_
#define MOTIONSEARCH_COORDINATOR_BACKGROUND_MERGE_H_

#include <condition_variable>
#include <mutex>
#include <thread>

#include "common/index/index_writer.h"
#include "common/util/parallel.h"  // LowerThreadPriority

namespace motionsearch::coordinator {

class BackgroundMerge {
 public:
  // `writer` must outlive this.
  explicit BackgroundMerge(IndexWriter* writer);
  // Finishes the merge that runs, if any; starts no other.
  ~BackgroundMerge();
  BackgroundMerge(const BackgroundMerge&) = delete;
  BackgroundMerge& operator=(const BackgroundMerge&) = delete;

  void Wake();

 private:
  void Run();

  IndexWriter* const writer_;
  std::mutex mu_;
  std::condition_variable wake_;
  bool pending_ = false;   // guarded by mu_
  bool stopping_ = false;  // guarded by mu_
  std::thread thread_;
};

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_BACKGROUND_MERGE_H_
