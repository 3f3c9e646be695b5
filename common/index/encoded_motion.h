// A motion as the index keeps it: per body node, its pattern index list —
// the pattern of every segment, with the segment's frame range in the
// source take (the paper's section 3.3) — and its compact per-frame features
// at the canonical rate (frame_features.h), for frame-level refinement. Encoding one motion against an
// existing library needs no re-clustering: it is how motions are indexed,
// how new ones are ingested, and how queries are prepared.
// Thread-safety: EncodeMotion may run on many threads against one library.
#ifndef MOTIONSEARCH_COMMON_INDEX_ENCODED_MOTION_H_
#define MOTIONSEARCH_COMMON_INDEX_ENCODED_MOTION_H_

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/body/hierarchy.h"
#include "common/body/features.h"
#include "common/body/rig_map.h"
#include "common/index/frame_features.h"
#include "common/library/pattern_library.h"
#include "common/library/segment_vectors.h"
#include "common/motion/motion.h"
#include "common/util/stop.h"

namespace motionsearch {

struct PatternEntry {
  int32_t pattern = 0;
  int32_t begin = 0;  // first frame of the segment, in the source take's frames
  int32_t end = 0;    // one past the last

  bool operator==(const PatternEntry&) const = default;
};

// What the index remembers of a take besides its patterns.
struct MotionInfo {
  std::string id;
  std::string source_path;
  double fps = 0;  // the source take's
  int32_t num_frames = 0;

  static MotionInfo Of(const Motion& m) { return {m.id, m.source_path, m.fps, m.num_frames}; }
  bool operator==(const MotionInfo&) const = default;
};

struct EncodedMotion {
  MotionInfo info;
  std::array<std::vector<PatternEntry>, kNumBodyNodes> lists;
  // One row per canonical frame, CanonicalFrameCount(info.num_frames, info.fps, canonical_fps) rows.
  FrameFeatures features;

  bool operator==(const EncodedMotion&) const = default;
};

// How well a library fits encoded takes (docs/repository.md, "Library
// drift"): over their segments, each one's distance to the pattern it was
// given, as a share of the radius the patterns were clustered to
// (PatternLibrary::ClusterRadius). A library built from the takes has a mean
// near or below 1; takes unlike any it was built from push it up.
struct DriftStats {
  int64_t takes = 0;
  int64_t segments = 0;
  double sum_fit = 0;     // sum over segments of distance / the node's radius
  int64_t outliers = 0;   // segments farther than the radius
  double mean_fit() const { return segments ? sum_fit / segments : 0; }
  double outlier_share() const { return segments ? static_cast<double>(outliers) / segments : 0; }
  void Add(const DriftStats& o) {
    takes += o.takes, segments += o.segments, sum_fit += o.sum_fit, outliers += o.outliers;
  }
  bool operator==(const DriftStats&) const = default;
};

// Segments, normalizes and looks up every node of `motion`. `rig` must be
// resolved for motion.skeleton. Fails only on a motion too short to segment
// (fewer than 2 frames at the canonical rate).
// `stop` (may be null) is checked before each node: once it fires, its StopStatus.
absl::StatusOr<EncodedMotion> EncodeMotion(const Motion& motion, const ResolvedRig& rig, const PatternLibrary& library,
                                           const StopToken* stop = nullptr);

// The same from features already at the library's canonical rate
// (CanonicalFeatures). `cuts`, when given, are the motion's segment
// boundaries as SegmentNode finds them with this library (the library
// builder hands them out), so they are not computed again.
// `fit`, when given, receives how well the library fits the motion (one take).
absl::StatusOr<EncodedMotion> EncodeFeatures(const FeatureMatrix& canonical, const MotionInfo& info,
                                             const PatternLibrary& library, const MotionCuts* cuts = nullptr,
                                             const StopToken* stop = nullptr, DriftStats* fit = nullptr);

// DataLoss naming the motion and node when a stored motion's lists name a
// pattern the library lacks (a shard file made by hand, or for another
// library under the same id), or naming the motion when its per-frame
// features are not in the library's layout or not one row per canonical
// frame, before a searcher scores it.
absl::Status CheckMotionPatterns(const EncodedMotion& motion, const PatternLibrary& library);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_INDEX_ENCODED_MOTION_H_
