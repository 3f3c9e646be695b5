#include "common/body/features.h"

#include <cmath>

#include "common/motion/rotation.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

// Root, spine and one joint per remaining leaf: the smallest rig a map can cover.
struct TinyRig {
  Skeleton skeleton;
  ResolvedRig rig;
};

TinyRig MakeTinyRig() {
  const std::vector<std::pair<std::string, std::string>> names = {
      {"root", "pelvis"}, {"spine", "spine"},   {"head", "head"},    {"larm", "left_upper_arm"},
      {"lhand", "left_wrist"}, {"rarm", "right_upper_arm"}, {"rhand", "right_wrist"}, {"lleg", "left_thigh"},
      {"lfoot", "left_foot"},  {"rleg", "right_thigh"},  {"rfoot", "right_foot"}};
  std::vector<Joint> joints;
  RigMap map;
  map.name = "tiny";
  for (size_t i = 0; i < names.size(); ++i) {
    Joint j;
    j.name = names[i].first;
    j.parent = i == 0 ? -1 : (i == 4 || i == 6 || i == 8 || i == 10) ? static_cast<int>(i) - 1 : 0;
    j.offset = Eigen::Vector3d(0, 1, 0);
    joints.push_back(j);
    map.slots[*SlotFromName(names[i].second)].push_back(names[i].first);
  }
  TinyRig t;
  t.skeleton = *Skeleton::Create(joints);
  absl::StatusOr<ResolvedRig> rig = ResolveRig(map, t.skeleton);
  EXPECT_TRUE(rig.ok()) << rig.status();
  t.rig = *rig;
  return t;
}

TEST(FeaturesTest, NodeColumnsAreNestedBlocks) {
  EXPECT_EQ(NodeColumns(BodyNode::kWholeBody).first, 0);
  EXPECT_EQ(NodeColumns(BodyNode::kWholeBody).count, kFeatureColumns);
  for (int i = 0; i < kNumBodyNodes; ++i) {
    const BodyNode n = NodeAt(i);
    const ColumnRange c = NodeColumns(n);
    if (IsLeaf(n)) EXPECT_EQ(c.count, LeafSlots(n).count * kValuesPerSlot);
    if (std::optional<BodyNode> p = NodeParent(n)) {
      const ColumnRange pc = NodeColumns(*p);
      EXPECT_GE(c.first, pc.first);
      EXPECT_LE(c.first + c.count, pc.first + pc.count);
    }
  }
  const ColumnRange up = NodeColumns(BodyNode::kUpperBody), low = NodeColumns(BodyNode::kLowerBody);
  EXPECT_EQ(up.first + up.count, low.first);
  EXPECT_EQ(low.first + low.count, kFeatureColumns);
}

TEST(FeaturesTest, RestPoseIsZeroAndHeadingIsIgnored) {
  TinyRig t = MakeTinyRig();
  Motion m = MakeRestMotion(t.skeleton, 3, 30);
  const int nj = t.skeleton.num_joints();
  // Frame 1: the whole body turned to face another way and moved: still the rest pose.
  m.rotations[1 * nj + 0] = AxisRotation(1, 2.0);
  m.translations[1 * nj + 0] = Eigen::Vector3d(5, 1, -3);
  // Frame 2: the same turn, plus a forward lean and a bent elbow.
  m.rotations[2 * nj + 0] = AxisRotation(1, 2.0) * AxisRotation(0, 0.4);
  m.rotations[2 * nj + 3] = AxisRotation(2, 1.0);
  const FeatureMatrix f = JointAngleFeatures(m, t.rig);
  ASSERT_EQ(f.rows(), 3);
  ASSERT_EQ(f.cols(), kFeatureColumns);
  EXPECT_EQ(f.row(0).norm(), 0.0f);
  EXPECT_LT(f.row(1).norm(), 1e-6f);
  // The lean shows in the pelvis slot, as a chordal distance 2*sqrt(2)*sin(theta/2).
  const float lean = f.row(2).segment(kPelvisSlot * kValuesPerSlot, kValuesPerSlot).norm();
  EXPECT_NEAR(lean, 2 * std::sqrt(2.0) * std::sin(0.2), 1e-5);
  const int arm = *SlotFromName("left_upper_arm");
  EXPECT_NEAR(f.row(2).segment(arm * kValuesPerSlot, kValuesPerSlot).norm(), 2 * std::sqrt(2.0) * std::sin(0.5),
              1e-5);
  // Nothing else moved: every other slot stays zero.
  EXPECT_NEAR(f.row(2).squaredNorm(), lean * lean + 8 * std::pow(std::sin(0.5), 2), 1e-5);
}

TEST(FeaturesTest, NoJumpAcrossHalfTurn) {
  // A joint turning smoothly through 180 degrees: features move continuously.
  TinyRig t = MakeTinyRig();
  const int frames = 200;
  Motion m = MakeRestMotion(t.skeleton, frames, 30);
  const int nj = t.skeleton.num_joints();
  for (int f = 0; f < frames; ++f) m.rotations[f * nj + 7] = AxisRotation(0, 2.0 + 2.3 * f / frames);
  const FeatureMatrix feat = JointAngleFeatures(m, t.rig);
  for (int f = 1; f < frames; ++f) EXPECT_LT((feat.row(f) - feat.row(f - 1)).norm(), 0.05f) << f;
}

TEST(FeaturesTest, ChainsCompose) {
  // Two joints in one slot give the rotation of both, parent first. The rig is
  // built by hand: ResolveRig would ask for a joint in every body part.
  std::vector<Joint> joints(3);
  joints[0].name = "root";
  joints[1].name = "a";
  joints[1].parent = 0;
  joints[2].name = "b";
  joints[2].parent = 1;
  Motion m = MakeRestMotion(*Skeleton::Create(joints), 1, 30);
  m.rotations[1] = AxisRotation(0, 0.3);
  m.rotations[2] = AxisRotation(1, 0.5);
  const int spine = *SlotFromName("spine");
  ResolvedRig rig;
  rig.joint_slot = {kPelvisSlot, spine, spine};
  rig.chains[kPelvisSlot] = {0};
  rig.chains[spine] = {1, 2};
  const FeatureMatrix f = JointAngleFeatures(m, rig);
  const Eigen::Matrix3d expected =
      (AxisRotation(0, 0.3) * AxisRotation(1, 0.5)).toRotationMatrix() - Eigen::Matrix3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(f(0, spine * kValuesPerSlot + r * 3 + c), expected(r, c), 1e-6);
  }
}

}  // namespace
}  // namespace motionsearch
