#include "common/library/segment_vectors.h"

#include <algorithm>
#include <cmath>

#include "common/motion/resample.h"
#include "common/segment/ppca_segmenter.h"
#include "common/segment/spline.h"
#include "common/util/check.h"

namespace motionsearch {

FeatureMatrix CanonicalFeatures(const Motion& motion, const ResolvedRig& rig, const IndexParams& params) {
  if (std::abs(motion.fps - params.canonical_fps) < 1e-9) return ComputeFeatures(motion, rig, params.features);
  return ComputeFeatures(Resample(motion, params.canonical_fps), rig, params.features);
}

Eigen::MatrixXf NodeFrames(const FeatureMatrix& features, BodyNode node, FeatureKind kind) {
  MS_CHECK(features.cols() == FeatureColumns(kind));
  const ColumnRange c = NodeColumns(node, kind);
  return features.middleCols(c.first, c.count);
}

std::vector<int> SegmentNode(const Eigen::MatrixXf& projected, BodyNode node, const IndexParams& params) {
  PpcaSegmenterParams p = params.segmenter;
  p.threshold = params.SegmentThreshold(node);
  return SegmentPpca(projected, p);
}

void NormalizedSegment(const Eigen::MatrixXf& projected, int begin, int end, int length, float* out) {
  const Eigen::MatrixXf r = ResampleCubic(projected.middleRows(begin, end - begin), length);
  // Frame by frame: row-major flattening of the length x cols result.
  const int cols = static_cast<int>(r.cols());
  for (int f = 0; f < length; ++f) {
    for (int c = 0; c < cols; ++c) out[f * cols + c] = r(f, c);
  }
}

int SourceFrame(int canonical_frame, double canonical_fps, double source_fps, int source_frames) {
  const long long f = std::llround(canonical_frame * source_fps / canonical_fps);
  return static_cast<int>(std::clamp<long long>(f, 0, source_frames));
}

}  // namespace motionsearch
