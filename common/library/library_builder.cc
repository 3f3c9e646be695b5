#include "common/library/library_builder.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <numeric>
#include <random>

#include "absl/strings/str_cat.h"
#include "common/library/segment_vectors.h"
#include "common/util/parallel.h"

namespace motionsearch {
namespace {

constexpr int64_t kMaxPcaFrames = 100000;

// A reproducible choice of `count` of `n` indices, in increasing order.
std::vector<int64_t> SampleIndices(int64_t n, int64_t count, uint64_t seed) {
  std::vector<int64_t> all(n);
  std::iota(all.begin(), all.end(), 0);
  if (count >= n) return all;
  std::mt19937_64 rng(seed);
  for (int64_t i = 0; i < count; ++i) {
    // Raw 64-bit draws keep the choice identical across standard libraries.
    const int64_t j = i + static_cast<int64_t>(rng() % static_cast<uint64_t>(n - i));
    std::swap(all[i], all[j]);
  }
  all.resize(count);
  std::sort(all.begin(), all.end());
  return all;
}

Pca FitFramePca(const std::vector<const FeatureMatrix*>& motions, BodyNode node, const IndexParams& params) {
  int64_t total = 0;
  for (const FeatureMatrix* m : motions) total += m->rows();
  const int64_t stride = std::max<int64_t>(1, (total + kMaxPcaFrames - 1) / kMaxPcaFrames);
  const ColumnRange cols = NodeColumns(node, params.features);
  Eigen::MatrixXf sample((total + stride - 1) / stride + motions.size(), cols.count);
  int64_t rows = 0, global = 0;
  for (const FeatureMatrix* m : motions) {
    for (int64_t f = 0; f < m->rows(); ++f, ++global) {
      if (global % stride == 0) sample.row(rows++) = m->row(f).segment(cols.first, cols.count);
    }
  }
  return FitPca(sample.topRows(rows), params.frame_variance_kept, params.frame_max_dims);
}

// How many of the clustered segments each pattern holds. The sample is all
// of the node's segments, or a uniform reproducible choice of them, so the
// counts are the repository's pattern frequencies (up to scale).
std::vector<uint32_t> PatternCounts(const std::vector<int>& assignment, int num_patterns) {
  std::vector<uint32_t> counts(num_patterns, 0);
  for (int c : assignment) ++counts[c];
  return counts;
}

struct Segmented {
  Eigen::MatrixXf projected;  // frames x frame dims
  std::vector<int> cuts;
};

// `cuts`, when not null, receives each motion's boundaries for this node.
absl::StatusOr<NodeModel> BuildNode(const std::vector<const FeatureMatrix*>& motions, BodyNode node,
                                    const IndexParams& params, NodeBuildStats* stats, std::vector<MotionCuts>* cuts) {
  NodeModel model;
  model.frame_pca = FitFramePca(motions, node, params);
  std::vector<Segmented> segmented(motions.size());
  double sum = 0, sum_sq = 0;
  int64_t count = 0;
  for (size_t i = 0; i < motions.size(); ++i) {
    segmented[i].projected = model.frame_pca.Project(NodeFrames(*motions[i], node, params.features));
    segmented[i].cuts = SegmentNode(segmented[i].projected, node, params);
    for (size_t s = 0; s + 1 < segmented[i].cuts.size(); ++s) {
      const double len = segmented[i].cuts[s + 1] - segmented[i].cuts[s];
      sum += len;
      sum_sq += len * len;
      ++count;
    }
  }
  if (count == 0) return absl::InvalidArgumentError("no segments to build a library from");
  stats->segments = count;
  stats->mean_length = sum / count;
  stats->sd_length = std::sqrt(std::max(0.0, sum_sq / count - stats->mean_length * stats->mean_length));
  // The paper's reference frame number: the average segment length.
  model.reference_length = std::max(2, static_cast<int>(std::lround(stats->mean_length)));

  const int frame_dims = model.frame_pca.output_dims();
  const int width = model.reference_length * frame_dims;
  const std::vector<int64_t> chosen =
      SampleIndices(count, params.max_library_segments, params.seed ^ (0x9e3779b97f4a7c15ull * (NodeIndex(node) + 1)));
  Eigen::MatrixXf vectors(chosen.size(), width);
  Eigen::RowVectorXf flat(width);
  int64_t global = 0;
  size_t next = 0;
  for (const Segmented& s : segmented) {
    for (size_t k = 0; k + 1 < s.cuts.size() && next < chosen.size(); ++k, ++global) {
      if (chosen[next] != global) continue;
      NormalizedSegment(s.projected, s.cuts[k], s.cuts[k + 1], model.reference_length, flat.data());
      vectors.row(next++) = flat;
    }
  }
  model.segment_pca = FitPca(vectors, params.segment_variance_kept, params.segment_max_dims);
  const RowMatrixXf points = model.segment_pca.Project(vectors);

  AdaptiveKMeansParams km = params.kmeans;
  km.seed = params.seed + NodeIndex(node);
  km.threads = 1;  // nodes already run in parallel
  km.max_error =
      DegreesToFeatureDistance(params.ClusterMaxError(node), model.reference_length, node);
  Clustering clustering = AdaptiveKMeans(points, km);
  model.patterns = std::move(clustering.centers);
  model.pattern_counts = PatternCounts(clustering.assignment, static_cast<int>(model.patterns.rows()));

  if (cuts != nullptr) {
    for (size_t i = 0; i < motions.size(); ++i) (*cuts)[i][NodeIndex(node)] = std::move(segmented[i].cuts);
  }
  stats->clustered_segments = static_cast<int64_t>(chosen.size());
  stats->frame_dims = frame_dims;
  stats->segment_dims = model.segment_pca.output_dims();
  stats->patterns = static_cast<int>(model.patterns.rows());
  stats->kmeans_steps = clustering.steps;
  stats->max_error_degrees = FeatureDistanceToDegrees(clustering.max_error, model.reference_length, node);
  return model;
}

}  // namespace

absl::StatusOr<PatternLibrary> BuildLibrary(const std::vector<const FeatureMatrix*>& motions, const IndexParams& params,
                                            int threads, const ProgressFn& progress, LibraryBuildStats* stats,
                                            std::vector<MotionCuts>* cuts) {
  if (absl::Status st = ValidateIndexParams(params); !st.ok()) return st;
  std::vector<const FeatureMatrix*> usable;
  std::vector<size_t> usable_index;
  for (size_t i = 0; i < motions.size(); ++i) {
    if (motions[i]->cols() != FeatureColumns(params.features)) {
      return absl::InvalidArgumentError(absl::StrCat("motion ", i, " has ", motions[i]->cols(),
                                                     " feature columns; ", FeatureKindName(params.features),
                                                     " features have ", FeatureColumns(params.features)));
    }
    if (motions[i]->rows() < 2) continue;
    usable.push_back(motions[i]);
    usable_index.push_back(i);
  }
  if (usable.empty()) return absl::InvalidArgumentError("no motion long enough to build a pattern library from");
  std::vector<MotionCuts> usable_cuts(cuts != nullptr ? usable.size() : 0);

  std::array<absl::StatusOr<NodeModel>, kNumBodyNodes> models;
  LibraryBuildStats local;
  std::atomic<int> done{0};
  std::mutex progress_mu;
  // The whole body first: it has the most columns and takes longest.
  ParallelFor(kNumBodyNodes, threads, [&](int64_t i) {
    const auto start = std::chrono::steady_clock::now();
    models[i] = BuildNode(usable, NodeAt(static_cast<int>(i)), params, &local.nodes[i],
                          cuts != nullptr ? &usable_cuts : nullptr);
    local.nodes[i].seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const int finished = ++done;
    if (progress) {
      std::lock_guard<std::mutex> lock(progress_mu);
      progress("cluster", finished, kNumBodyNodes);
    }
  });

  std::array<NodeModel, kNumBodyNodes> nodes;
  for (int i = 0; i < kNumBodyNodes; ++i) {
    if (!models[i].ok()) {
      return absl::Status(models[i].status().code(),
                          absl::StrCat("node ", NodeName(NodeAt(i)), ": ", models[i].status().message()));
    }
    nodes[i] = *std::move(models[i]);
  }
  if (stats != nullptr) *stats = local;
  if (cuts != nullptr) {
    cuts->assign(motions.size(), MotionCuts{});
    for (size_t k = 0; k < usable.size(); ++k) (*cuts)[usable_index[k]] = std::move(usable_cuts[k]);
  }
  return PatternLibrary::Create(params, std::move(nodes));
}

}  // namespace motionsearch
