// Time normalization of a segment by natural cubic spline (the paper's
// section 3.2): the n input frames are taken at times 0..n-1 and resampled at
// `length` evenly spaced times over [0, n-1], each column separately.
// Pure function; thread-safe.
#ifndef MOTIONSEARCH_COMMON_SEGMENT_SPLINE_H_
#define MOTIONSEARCH_COMMON_SEGMENT_SPLINE_H_

#include <Eigen/Core>

namespace motionsearch {

// `frames`: n x d (n >= 1; n == 1 repeats the frame, n == 2 is linear).
// Returns length x d (length >= 1; length == 1 gives the middle of the segment).
Eigen::MatrixXf ResampleCubic(const Eigen::Ref<const Eigen::MatrixXf>& frames, int length);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEGMENT_SPLINE_H_
