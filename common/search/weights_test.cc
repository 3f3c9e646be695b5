#include "common/search/weights.h"

#include <cmath>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

NodeWeights AllOnes() {
  NodeWeights w;
  w.fill(1.0f);
  return w;
}

float At(const NodeWeights& w, BodyNode n) { return w[NodeIndex(n)]; }

TEST(WeightsPresetTest, UpperBodyCoversItsSubtreeOnly) {
  absl::StatusOr<NodeWeights> w = WeightsPreset("upper-body");
  ASSERT_TRUE(w.ok()) << w.status();
  EXPECT_EQ(At(*w, BodyNode::kUpperBody), 1);
  EXPECT_EQ(At(*w, BodyNode::kHeadTorso), 1);
  EXPECT_EQ(At(*w, BodyNode::kRightHand), 1);
  EXPECT_EQ(At(*w, BodyNode::kWholeBody), 0);
  EXPECT_EQ(At(*w, BodyNode::kLowerBody), 0);
  EXPECT_EQ(At(*w, BodyNode::kLeftFoot), 0);
}

TEST(WeightsPresetTest, ArmsAndLegsTakeBothSides) {
  absl::StatusOr<NodeWeights> arms = WeightsPreset("arms");
  absl::StatusOr<NodeWeights> legs = WeightsPreset("legs");
  ASSERT_TRUE(arms.ok() && legs.ok());
  EXPECT_EQ(At(*arms, BodyNode::kLeftArm), 1);
  EXPECT_EQ(At(*arms, BodyNode::kRightHand), 1);
  EXPECT_EQ(At(*arms, BodyNode::kHead), 0);
  EXPECT_EQ(At(*arms, BodyNode::kUpperBody), 0);
  EXPECT_EQ(At(*legs, BodyNode::kRightLegFoot), 1);
  EXPECT_EQ(At(*legs, BodyNode::kLeftFoot), 1);
  EXPECT_EQ(At(*legs, BodyNode::kLowerBody), 0);
  int arm_nodes = 0;
  for (float v : *arms) arm_nodes += v == 1;
  EXPECT_EQ(arm_nodes, 6);  // two pairs, four leaves
}

TEST(WeightsPresetTest, UnknownNameListsThePresets) {
  absl::StatusOr<NodeWeights> w = WeightsPreset("torso");
  ASSERT_FALSE(w.ok());
  EXPECT_EQ(w.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(w.status().message(), HasSubstr("'torso'"));
  EXPECT_THAT(w.status().message(), HasSubstr("upper-body, lower-body, arms, legs"));
}

TEST(SetNodeWeightTest, SetsOneNodeByName) {
  NodeWeights w = AllOnes();
  ASSERT_TRUE(SetNodeWeight("left_hand", 2.5f, &w).ok());
  EXPECT_EQ(At(w, BodyNode::kLeftHand), 2.5f);
  EXPECT_EQ(At(w, BodyNode::kRightHand), 1);
}

TEST(SetNodeWeightTest, RejectsUnknownNodesAndBadWeightsLeavingWeightsAlone) {
  NodeWeights w = AllOnes();
  EXPECT_THAT(SetNodeWeight("tail", 1, &w).message(), HasSubstr("unknown body node 'tail'"));
  EXPECT_EQ(SetNodeWeight("head", -1, &w).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SetNodeWeight("head", std::nanf(""), &w).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SetNodeWeight("head", 2e6f, &w).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(w, AllOnes());
  EXPECT_TRUE(SetNodeWeight("head", 0, &w).ok());  // 0 switches a node off
}

TEST(ApplyWeightsTextTest, AppliesItemsLeftToRight) {
  NodeWeights w = AllOnes();
  ASSERT_TRUE(ApplyWeightsText("head=0,left_arm=3,head=0.5,", &w).ok());
  EXPECT_EQ(At(w, BodyNode::kHead), 0.5f);
  EXPECT_EQ(At(w, BodyNode::kLeftArm), 3);
  EXPECT_EQ(At(w, BodyNode::kTorso), 1);
}

TEST(ApplyWeightsTextTest, ABadItemAppliesNothingAndIsNamed) {
  NodeWeights w = AllOnes();
  absl::Status st = ApplyWeightsText("head=0,left_arm=x", &w);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(st.message(), HasSubstr("expected left_arm=W with W >= 0, found 'left_arm=x'"));
  EXPECT_EQ(w, AllOnes());
  EXPECT_THAT(ApplyWeightsText("shoulder=1", &w).message(), HasSubstr("unknown body node 'shoulder'"));
  EXPECT_EQ(ApplyWeightsText("head", &w).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ApplyWeightsText("head=-2", &w).code(), absl::StatusCode::kInvalidArgument);
}

TEST(CheckSomeWeightTest, AllZeroIsRefused) {
  NodeWeights w;
  w.fill(0);
  const absl::Status st = CheckSomeWeight(w);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(st.message(), "every weight is 0: nothing would be scored");
  w[3] = 0.5f;
  EXPECT_TRUE(CheckSomeWeight(w).ok());
}

TEST(CheckSomeWeightTest, AHugeNodeNameIsQuotedShort) {
  NodeWeights w;
  const absl::Status st = SetNodeWeight(std::string(100000, 'n'), 1, &w);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_LT(st.message().size(), 300u);
}

}  // namespace
}  // namespace motionsearch
