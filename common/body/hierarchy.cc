#include "common/body/hierarchy.h"

namespace motionsearch {
namespace {

struct NodeInfo {
  absl::string_view name;
  int parent;  // node index, -1 for the root
  int level;
  LeafRange leaves;
};

// Indexed by BodyNode.
constexpr std::array<NodeInfo, kNumBodyNodes> kNodes = {{
    {"whole_body", -1, 1, {0, 10}},
    {"upper_body", 0, 2, {0, 6}},
    {"lower_body", 0, 2, {6, 4}},
    {"head_torso", 1, 3, {0, 2}},
    {"left_arm_hand", 1, 3, {2, 2}},
    {"right_arm_hand", 1, 3, {4, 2}},
    {"left_leg_foot", 2, 3, {6, 2}},
    {"right_leg_foot", 2, 3, {8, 2}},
    {"head", 3, 4, {0, 1}},
    {"torso", 3, 4, {1, 1}},
    {"left_arm", 4, 4, {2, 1}},
    {"left_hand", 4, 4, {3, 1}},
    {"right_arm", 5, 4, {4, 1}},
    {"right_hand", 5, 4, {5, 1}},
    {"left_leg", 6, 4, {6, 1}},
    {"left_foot", 6, 4, {7, 1}},
    {"right_leg", 7, 4, {8, 1}},
    {"right_foot", 7, 4, {9, 1}},
}};

}  // namespace

absl::string_view NodeName(BodyNode n) { return kNodes[NodeIndex(n)].name; }

std::optional<BodyNode> NodeFromName(absl::string_view name) {
  for (int i = 0; i < kNumBodyNodes; ++i) {
    if (kNodes[i].name == name) return NodeAt(i);
  }
  return std::nullopt;
}

int NodeLevel(BodyNode n) { return kNodes[NodeIndex(n)].level; }

std::optional<BodyNode> NodeParent(BodyNode n) {
  const int p = kNodes[NodeIndex(n)].parent;
  if (p < 0) return std::nullopt;
  return NodeAt(p);
}

LeafRange NodeLeaves(BodyNode n) { return kNodes[NodeIndex(n)].leaves; }

const std::array<BodyNode, kNumBodyNodes>& NodesBottomUp() {
  // Reverse index order: every child has a larger index than its parent.
  static const std::array<BodyNode, kNumBodyNodes> order = [] {
    std::array<BodyNode, kNumBodyNodes> o{};
    for (int i = 0; i < kNumBodyNodes; ++i) o[i] = NodeAt(kNumBodyNodes - 1 - i);
    return o;
  }();
  return order;
}

}  // namespace motionsearch
