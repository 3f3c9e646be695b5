// Probabilistic-PCA segmentation of one body node's feature stream (the
// paper's section 3.2, after Barbic et al. 2004). Walking forward from the
// current segment's start s, at every `step` frames k the frames [s, k) are
// fitted with a PPCA model (the top components keeping `variance_kept` of the
// variance, the rest as isotropic noise sigma^2), and H(k) is the mean
// Mahalanobis distance of the next `window` frames [k, k + window) under that
// model, divided by the dimension so that in-distribution frames score about
// 1 whatever the node's size. A cut is made at the k of a peak of H that
// follows a valley by more than `threshold` (the paper's R): the first k
// where H(k) exceeds the lowest H since the segment start by more than R and
// is not exceeded by the next max(1, window / (2 step)) evaluations of H
// (ppca_segmenter.cc says why). The search then restarts from the cut. Segments are
// at least `min_length` frames and at most `max_length` (a longer stretch with
// no cut is cut there, or earlier if that would leave fewer than min_length
// frames, so that a held pose does not make one unbounded segment).
// Pure function of its inputs; thread-safe.
#ifndef MOTIONSEARCH_COMMON_SEGMENT_PPCA_SEGMENTER_H_
#define MOTIONSEARCH_COMMON_SEGMENT_PPCA_SEGMENTER_H_

#include <vector>

#include <Eigen/Core>

namespace motionsearch {

struct PpcaSegmenterParams {
  double threshold = 1.0;      // R: peak minus preceding valley of H, per dimension
  int window = 6;              // frames of look-ahead for H
  int step = 1;                // frames between evaluations of H
  int min_length = 4;          // frames; also the first fit's size
  int max_length = 60;         // frames
  double variance_kept = 0.9;  // share of the variance the PPCA components keep
  double min_variance = 1e-6;  // floor on sigma^2 and eigenvalues (a still body part)
};

// rows = frames, columns = the node's dims (at least 1). Returns the segment
// boundaries b_0 = 0 < b_1 < ... < b_n = rows: segment i is frames
// [b_i, b_{i+1}). A stream shorter than min_length is one segment; an empty
// one has none ({0}). Otherwise every segment has min_length..max_length
// frames (when max_length < 2 * min_length, the last may be shorter). A peak
// is confirmed by the next evaluations of H, and H is evaluated only where
// its whole window fits, so a change less than about 1.5 windows before the
// end starts no segment. Needs window, step, min_length >= 1,
// max_length >= min_length and min_variance > 0 (ValidateIndexParams).
std::vector<int> SegmentPpca(const Eigen::Ref<const Eigen::MatrixXf>& frames, const PpcaSegmenterParams& params);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEGMENT_PPCA_SEGMENTER_H_
