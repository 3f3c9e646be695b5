// Strict BVH reader: any hierarchy, any channel order, any distinct set of 0 to 6
// channels per joint (position channels add to the joint's offset), End Sites, LF/CRLF and
// tabs, one pass over the text. Every problem is an InvalidArgument naming
// file, line and what was expected. Thread-safe (no shared state).
#ifndef MOTIONSEARCH_COMMON_IMPORT_BVH_READER_H_
#define MOTIONSEARCH_COMMON_IMPORT_BVH_READER_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/import/limits.h"
#include "common/motion/motion.h"

namespace motionsearch {

// `file` names the text in errors and becomes Motion::source_path; the id is
// the file name's stem.
absl::StatusOr<Motion> ParseBvh(absl::string_view text, absl::string_view file,
                                const ImportLimits& limits = {});
// What a BVH file declares before its frames: the hierarchy's joints and
// channels and the Frames: and Frame Time: lines, checked as ParseBvh checks
// them (the same errors), without reading a single frame line. For
// estimating a file's cost before parsing it (import_cost.h).
struct BvhHeader {
  int joints = 0;
  int channels = 0;
  int frames = 0;
  double frame_time = 0;
};
absl::StatusOr<BvhHeader> ParseBvhHeader(absl::string_view text, absl::string_view file,
                                         const ImportLimits& limits = {});
absl::StatusOr<Motion> ReadBvhFile(const std::string& path, const ImportLimits& limits = {});

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_IMPORT_BVH_READER_H_
