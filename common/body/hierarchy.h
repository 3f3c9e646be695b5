// The 18-node body hierarchy (docs/body-hierarchy.md; the paper's Fig. 2).
// Node names are part of the public API. Leaves are ordered so that every
// node covers a contiguous run of leaves, which lets features store one
// column block per node (see features.h). Pure constants; thread-safe.
#ifndef MOTIONSEARCH_COMMON_BODY_HIERARCHY_H_
#define MOTIONSEARCH_COMMON_BODY_HIERARCHY_H_

#include <array>
#include <optional>

#include "absl/strings/string_view.h"

namespace motionsearch {

enum class BodyNode : int {
  kWholeBody = 0,
  kUpperBody,
  kLowerBody,
  kHeadTorso,
  kLeftArmHand,
  kRightArmHand,
  kLeftLegFoot,
  kRightLegFoot,
  // Leaves (body parts), in column order.
  kHead,
  kTorso,
  kLeftArm,
  kLeftHand,
  kRightArm,
  kRightHand,
  kLeftLeg,
  kLeftFoot,
  kRightLeg,
  kRightFoot,
};

inline constexpr int kNumBodyNodes = 18;
inline constexpr int kNumLeaves = 10;
inline constexpr int kFirstLeaf = static_cast<int>(BodyNode::kHead);

inline constexpr int NodeIndex(BodyNode n) { return static_cast<int>(n); }
inline constexpr BodyNode NodeAt(int i) { return static_cast<BodyNode>(i); }
inline constexpr bool IsLeaf(BodyNode n) { return NodeIndex(n) >= kFirstLeaf; }
// 0..9 for leaves, in column order.
inline constexpr int LeafIndex(BodyNode n) { return NodeIndex(n) - kFirstLeaf; }

absl::string_view NodeName(BodyNode n);
std::optional<BodyNode> NodeFromName(absl::string_view name);
// 1 (whole_body) .. 4 (leaves), as in the paper's Table 2.
int NodeLevel(BodyNode n);
// nullopt for whole_body.
std::optional<BodyNode> NodeParent(BodyNode n);

struct LeafRange {
  int first;  // leaf index
  int count;
};
// The contiguous leaves a node covers (a leaf covers itself).
LeafRange NodeLeaves(BodyNode n);

// All nodes, children before parents: the order score propagation visits them.
const std::array<BodyNode, kNumBodyNodes>& NodesBottomUp();

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_BODY_HIERARCHY_H_
