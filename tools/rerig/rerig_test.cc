#include "common/body/rerig.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/body/rig_map.h"
#include "common/import/bvh_reader.h"
#include "common/import/bvh_writer.h"
#include "common/import/import.h"
#include "common/motion/rotation.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch::rerig {
namespace {

using ::testing::HasSubstr;

struct Variant {
  std::string name;
  RerigSpec spec;
  // Every bone scaled by the same factor, so whole positions scale about the origin.
  bool uniform = true;
};

std::vector<Variant> Variants() {
  std::vector<Variant> v;
  auto add = [&v](std::string name, auto edit, bool uniform = true) {
    RerigSpec spec;
    edit(spec);
    v.push_back({std::move(name), spec, uniform});
  };
  add("keep", [](RerigSpec&) {});
  add("mixamo", [](RerigSpec& s) { s.naming = Naming::kMixamo; });
  add("unreal", [](RerigSpec& s) { s.naming = Naming::kUnreal; });
  add("unreal_no_root", [](RerigSpec& s) { s.naming = Naming::kUnreal, s.unreal_root = false; });
  add("humanik", [](RerigSpec& s) { s.naming = Naming::kHumanIk; });
  add("random", [](RerigSpec& s) { s.naming = Naming::kRandom, s.seed = 7; });
  add("a_pose", [](RerigSpec& s) { s.rest = RestPose::kAPose; });
  add("bones_along_y", [](RerigSpec& s) { s.rest = RestPose::kBonesAlongY; });
  add("scale", [](RerigSpec& s) { s.lengths.scale = 1.3; });
  add(
      "limbs_jitter",
      [](RerigSpec& s) {
        s.lengths = {.scale = 0.9, .arms = 1.1, .legs = 0.85, .spine = 1.2, .head = 0.8, .jitter = 0.1};
      },
      false);
  add("twist_chain", [](RerigSpec& s) { s.twist_in_chain = true; });
  add("twist_leaves", [](RerigSpec& s) { s.twist_leaves = true; });
  add("fingers", [](RerigSpec& s) { s.fingers = true; });
  add(
      "all",
      [](RerigSpec& s) {
        s.naming = Naming::kUnreal;
        s.rest = RestPose::kBonesAlongY;
        s.lengths = {.scale = 1.1, .arms = 0.9, .legs = 1.05, .jitter = 0.05};
        s.twist_in_chain = s.twist_leaves = s.fingers = true;
      },
      false);
  return v;
}

// The first 240 frames of a real take, with its resolved built-in rig.
struct Take {
  Motion motion;
  ResolvedRig rig;
};

std::vector<Take> RealTakes(const std::string& data) {
  std::vector<Take> takes;
  for (const std::string name : {"16_15.bvh", "02_01.bvh", "asfamc_samples/16_15.amc"}) {
    absl::StatusOr<Motion> m = LoadMotion(absl::StrCat(data, "/", name));
    EXPECT_TRUE(m.ok()) << m.status();
    if (!m.ok()) continue;
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(m->skeleton, {});
    EXPECT_TRUE(rig.ok()) << rig.status();
    if (!rig.ok()) continue;
    takes.push_back({SliceFrames(*m, 0, std::min(240, m->num_frames)), *rig});
  }
  return takes;
}

// The size of the body: the largest distance of a joint from the root in frame 0.
double BodySize(const Motion& m) {
  std::vector<Eigen::Vector3d> p;
  std::vector<Eigen::Quaterniond> q;
  ForwardKinematics(m, 0, &p, &q);
  double size = 0;
  for (const Eigen::Vector3d& x : p) size = std::max(size, (x - p[0]).norm());
  return size;
}

// Every source joint's world orientation is W'_j R_j; its bone (from its
// source parent) scales by its factor, its root path by the leg ratio; with
// uniform factors its world position is the source's scaled.
void ExpectSameWorldMotion(const Take& take, const RerigResult& r, bool uniform, const std::string& what) {
  const Motion& a = take.motion;
  const Motion& b = r.motion;
  ASSERT_EQ(a.num_frames, b.num_frames) << what;
  const double tolerance = 1e-6 * std::max({BodySize(a), a.translation(0, 0).norm(), 1.0});
  std::vector<Eigen::Vector3d> pa, pb;
  std::vector<Eigen::Quaterniond> qa, qb;
  double worst_angle = 0, worst_bone = 0, worst_position = 0;
  for (int f = 0; f < a.num_frames; f += 7) {
    ForwardKinematics(a, f, &pa, &qa);
    ForwardKinematics(b, f, &pb, &qb);
    for (int j = 0; j < a.skeleton.num_joints(); ++j) {
      const int k = r.new_joint[j];
      worst_angle = std::max(worst_angle, AngleBetween(qb[k] * r.rest_rotation[j], qa[j]));
      if (j == 0) {
        worst_bone = std::max(worst_bone, (pb[k] - r.root_scale * pa[j]).norm());
      } else {
        const int p = a.skeleton.joint(j).parent;
        const Eigen::Vector3d want = r.bone_scale[j] * (pa[j] - pa[p]);
        worst_bone = std::max(worst_bone, (pb[k] - pb[r.new_joint[p]] - want).norm());
      }
      if (uniform) worst_position = std::max(worst_position, (pb[k] - r.bone_scale[j] * pa[j]).norm());
    }
  }
  EXPECT_LT(worst_angle, 1e-6) << what;
  EXPECT_LT(worst_bone, tolerance) << what;
  EXPECT_LT(worst_position, tolerance) << what;
}

void ExpectRoundTrip(const RerigResult& r, const std::string& what) {
  absl::StatusOr<Motion> back = ParseBvh(WriteBvh(r.motion, 6), "rerigged.bvh");
  ASSERT_TRUE(back.ok()) << what << ": " << back.status();
  ASSERT_EQ(back->skeleton.num_joints(), r.motion.skeleton.num_joints()) << what;
  for (int k = 0; k < back->skeleton.num_joints(); ++k) {
    ASSERT_EQ(back->skeleton.joint(k).name, r.motion.skeleton.joint(k).name) << what;
    ASSERT_EQ(back->skeleton.joint(k).parent, r.motion.skeleton.joint(k).parent) << what;
  }
  const double tolerance = 1e-4 * std::max(BodySize(r.motion), 1.0);
  std::vector<Eigen::Vector3d> pa, pb;
  std::vector<Eigen::Quaterniond> qa, qb;
  double worst = 0;
  for (int f = 0; f < r.motion.num_frames; f += 11) {
    ForwardKinematics(r.motion, f, &pa, &qa);
    ForwardKinematics(*back, f, &pb, &qb);
    for (size_t k = 0; k < pa.size(); ++k) worst = std::max(worst, (pa[k] - pb[k]).norm());
  }
  EXPECT_LT(worst, tolerance) << what;
  // The rig map written beside it reads back and places every joint of the file's skeleton.
  absl::StatusOr<RigMap> map = ParseRigMap(FormatRigMap(r.rig_map), "rerigged.rigmap");
  ASSERT_TRUE(map.ok()) << what << ": " << map.status();
  absl::StatusOr<ResolvedRig> rig = ResolveRig(*map, back->skeleton);
  ASSERT_TRUE(rig.ok()) << what << ": " << rig.status();
  EXPECT_TRUE(rig->missing_joints.empty()) << what;
}

TEST(RerigTest, RealTakesKeepTheirWorldMotionInEveryVariant) {
  MS_CMU_DATA_OR_SKIP(data);
  const std::vector<Take> takes = RealTakes(data);
  ASSERT_EQ(takes.size(), 3u);
  for (const Take& take : takes) {
    for (const Variant& v : Variants()) {
      const std::string what = absl::StrCat(take.motion.id, " (", take.motion.format, ") ", v.name);
      absl::StatusOr<RerigResult> r = Rerig(take.motion, take.rig, v.spec);
      ASSERT_TRUE(r.ok()) << what << ": " << r.status();
      ExpectSameWorldMotion(take, *r, v.uniform, what);
      ExpectRoundTrip(*r, what);
    }
  }
}

TEST(RerigTest, NamesFollowTheConvention) {
  MS_CMU_DATA_OR_SKIP(data);
  const std::vector<Take> takes = RealTakes(data);
  ASSERT_FALSE(takes.empty());
  const Take& take = takes[0];  // CMU BVH names
  RerigSpec spec;
  spec.naming = Naming::kMixamo;
  absl::StatusOr<RerigResult> mixamo = Rerig(take.motion, take.rig, spec);
  ASSERT_TRUE(mixamo.ok()) << mixamo.status();
  const Skeleton& ms = mixamo->motion.skeleton;
  for (const char* name : {"mixamorig:Hips", "mixamorig:Spine2", "mixamorig:LeftForeArm", "mixamorig:RightUpLeg",
                           "mixamorig:LeftToeBase", "mixamorig:LeftHandIndex1", "mixamorig:Extra_LHipJoint"}) {
    EXPECT_GE(ms.FindJoint(name), 0) << name;
  }
  EXPECT_EQ(ms.FindJoint("LeftArm"), -1);

  spec.naming = Naming::kUnreal;
  spec.twist_in_chain = spec.twist_leaves = spec.fingers = true;
  absl::StatusOr<RerigResult> unreal = Rerig(take.motion, take.rig, spec);
  ASSERT_TRUE(unreal.ok()) << unreal.status();
  const Skeleton& us = unreal->motion.skeleton;
  EXPECT_EQ(us.joint(0).name, "root");
  EXPECT_EQ(us.joint(us.FindJoint("pelvis")).parent, 0);
  const int twist = us.FindJoint("upperarm_twist_01_l");
  ASSERT_GE(twist, 0);
  EXPECT_EQ(us.joint(twist).parent, us.FindJoint("upperarm_l"));
  EXPECT_EQ(us.joint(us.FindJoint("lowerarm_l")).parent, twist);
  EXPECT_EQ(us.joint(us.FindJoint("upperarm_twist_02_l")).parent, us.FindJoint("upperarm_l"));
  EXPECT_GE(us.FindJoint("calf_twist_01_r"), 0);
  EXPECT_EQ(us.joint(us.FindJoint("middle_01_l")).parent, us.FindJoint("hand_l"));
  // The twist carries no rotation of its own.
  for (int f = 0; f < unreal->motion.num_frames; f += 13) {
    EXPECT_LT(AngleBetween(unreal->motion.rotation(f, twist), Eigen::Quaterniond::Identity()), 1e-12);
  }
  // The map puts the twist in the upper arm's chain and ignores the leaves.
  EXPECT_THAT(unreal->rig_map.slots[*SlotFromName("left_upper_arm")],
              ::testing::ElementsAre("upperarm_l", "upperarm_twist_01_l"));
  EXPECT_THAT(unreal->rig_map.slots[kPelvisSlot], ::testing::ElementsAre("root", "pelvis"));
  EXPECT_THAT(unreal->rig_map.ignored, ::testing::Contains("upperarm_twist_02_l"));

  spec = RerigSpec();
  spec.naming = Naming::kRandom;
  spec.seed = 3;
  absl::StatusOr<RerigResult> random3 = Rerig(take.motion, take.rig, spec);
  spec.seed = 4;
  absl::StatusOr<RerigResult> random4 = Rerig(take.motion, take.rig, spec);
  absl::StatusOr<RerigResult> random4_again = Rerig(take.motion, take.rig, spec);
  ASSERT_TRUE(random3.ok() && random4.ok() && random4_again.ok());
  int same = 0;
  for (int k = 0; k < random3->motion.skeleton.num_joints(); ++k) {
    const std::string& name = random4->motion.skeleton.joint(k).name;
    EXPECT_EQ(name, random4_again->motion.skeleton.joint(k).name);
    EXPECT_EQ(take.motion.skeleton.FindJoint(name), -1) << name;
    same += name == random3->motion.skeleton.joint(k).name;
  }
  EXPECT_EQ(same, 0);
}

TEST(RerigTest, RestPosesAreTheOnesAskedFor) {
  MS_CMU_DATA_OR_SKIP(data);
  const std::vector<Take> takes = RealTakes(data);
  for (const Take& take : takes) {
    RerigSpec spec;
    spec.rest = RestPose::kAPose;
    absl::StatusOr<RerigResult> a = Rerig(take.motion, take.rig, spec);
    ASSERT_TRUE(a.ok()) << a.status();
    for (absl::string_view fore : {"left_forearm", "right_forearm"}) {
      // The forearm's first joint hangs 45 degrees below its upper arm in the zero pose.
      const int j = take.rig.chains[*SlotFromName(fore)].front();
      const Eigen::Vector3d bone = a->motion.skeleton.joint(a->new_joint[j]).offset.normalized();
      EXPECT_NEAR(std::asin(bone.y()), -std::numbers::pi / 4, 1e-9) << take.motion.id << " " << fore;
    }
    spec.rest = RestPose::kBonesAlongY;
    absl::StatusOr<RerigResult> y = Rerig(take.motion, take.rig, spec);
    ASSERT_TRUE(y.ok()) << y.status();
    // Each joint's longest bone to a child points along +Y in the zero pose.
    const Skeleton& s = y->motion.skeleton;
    int checked = 0;
    for (int k = 0; k < s.num_joints(); ++k) {
      Eigen::Vector3d longest = Eigen::Vector3d::Zero();
      for (int c = 0; c < s.num_joints(); ++c) {
        if (s.joint(c).parent == k && s.joint(c).offset.norm() > longest.norm()) longest = s.joint(c).offset;
      }
      if (longest.norm() < 1e-6) continue;
      EXPECT_NEAR(longest.normalized().y(), 1.0, 1e-9) << s.joint(k).name;
      ++checked;
    }
    EXPECT_GT(checked, 15);
  }
}

TEST(RerigTest, BadSpecsAreRejected) {
  RerigSpec spec;
  spec.lengths.jitter = 1;
  EXPECT_THAT(CheckSpec(spec).message(), HasSubstr("jitter"));
  spec = RerigSpec();
  spec.lengths.legs = 0;
  EXPECT_THAT(CheckSpec(spec).message(), HasSubstr("legs"));
  EXPECT_THAT(ParseNaming("maya").status().message(), HasSubstr("unknown naming 'maya'"));
  EXPECT_THAT(ParseRestPose("t_pose").status().message(), HasSubstr("unknown rest pose 't_pose'"));
  EXPECT_FALSE(Rerig(Motion(), ResolvedRig(), RerigSpec()).ok());
}

}  // namespace
}  // namespace motionsearch::rerig
