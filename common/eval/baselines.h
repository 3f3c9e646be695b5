// The two baselines the accuracy experiment sets beside our method
// (docs/evaluation.md), both over joint-angle frames in one shared PCA space:
//  - dynamic time warping of whole takes (the Forbes & Fiume family, who
//    also compare motions in a PCA space of poses);
//  - nearest neighbours over fixed-length windows, each window flattened
//    into one vector: what a user with a vector database would build.
// Each is built once from every take's frames (rows = frames) and then gives
// a query's distance to every take; smaller is more similar. For excerpt
// queries each also says where in a take the query fits best: DTW in its
// subsequence form (open at both ends), window-NN by its best window.
// Thread-safety: immutable after construction; Distances may run
// concurrently, and its result does not depend on what else runs.
#ifndef MOTIONSEARCH_COMMON_EVAL_BASELINES_H_
#define MOTIONSEARCH_COMMON_EVAL_BASELINES_H_

#include <vector>

#include <Eigen/Core>

#include "common/body/features.h"
#include "common/stats/pca.h"

namespace motionsearch {

// `frames` (rows, at `from_fps`) at `to_fps` by nearest-frame sampling: row k
// is the source row nearest to time k / to_fps, over the source's duration.
// At least one row when `frames` has one.
Eigen::MatrixXf SampleFrames(const FeatureMatrix& frames, double from_fps, double to_fps);

// One PCA fitted on the frames of all takes together, and every take
// projected onto it (rows x output_dims).
struct ProjectedTakes {
  Pca pca;
  std::vector<Eigen::MatrixXf> takes;
};
ProjectedTakes ProjectTakes(const std::vector<Eigen::MatrixXf>& takes, double variance_kept, int max_dims);

// DTW between two non-empty frame sequences: local cost the Euclidean
// distance between frames; steps (1,0), (0,1) and (1,1); cells restricted to
// a Sakoe-Chiba band |i - j| <= ceil(band_fraction * max(n, m)) + |n - m|
// (the length difference keeps the corner reachable however short the
// band). Returns the cost of the cheapest path divided by its number of
// cells, so long and short takes compare on one scale.
double DtwDistance(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b, double band_fraction);

// Where a query fits in a take, and how well: frames [begin, end) of the take.
struct SubsequenceMatch {
  double distance = 0;
  int begin = 0;
  int end = 0;
};

// Subsequence DTW (open at both ends): the cheapest warping path that
// aligns the whole query (rows) to any stretch of the take, with the steps
// of DtwDistance and no band (a band about the diagonal means nothing when
// the path may start anywhere). The first query frame may align with any
// take frame at no cost of reaching it, and the path may end at any take
// frame. Distance: the path's cost divided by the query's frame count, so
// that every take is scored on one scale for one query; the range is the
// stretch of the take the path covers. Ties resolve the same way every
// time (the earliest end). Infinite distance when either input is empty.
SubsequenceMatch SubsequenceDtw(const Eigen::MatrixXf& query, const Eigen::MatrixXf& take);

class DtwBaseline {
 public:
  DtwBaseline(const std::vector<Eigen::MatrixXf>& takes, double band_fraction);
  // DtwDistance from `query` to every take, in take order.
  std::vector<double> Distances(const Eigen::MatrixXf& query) const;
  // SubsequenceDtw of `query` in every take, in take order.
  std::vector<SubsequenceMatch> Subsequences(const Eigen::MatrixXf& query) const;
  int num_takes() const { return static_cast<int>(takes_.size()); }

 private:
  // Frames as columns, so that each frame is contiguous for the cost loop.
  std::vector<Eigen::MatrixXf> takes_;
  double band_fraction_;
};

// The windows of `window` frames starting every `hop` frames, each flattened
// frame by frame into one column (result: window * dims x windows). A
// sequence shorter than one window gives one window, padded by repeating its
// last frame, so that every take has at least one.
Eigen::MatrixXf WindowVectors(const Eigen::MatrixXf& frames, int window, int hop);

class WindowNnBaseline {
 public:
  WindowNnBaseline(const std::vector<Eigen::MatrixXf>& takes, int window_frames, int hop_frames);
  // For every take: the mean, over the query's windows, of the Euclidean
  // distance to the take's nearest window (exact, by brute force).
  std::vector<double> Distances(const Eigen::MatrixXf& query) const;
  // The same distances, each with where the query lies in the take by its
  // best window: of all (query window, take window) pairs, the nearest
  // places the query's start at the take window's start minus the query
  // window's offset; the range is the query's length from there, clipped
  // to the take.
  std::vector<SubsequenceMatch> Locate(const Eigen::MatrixXf& query) const;
  int num_takes() const { return static_cast<int>(offsets_.size()) - 1; }
  int num_windows() const { return static_cast<int>(windows_.cols()); }

 private:
  int window_frames_, hop_frames_;
  std::vector<int> take_frames_;  // every take's frame count
  // Every take's windows side by side; take t's are columns [offsets_[t], offsets_[t + 1]).
  Eigen::MatrixXf windows_;
  std::vector<int> offsets_;
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_EVAL_BASELINES_H_
