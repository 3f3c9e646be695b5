// Per-node search weights as users give them: a named preset, then
// "NODE=W" overrides (from the CLI's --weights text or the wire's weights
// map). One implementation for the CLI and the coordinator, so the same
// request weighs the same everywhere. Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COMMON_SEARCH_WEIGHTS_H_
#define MOTIONSEARCH_COMMON_SEARCH_WEIGHTS_H_

#include <array>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/body/hierarchy.h"

namespace motionsearch {

using NodeWeights = std::array<float, kNumBodyNodes>;

// The largest weight accepted: far above any useful value, small enough that
// scores stay finite.
inline constexpr float kMaxNodeWeight = 1e6f;

// "upper-body", "lower-body", "arms" or "legs": 1 on every node at or below
// the preset's roots, 0 on every other node. InvalidArgument naming the
// presets for any other name.
absl::StatusOr<NodeWeights> WeightsPreset(absl::string_view name);

// Sets the weight of the node called `node`. InvalidArgument for an unknown
// node or a weight outside [0, kMaxNodeWeight] (NaN included); `weights` is
// then unchanged.
absl::Status SetNodeWeight(absl::string_view node, float weight, NodeWeights* weights);

// Applies "NODE=W,NODE=W,..." left to right (a node given twice takes the
// last). On error nothing is applied and the message names the bad item.
absl::Status ApplyWeightsText(absl::string_view text, NodeWeights* weights);

// InvalidArgument "every weight is 0: nothing would be scored" unless some
// node's weight is above 0: a search with every node off would rank every
// take alike, which is never what was asked.
absl::Status CheckSomeWeight(const NodeWeights& weights);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEARCH_WEIGHTS_H_
