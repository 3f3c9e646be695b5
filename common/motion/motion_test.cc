#include "common/motion/motion.h"

#include "common/motion/rotation.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

Joint MakeJoint(std::string name, int parent, Eigen::Vector3d offset) {
  Joint j;
  j.name = std::move(name);
  j.parent = parent;
  j.offset = offset;
  return j;
}

TEST(SkeletonTest, RejectsDuplicateNames) {
  auto s = Skeleton::Create({MakeJoint("a", -1, {0, 0, 0}), MakeJoint("a", 0, {1, 0, 0})});
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("duplicate joint name 'a'"), std::string::npos);
}

TEST(SkeletonTest, RejectsChildBeforeParent) {
  EXPECT_FALSE(Skeleton::Create({MakeJoint("a", -1, {0, 0, 0}), MakeJoint("b", 2, {0, 0, 0}),
                                 MakeJoint("c", 0, {0, 0, 0})})
                   .ok());
  EXPECT_FALSE(Skeleton::Create({}).ok());
  EXPECT_FALSE(Skeleton::Create({MakeJoint("a", 0, {0, 0, 0})}).ok());
}

TEST(SkeletonTest, FindsJoints) {
  auto s = Skeleton::Create({MakeJoint("root", -1, {0, 0, 0}), MakeJoint("knee", 0, {0, -1, 0})});
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->FindJoint("knee"), 1);
  EXPECT_EQ(s->FindJoint("elbow"), -1);
}

TEST(ForwardKinematicsTest, ChainsOffsetsAndRotations) {
  auto s = Skeleton::Create({MakeJoint("root", -1, {0, 0, 0}), MakeJoint("a", 0, {1, 0, 0}),
                             MakeJoint("b", 1, {1, 0, 0})});
  ASSERT_TRUE(s.ok());
  Motion m = MakeRestMotion(*s, 2, 30);
  // Frame 1: root moved up 2 and turned 90 degrees about Z; joint a turned 90 more.
  m.translations[1 * 3 + 0] = Eigen::Vector3d(0, 2, 0);
  m.rotations[1 * 3 + 0] = AxisRotation(2, M_PI / 2);
  m.rotations[1 * 3 + 1] = AxisRotation(2, M_PI / 2);
  std::vector<Eigen::Vector3d> pos;
  std::vector<Eigen::Quaterniond> rot;
  ForwardKinematics(m, 0, &pos, &rot);
  EXPECT_TRUE(pos[2].isApprox(Eigen::Vector3d(2, 0, 0)));
  ForwardKinematics(m, 1, &pos, &rot);
  EXPECT_TRUE(pos[1].isApprox(Eigen::Vector3d(0, 3, 0), 1e-12));   // (1,0,0) turned to +Y, plus 2 up
  EXPECT_TRUE(pos[2].isApprox(Eigen::Vector3d(-1, 3, 0), 1e-12));  // then turned to -X
  EXPECT_NEAR(AngleBetween(rot[2], AxisRotation(2, M_PI)), 0, 1e-9);
}

TEST(MotionTest, DurationCountsIntervals) {
  auto s = Skeleton::Create({MakeJoint("root", -1, {0, 0, 0})});
  ASSERT_TRUE(s.ok());
  EXPECT_DOUBLE_EQ(MakeRestMotion(*s, 121, 120).duration_seconds(), 1.0);
  EXPECT_DOUBLE_EQ(MakeRestMotion(*s, 0, 120).duration_seconds(), 0.0);
}

}  // namespace
}  // namespace motionsearch
