// Bounds every reader enforces, so that a hostile or broken file gets a clear
// error instead of exhausting memory or time. Documented in docs/import.md.
#ifndef MOTIONSEARCH_COMMON_IMPORT_LIMITS_H_
#define MOTIONSEARCH_COMMON_IMPORT_LIMITS_H_

#include <cstdint>

#include "common/util/stop.h"

namespace motionsearch {

struct ImportLimits {
  int64_t max_file_bytes = int64_t{1} << 30;  // 1 GiB of text
  int max_frames = 2'000'000;                  // 4.6 hours at 120 fps
  int max_joints = 1024;
  // frames x joints: the motion model keeps 56 bytes per joint per frame, so
  // this caps one motion at about 2.8 GB even where frames and joints are
  // each within their own limits.
  int64_t max_joint_frames = 50'000'000;
  // Frame Time bounds, seconds: 1000 fps down to 1 fps.
  double min_frame_time = 0.001;
  double max_frame_time = 1.0;
  // Polled while frames are read (not owned; may be null): a server's
  // request stops reading once its deadline passes or its caller goes away,
  // and the reader returns the token's StopStatus.
  const StopToken* stop = nullptr;
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_IMPORT_LIMITS_H_
