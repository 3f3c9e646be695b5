// The query files uploaded to the web server (POST /api/uploads), kept in
// memory so that a search can send them to the coordinator as a MotionFile:
// the most recent `max_uploads`, and no more than `max_bytes` in all (the
// newest one always stays). An upload dropped to make room is not found
// again: the page uploads it anew. Thread-safe.
#ifndef MOTIONSEARCH_WEB_SERVER_UPLOADS_H_
#define MOTIONSEARCH_WEB_SERVER_UPLOADS_H_

#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/motion/motion.h"

namespace motionsearch::web {

struct Upload {
  std::string id;           // "u1", "u2", ... in upload order
  std::string name;         // the file's name as sent: its extension gives the format
  std::string content;
  std::string asf_content;  // an .amc's skeleton, else empty
  int64_t bytes() const { return static_cast<int64_t>(content.size() + asf_content.size()); }
};

// An upload read at once with the project's importers (ParseMotionFile):
// what the page needs to play it.
struct ReadUpload {
  Motion motion;
  // The upload itself when it is a BVH file, else the take written as BVH (bvh_writer.h).
  std::string bvh;
  // Per joint of `bvh`, in file order: the leaf body node its motion
  // belongs to under the rig the search will use (ResolveRigFor), "" for a joint the rig ignores.
  std::vector<std::string> joint_nodes;
};
// InvalidArgument with the importer's "NAME:LINE: ..." message for a file
// that does not parse, or "NAME: ..." for a rig the search cannot map.
absl::StatusOr<ReadUpload> ReadUploadedFile(const Upload& upload);

class UploadStore {
 public:
  static constexpr int kDefaultMaxUploads = 16;
  static constexpr int64_t kDefaultMaxBytes = int64_t{256} << 20;

  explicit UploadStore(int max_uploads = kDefaultMaxUploads, int64_t max_bytes = kDefaultMaxBytes)
      : max_uploads_(max_uploads), max_bytes_(max_bytes) {}

  // Keeps `upload` under a new id (set in the copy kept and returned),
  // dropping the oldest uploads while the store is over its bounds.
  std::shared_ptr<const Upload> Add(Upload upload);
  // Null when `id` was never given out or has been dropped.
  std::shared_ptr<const Upload> Find(const std::string& id) const;

 private:
  const int max_uploads_;
  const int64_t max_bytes_;
  mutable absl::Mutex mu_;
  int64_t next_id_ ABSL_GUARDED_BY(mu_) = 1;
  int64_t bytes_ ABSL_GUARDED_BY(mu_) = 0;
  std::deque<std::shared_ptr<const Upload>> uploads_ ABSL_GUARDED_BY(mu_);  // oldest first
};

}  // namespace motionsearch::web

#endif  // MOTIONSEARCH_WEB_SERVER_UPLOADS_H_
