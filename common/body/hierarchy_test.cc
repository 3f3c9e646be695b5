#include "common/body/hierarchy.h"

#include <set>

#include "gtest/gtest.h"

namespace motionsearch {
namespace {

TEST(HierarchyTest, HasTheEighteenNodesOfTheDesign) {
  const std::vector<std::string> names = {
      "whole_body", "upper_body", "lower_body", "head_torso", "left_arm_hand", "right_arm_hand",
      "left_leg_foot", "right_leg_foot", "head", "torso", "left_arm", "left_hand", "right_arm",
      "right_hand", "left_leg", "left_foot", "right_leg", "right_foot"};
  ASSERT_EQ(names.size(), kNumBodyNodes);
  for (int i = 0; i < kNumBodyNodes; ++i) {
    EXPECT_EQ(NodeName(NodeAt(i)), names[i]);
    EXPECT_EQ(NodeFromName(names[i]), NodeAt(i));
  }
  EXPECT_FALSE(NodeFromName("tail").has_value());
}

TEST(HierarchyTest, LevelsCountMatchThePaper) {
  std::vector<int> per_level(5, 0);
  for (int i = 0; i < kNumBodyNodes; ++i) ++per_level[NodeLevel(NodeAt(i))];
  EXPECT_EQ(per_level, (std::vector<int>{0, 1, 2, 5, 10}));
}

TEST(HierarchyTest, ParentsCoverExactlyTheirChildrensLeaves) {
  for (int i = 0; i < kNumBodyNodes; ++i) {
    const BodyNode n = NodeAt(i);
    std::set<int> from_children;
    int children = 0;
    for (int c = 0; c < kNumBodyNodes; ++c) {
      if (NodeParent(NodeAt(c)) != n) continue;
      ++children;
      EXPECT_EQ(NodeLevel(NodeAt(c)), NodeLevel(n) + 1);
      const LeafRange r = NodeLeaves(NodeAt(c));
      for (int l = r.first; l < r.first + r.count; ++l) EXPECT_TRUE(from_children.insert(l).second);
    }
    const LeafRange own = NodeLeaves(n);
    if (IsLeaf(n)) {
      EXPECT_EQ(children, 0);
      EXPECT_EQ(own.count, 1);
      EXPECT_EQ(own.first, LeafIndex(n));
      continue;
    }
    // upper_body has three (head_torso and the two arms), the others two.
    EXPECT_EQ(children, n == BodyNode::kUpperBody ? 3 : 2) << NodeName(n);
    std::set<int> expected;
    for (int l = own.first; l < own.first + own.count; ++l) expected.insert(l);
    EXPECT_EQ(from_children, expected) << NodeName(n);
  }
  EXPECT_FALSE(NodeParent(BodyNode::kWholeBody).has_value());
  EXPECT_EQ(NodeParent(BodyNode::kRightFoot), BodyNode::kRightLegFoot);
}

TEST(HierarchyTest, BottomUpVisitsChildrenFirst) {
  std::set<BodyNode> done;
  for (BodyNode n : NodesBottomUp()) {
    for (int c = 0; c < kNumBodyNodes; ++c) {
      if (NodeParent(NodeAt(c)) == n) {
        EXPECT_TRUE(done.count(NodeAt(c))) << NodeName(n);
      }
    }
    done.insert(n);
  }
  EXPECT_EQ(done.size(), kNumBodyNodes);
}

}  // namespace
}  // namespace motionsearch
