// Compact per-frame features: what frame-level refinement (docs/refinement.md)
// aligns a query with a take by. Per frame, at the library's canonical rate,
// the first few frame-PCA dimensions (NodeModel::frame_pca) of the five
// level-3 nodes — head_torso and the four limbs — which together cover every
// joint, each quantized to one signed byte.
//
// Everything here is fixed by the library: which dimensions each group keeps
// (fewer when a node's frame PCA has fewer) and the quantization step of each
// dimension (a fixed number of standard deviations of the library's own frame
// projections over 127), so every shard, every ingested motion and every
// query quantizes alike and the bytes compare directly.
// Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COMMON_INDEX_FRAME_FEATURES_H_
#define MOTIONSEARCH_COMMON_INDEX_FRAME_FEATURES_H_

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "common/body/hierarchy.h"
#include "common/library/pattern_library.h"

namespace motionsearch {

// The body parts the features are made of, in the order they are stored.
inline constexpr int kFeatureGroups = 5;
inline constexpr std::array<BodyNode, kFeatureGroups> kFeatureGroupNodes = {
    BodyNode::kHeadTorso, BodyNode::kLeftArmHand, BodyNode::kRightArmHand, BodyNode::kLeftLegFoot,
    BodyNode::kRightLegFoot};
// Frame-PCA dimensions kept per group, at most: the leading ones, which hold
// the largest share of each part's variance (the projection sorts them so).
inline constexpr int kFeatureDimsPerGroup = 4;
// The quantizer spans +-kQuantizationSigmas standard deviations of each
// dimension in 255 steps; values beyond clip.
inline constexpr float kQuantizationSigmas = 4;
// The most values per frame a reader accepts (the layout has at most
// kFeatureGroups * kFeatureDimsPerGroup; the bound only guards sizes).
inline constexpr int kMaxFeatureDims = 64;

// Where each group's dimensions lie in a frame's values and what one
// quantization step of each dimension is worth in frame-PCA units.
struct FeatureLayout {
  std::array<int, kFeatureGroups> offset{};
  std::array<int, kFeatureGroups> dims{};
  int total_dims = 0;
  std::vector<float> step;      // per dimension: value = code * step
  std::vector<float> variance;  // per dimension: the library's variance of it
};
FeatureLayout FeatureLayoutOf(const PatternLibrary& library);

// frames x dims codes, row by row, at `fps` (the library's canonical rate).
struct FrameFeatures {
  double fps = 0;
  int dims = 0;
  std::vector<int8_t> codes;

  int num_frames() const { return dims == 0 ? 0 : static_cast<int>(codes.size() / dims); }
  const int8_t* frame(int f) const { return codes.data() + static_cast<size_t>(f) * dims; }
  bool empty() const { return codes.empty(); }
  bool operator==(const FrameFeatures&) const = default;
};

// `num_frames` rows of zero codes at `fps` in the library's layout.
FrameFeatures EmptyFeatures(const FeatureLayout& layout, int num_frames, double fps);

// Writes group `group`'s columns of every frame of `out` from a node's frame
// projections (frames x frame_pca.output_dims(), frames == out->num_frames()).
void QuantizeGroup(const Eigen::MatrixXf& projected, int group, const FeatureLayout& layout, FrameFeatures* out);

// Frames [begin, end) of `features`, clipped to what it has.
FrameFeatures SliceFeatures(const FrameFeatures& features, int begin, int end);

// How many frames a take of `source_frames` at `source_fps` has at the
// canonical rate: what Resample makes of it, and so how many rows its features
// have (0 for a rate that is not positive).
int CanonicalFrameCount(int source_frames, double source_fps, double canonical_fps);
// The first canonical frame at or after source frame `source_frame`
// (the inverse of SourceFrame's rounding, for cutting a stored take's rows).
int CanonicalFrameAt(int source_frame, double source_fps, double canonical_fps);

// InvalidArgument unless `features` has the library's dims, its canonical
// rate and `num_frames` rows (features with no dims and no codes are
// accepted as "none" when `allow_empty`).
absl::Status CheckFeatureShape(const FrameFeatures& features, const FeatureLayout& layout, double canonical_fps,
                               int num_frames, bool allow_empty);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_INDEX_FRAME_FEATURES_H_
