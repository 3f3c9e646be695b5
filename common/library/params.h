// Every parameter of index building and query encoding, with the defaults
// calibrated on the CMU data (docs/calibration.md). A library stores the
// parameters it was built with, and queries are encoded with those, so that a
// query is cut and normalized exactly as the indexed motions were.
// Plain values; thread-safe.
#ifndef MOTIONSEARCH_COMMON_LIBRARY_PARAMS_H_
#define MOTIONSEARCH_COMMON_LIBRARY_PARAMS_H_

#include <array>
#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/body/features.h"
#include "common/body/hierarchy.h"
#include "common/stats/kmeans.h"
#include "common/segment/ppca_segmenter.h"

namespace motionsearch {

struct IndexParams {
  // What a frame's features are (common/body/features.h, docs/features.md).
  // JSON "features": "joint_angles" or "bone_directions". A library whose
  // stored parameters lack the key was built before the choice existed: it
  // means joint_angles, whatever the default for new libraries is.
  // New libraries use bone directions: in the evaluation they find the same
  // categories as joint angles and find motion across rigs (docs/features.md).
  FeatureKind features = FeatureKind::kBoneDirections;

  // Every take is resampled to this rate first, so 120, 60 and 30 fps compare.
  double canonical_fps = 30;

  // Per node, the feature columns are projected onto their principal
  // components before segmentation (keeps this much variance, at most this many dims).
  double frame_variance_kept = 0.95;
  int frame_max_dims = 16;

  // PPCA segmentation; `threshold` is replaced per level by segment_threshold.
  PpcaSegmenterParams segmenter;
  // The paper's R for levels 1..4 (index 0 unused): 15, 1.0, 0.1, 0.05.
  std::array<double, 5> segment_threshold = {0, 15, 1.0, 0.1, 0.05};

  // Normalized segments are projected to at most this many dims for
  // clustering and the kd-tree.
  double segment_variance_kept = 0.95;
  int segment_max_dims = 16;

  // Adaptive K-means; `max_error` is replaced per level by cluster_max_error.
  AdaptiveKMeansParams kmeans;
  // Per level, the bound on every cluster's error, in degrees: the RMS angle
  // between a member's joint rotations and its pattern's, per joint and frame
  // (converted to feature distance through the chordal metric, features.h).
  std::array<double, 5> cluster_max_error = {0, 10, 10, 10, 10};

  // The library is clustered from at most this many segments per node (a
  // reproducible sample, by seed, where there are more).
  int max_library_segments = 60000;
  uint64_t seed = 1;

  // The library (frame PCA, segmentation statistics, clustering) is fitted on
  // a deterministic stratified sample of whole takes holding at most about
  // this many canonical frames; every take is then encoded against it
  // (docs/scale.md). A repository within the budget is sampled whole, which
  // gives the library a build from every take gives. Stored in the library's
  // parameters only when it bounded the sample and is not the default, so a
  // library of every take keeps the bytes (and id) it had before the key
  // existed.
  int64_t library_sample_frames = kDefaultLibrarySampleFrames;
  static constexpr int64_t kDefaultLibrarySampleFrames = 600'000;

  double SegmentThreshold(BodyNode n) const { return segment_threshold[NodeLevel(n)]; }
  double ClusterMaxError(BodyNode n) const { return cluster_max_error[NodeLevel(n)]; }
};

// Checks ranges (positive rates and sizes, thresholds >= 0, ...).
absl::Status ValidateIndexParams(const IndexParams& params);

// JSON: an object whose keys are the fields above (nested objects
// "segmenter" and "kmeans"; arrays of 4 for levels 1..4). Unknown keys are
// errors; absent keys keep the defaults.
absl::StatusOr<IndexParams> ParseIndexParamsJson(absl::string_view json, absl::string_view file);
// A library's stored parameters: as above, except that a JSON without
// "features" means joint_angles (libraries built before the key existed).
absl::StatusOr<IndexParams> ParseLibraryParamsJson(absl::string_view json, absl::string_view file);
absl::StatusOr<IndexParams> ReadIndexParamsFile(const std::string& path);
std::string IndexParamsToJson(const IndexParams& params);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_LIBRARY_PARAMS_H_
