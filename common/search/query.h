// What a search compares motions with: per body node, the query's pattern
// index list. A query comes from a motion file (or a frame range of one),
// from a take already in the index (no file needed), or, for a hybrid
// query, node by node from several such sources.
// Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COMMON_SEARCH_QUERY_H_
#define MOTIONSEARCH_COMMON_SEARCH_QUERY_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/body/hierarchy.h"
#include "common/body/rig_map.h"
#include "common/index/encoded_motion.h"
#include "common/library/pattern_library.h"
#include "common/motion/motion.h"

namespace motionsearch {

// Frames [begin, end) of a take, in its own frame numbers.
struct FrameRange {
  int begin = 0;
  int end = 0;
  bool operator==(const FrameRange&) const = default;
};

struct EncodedQuery {
  std::array<std::vector<int32_t>, kNumBodyNodes> lists;
  // Beside each list, where each of its segments lies in the query's own
  // frames (the file's, or the stored take's): how a hit reports the part of
  // the query it matched. Empty when unknown (a query built by hand).
  std::array<std::vector<FrameRange>, kNumBodyNodes> frames;
  // The query's per-frame features at the canonical rate, for frame-level
  // refinement (docs/refinement.md), and the query's own frames they cover.
  // Empty for a query that has none (a query built by hand, or a hybrid
  // whose parts differ in length).
  FrameFeatures features;
  FrameRange feature_frames;
  bool operator==(const EncodedQuery&) const = default;
};

// Parses "A:B" (end exclusive; either side may be empty for the take's start or end).
absl::StatusOr<FrameRange> ParseFrameRange(const std::string& text);
// Checks the range against a take of `num_frames` frames; fills open ends.
absl::StatusOr<FrameRange> ResolveFrameRange(const std::optional<FrameRange>& range, int num_frames,
                                             const std::string& what);

// Encodes a motion (or its frames `range`) against the library.
// `stop` (may be null) is polled while it encodes: once it fires, its StopStatus.
absl::StatusOr<EncodedQuery> QueryFromMotion(const Motion& motion, const ResolvedRig& rig,
                                             const PatternLibrary& library, const std::optional<FrameRange>& range,
                                             const StopToken* stop = nullptr);

// The query's mirror image (docs/mirror.md): as QueryFromMotion, but with
// the motion's features mirrored left for right (MirrorFeatures, in the
// library's feature kind) before segmentation, so the mirror is cut and
// encoded as a left-handed take of the same motion would be. Frames and
// feature_frames are the same as QueryFromMotion's.
absl::StatusOr<EncodedQuery> MirroredQueryFromMotion(const Motion& motion, const ResolvedRig& rig,
                                                     const PatternLibrary& library,
                                                     const std::optional<FrameRange>& range,
                                                     const StopToken* stop = nullptr);

// The lists of a take in the index, keeping the segments that overlap `range`.
absl::StatusOr<EncodedQuery> QueryFromEncoded(const EncodedMotion& motion, const std::optional<FrameRange>& range);

// A hybrid: each part gives its node, and every node below it, the lists of
// its own query. Requests are held to CheckHybridNodes (parts do not
// overlap); for parts that do, a node under several parts takes the deepest one's; nodes
// under none (such as whole_body when the parts are upper_body and
// lower_body) get empty lists, which score 0.
// This form has no per-frame features: the hybrid is not refined.
struct QueryPart {
  BodyNode node;
  EncodedQuery query;
};
EncodedQuery HybridQuery(const std::vector<QueryPart>& parts);
// The same with features, in the library's `layout`, following the same rule
// per feature group (level-3 node): a group takes the columns of the part
// that gives its node its lists, and a group under no part is zero
// (refinement leaves it out, as that node's lists are empty). Frame i of the
// hybrid is frame i of every part, which only means one motion when the parts
// have as many frames: when the parts that give groups differ in frame count
// (or one has no features), the hybrid has none and is not refined.
// feature_frames are the first such part's.
EncodedQuery HybridQuery(const std::vector<QueryPart>& parts, const FeatureLayout& layout);

// A hybrid's mirror image: each part moves to its mirror node (MirrorNode:
// a part on left_arm_hand becomes one on right_arm_hand) with its source's
// mirrored query, `mirrored[i]` for parts[i]. Build it with HybridQuery.
std::vector<QueryPart> MirrorParts(const std::vector<QueryPart>& parts, std::vector<EncodedQuery> mirrored);

// The rule for a hybrid query's parts, the same for the CLI and the cluster
// (docs/scoring.md): at least one part, and no two parts that overlap, that
// is name the same node or a node and one of its ancestors. InvalidArgument
// naming the two parts ("parts[0] (upper_body) and parts[2] (left_arm)
// overlap: left_arm lies under upper_body ..."); `field` is how the message
// names the list ("parts", "--part").
absl::Status CheckHybridNodes(const std::vector<BodyNode>& nodes, const std::string& field = "parts");

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEARCH_QUERY_H_
