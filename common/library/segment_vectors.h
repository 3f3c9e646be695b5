// The steps that turn a motion into segment vectors, shared by the library
// builder (which clusters them) and the encoder (which looks them up), so that
// indexed motions and queries are cut and normalized by the same code.
// Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COMMON_LIBRARY_SEGMENT_VECTORS_H_
#define MOTIONSEARCH_COMMON_LIBRARY_SEGMENT_VECTORS_H_

#include <array>
#include <vector>

#include <Eigen/Core>

#include "common/body/features.h"
#include "common/body/rig_map.h"
#include "common/stats/pca.h"
#include "common/library/params.h"
#include "common/motion/motion.h"

namespace motionsearch {

// The features of kind params.features of the motion resampled to params.canonical_fps.
FeatureMatrix CanonicalFeatures(const Motion& motion, const ResolvedRig& rig, const IndexParams& params);

// The node's columns of `features` of `kind` (all rows).
Eigen::MatrixXf NodeFrames(const FeatureMatrix& features, BodyNode node, FeatureKind kind);

// Segment boundaries of a node's projected frames (rows = frames), with the
// segmenter threshold of the node's level.
std::vector<int> SegmentNode(const Eigen::MatrixXf& projected, BodyNode node, const IndexParams& params);

// One motion's segment boundaries, per node (SegmentNode's output).
using MotionCuts = std::array<std::vector<int>, kNumBodyNodes>;

// Frames [begin, end) of `projected` resampled to `length` frames by cubic
// spline, flattened frame by frame into `out` (length * cols values).
void NormalizedSegment(const Eigen::MatrixXf& projected, int begin, int end, int length, float* out);

// Maps a canonical-rate frame to the source take's frame (rounded, clamped).
int SourceFrame(int canonical_frame, double canonical_fps, double source_fps, int source_frames);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_LIBRARY_SEGMENT_VECTORS_H_
