// The pattern library (the paper's section 3.3), one per index and shared by
// every shard: for each of the 18 body nodes, the projections that turn a
// node's joint angles into compact segment vectors, the patterns (cluster
// means of the normalized segments), a kd-tree over them (FLANN, exact
// search), and the pattern dissimilarity map (Euclidean distance between
// every pair of patterns, divided by the largest, so in [0, 1]).
//
// On disk (docs/index-format.md) the library keeps the parameters, the
// projections, the patterns and their counts; the kd-trees, the
// dissimilarity maps and the salience weights are derived from those, so
// they are rebuilt on load rather than stored.
// The library id is the content hash of the file's bytes.
//
// Thread-safety: immutable after Build/Load; every const method may be called
// from many threads at once.
#ifndef MOTIONSEARCH_COMMON_LIBRARY_PATTERN_LIBRARY_H_
#define MOTIONSEARCH_COMMON_LIBRARY_PATTERN_LIBRARY_H_

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/body/hierarchy.h"
#include "common/stats/kmeans.h"
#include "common/stats/pca.h"
#include "common/library/params.h"

namespace motionsearch {

// What one node's patterns are made of. Frames of the node's joint-angle
// columns go through frame_pca; a segment of them is resampled to
// reference_length frames, flattened frame by frame, and goes through
// segment_pca into the space the patterns live in.
struct NodeModel {
  Pca frame_pca;
  int reference_length = 0;
  Pca segment_pca;
  RowMatrixXf patterns;  // K x segment_pca.output_dims()
  // K: how many of the segments the patterns were clustered from each
  // pattern holds (the clustering's assignment), every count at least 1.
  // The repository's pattern frequencies, the same for every shard: what
  // salience (salience.h) weighs matches by.
  std::vector<uint32_t> pattern_counts;
};

// The adaptive K-means bound (IndexParams::cluster_max_error, degrees per
// joint and frame) as a distance between segment vectors of `length` frames
// of `node`, and back: the chord 2*sqrt(2)*sin(theta/2) of each slot-frame,
// summed in quadrature over the segment.
double DegreesToFeatureDistance(double degrees, int length, BodyNode node);
double FeatureDistanceToDegrees(double distance, int length, BodyNode node);

class PatternLibrary {
 public:
  // Takes the models of all 18 nodes (in BodyNode order) and derives the
  // kd-trees and dissimilarity maps.
  static absl::StatusOr<PatternLibrary> Create(const IndexParams& params, std::array<NodeModel, kNumBodyNodes> nodes);
  static absl::StatusOr<PatternLibrary> Load(const std::string& path);
  // Writes atomically; the bytes (and so id()) depend only on the contents.
  absl::Status Save(const std::string& path) const;

  PatternLibrary(PatternLibrary&&) noexcept;
  PatternLibrary& operator=(PatternLibrary&&) noexcept;
  ~PatternLibrary();

  const std::string& id() const { return id_; }
  const IndexParams& params() const { return params_; }
  const NodeModel& node(BodyNode n) const { return nodes_[NodeIndex(n)]; }
  int num_patterns(BodyNode n) const { return static_cast<int>(nodes_[NodeIndex(n)].patterns.rows()); }
  // The serialized library (what Save writes; id() is its hash).
  const std::string& bytes() const { return bytes_; }

  // In [0, 1]; 0 on the diagonal.
  float Dissimilarity(BodyNode n, int a, int b) const {
    return maps_[NodeIndex(n)][static_cast<size_t>(a) * num_patterns(n) + b];
  }
  const float* DissimilarityRow(BodyNode n, int a) const {
    return maps_[NodeIndex(n)].data() + static_cast<size_t>(a) * num_patterns(n);
  }
  // Per pattern, its salience weight (PatternSalience of the counts).
  const std::vector<double>& Salience(BodyNode n) const { return salience_[NodeIndex(n)]; }
  // The pattern nearest to a vector of segment_pca.output_dims() values (kd-tree).
  int NearestPattern(BodyNode n, const float* segment_vector) const;
  // The radius node n's patterns were clustered to: no cluster's RMS
  // member-to-pattern distance exceeded it. How far new segments fall from
  // their patterns, against it, says how well the library fits them.
  double ClusterRadius(BodyNode n) const {
    return DegreesToFeatureDistance(params_.ClusterMaxError(n), node(n).reference_length, n);
  }

 private:
  struct KdTrees;
  PatternLibrary();
  // A library whose serialized form is `bytes`; derives the trees and maps.
  static absl::StatusOr<PatternLibrary> Assemble(const IndexParams& params, std::array<NodeModel, kNumBodyNodes> nodes,
                                                 std::string bytes);
  absl::Status Derive();

  IndexParams params_;
  std::array<NodeModel, kNumBodyNodes> nodes_;
  std::array<std::vector<float>, kNumBodyNodes> maps_;
  std::array<std::vector<double>, kNumBodyNodes> salience_;
  std::unique_ptr<KdTrees> trees_;
  std::string bytes_;
  std::string id_;
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_LIBRARY_PATTERN_LIBRARY_H_
