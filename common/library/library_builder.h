// Builds a pattern library from the joint-angle features of many motions
// (the paper's sections 3.2-3.3): per node, a frame projection, PPCA
// segmentation, cubic-spline normalization to the node's reference length
// (the mean segment length), a segment projection, and adaptive K-means
// whose means are the patterns. Nodes are built in parallel; the result does
// not depend on the thread count.
#ifndef MOTIONSEARCH_COMMON_LIBRARY_LIBRARY_BUILDER_H_
#define MOTIONSEARCH_COMMON_LIBRARY_LIBRARY_BUILDER_H_

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/body/features.h"
#include "common/library/params.h"
#include "common/library/pattern_library.h"
#include "common/library/segment_vectors.h"

namespace motionsearch {

// Called from worker threads (serialized by the caller's own lock if needed):
// `done` of `total` units of `stage` are finished.
using ProgressFn = std::function<void(absl::string_view stage, int64_t done, int64_t total)>;

struct NodeBuildStats {
  int64_t segments = 0;           // all segments of all motions
  double mean_length = 0;         // frames at the canonical rate
  double sd_length = 0;
  int64_t clustered_segments = 0; // the sample K-means saw
  int frame_dims = 0;
  int segment_dims = 0;
  int patterns = 0;
  int kmeans_steps = 0;
  double max_error_degrees = 0;   // the largest cluster error, in the units of cluster_max_error
  double seconds = 0;
};

struct LibraryBuildStats {
  std::array<NodeBuildStats, kNumBodyNodes> nodes;
};

// `motions`: canonical-rate features (CanonicalFeatures), at least one with
// 2+ frames. When `cuts` is not null it receives, per motion (in the order
// given), the segment boundaries found on the way — exactly what SegmentNode
// gives with the finished library, so encoding need not segment again.
absl::StatusOr<PatternLibrary> BuildLibrary(const std::vector<const FeatureMatrix*>& motions, const IndexParams& params,
                                            int threads, const ProgressFn& progress, LibraryBuildStats* stats,
                                            std::vector<MotionCuts>* cuts = nullptr);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_LIBRARY_LIBRARY_BUILDER_H_
