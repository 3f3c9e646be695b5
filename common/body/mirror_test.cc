#include "common/body/mirror.h"

#include <iostream>
#include <random>

#include "common/import/import.h"
#include "common/motion/rotation.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

FeatureMatrix RandomFeatures(FeatureKind kind, int rows, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  FeatureMatrix f(rows, kNumSlots * ValuesPerSlot(kind));
  for (Eigen::Index r = 0; r < f.rows(); ++r) {
    for (Eigen::Index c = 0; c < f.cols(); ++c) f(r, c) = u(rng);
  }
  return f;
}

TEST(MirrorTest, SlotsPairLeftWithRightByName) {
  const std::array<int, kNumSlots>& m = MirrorSlots();
  int paired = 0;
  for (int s = 0; s < kNumSlots; ++s) {
    EXPECT_EQ(m[m[s]], s) << SlotName(s);
    const std::string name(SlotName(s)), other(SlotName(m[s]));
    if (name.rfind("left_", 0) == 0) {
      EXPECT_EQ(other, "right_" + name.substr(5));
      ++paired;
    } else if (name.rfind("right_", 0) != 0) {
      EXPECT_EQ(m[s], s) << name;
    }
  }
  EXPECT_EQ(paired, 10);  // clavicle, upper arm, forearm, wrist, fingers, thumb, thigh, shin, foot, toes
}

TEST(MirrorTest, NodesPairLeftWithRight) {
  EXPECT_EQ(MirrorNode(BodyNode::kLeftArmHand), BodyNode::kRightArmHand);
  EXPECT_EQ(MirrorNode(BodyNode::kRightFoot), BodyNode::kLeftFoot);
  EXPECT_EQ(MirrorNode(BodyNode::kUpperBody), BodyNode::kUpperBody);
  for (int n = 0; n < kNumBodyNodes; ++n) EXPECT_EQ(MirrorNode(MirrorNode(NodeAt(n))), NodeAt(n));
}

TEST(MirrorTest, FeaturesMirrorTwiceIsTheOriginalBitForBit) {
  for (FeatureKind kind : {FeatureKind::kJointAngles, FeatureKind::kBoneDirections}) {
    const FeatureMatrix f = RandomFeatures(kind, 7, 11);
    const FeatureMatrix once = MirrorFeatures(f, kind);
    EXPECT_NE(once, f);
    EXPECT_EQ(MirrorFeatures(once, kind), f) << FeatureKindName(kind);
  }
}

TEST(MirrorTest, BoneDirectionsSwapSlotsAndNegateX) {
  const FeatureMatrix f = RandomFeatures(FeatureKind::kBoneDirections, 2, 5);
  const FeatureMatrix m = MirrorFeatures(f, FeatureKind::kBoneDirections);
  const int l = *SlotFromName("left_forearm"), r = *SlotFromName("right_forearm"), head = *SlotFromName("head");
  EXPECT_EQ(m(1, 3 * l + 0), -f(1, 3 * r + 0));
  EXPECT_EQ(m(1, 3 * l + 1), f(1, 3 * r + 1));
  EXPECT_EQ(m(1, 3 * r + 2), f(1, 3 * l + 2));
  EXPECT_EQ(m(0, 3 * head + 0), -f(0, 3 * head + 0));
  EXPECT_EQ(m(0, 3 * head + 2), f(0, 3 * head + 2));
}

// A small rig whose two sides are mirror images about x = 0: root, spine,
// head, and per side an arm with hand and a leg with foot.
struct SymmetricRig {
  Skeleton skeleton;
  ResolvedRig rig;
};

SymmetricRig MakeSymmetricRig() {
  struct Spec {
    const char* name;
    const char* slot;  // "" = ignored
    int parent;
    Eigen::Vector3d offset;
  };
  const std::vector<Spec> specs = {
      {"root", "pelvis", -1, {0, 10, 0}},          {"spine", "spine", 0, {0, 3, 0.2}},
      {"head", "head", 1, {0, 3, 0}},              {"LeftArm", "left_upper_arm", 1, {2, 2, 0}},
      {"LeftHand", "left_wrist", 3, {3, -0.5, 0.3}}, {"RightArm", "right_upper_arm", 1, {-2, 2, 0}},
      {"RightHand", "right_wrist", 5, {-3, -0.5, 0.3}}, {"LeftUpLeg", "left_thigh", 0, {1, -1, 0}},
      {"LeftFoot", "left_foot", 7, {0.2, -8, 0.5}},  {"RightUpLeg", "right_thigh", 0, {-1, -1, 0}},
      {"RightFoot", "right_foot", 9, {-0.2, -8, 0.5}}, {"lprop", "", 4, {0.5, 0, 0}},
      {"rprop", "", 6, {-0.5, 0, 0}},
  };
  std::vector<Joint> joints;
  RigMap map;
  map.name = "symmetric";
  for (const Spec& s : specs) {
    Joint j;
    j.name = s.name;
    j.parent = s.parent;
    j.offset = s.offset;
    j.channels = {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
    if (s.parent < 0) {
      j.channels.insert(j.channels.begin(), {Channel::kXposition, Channel::kYposition, Channel::kZposition});
    }
    joints.push_back(j);
    if (*s.slot != '\0') {
      map.slots[*SlotFromName(s.slot)].push_back(s.name);
    } else {
      map.ignored.push_back(s.name);
    }
  }
  SymmetricRig t;
  t.skeleton = *Skeleton::Create(joints);
  absl::StatusOr<ResolvedRig> rig = ResolveRig(map, t.skeleton);
  EXPECT_TRUE(rig.ok()) << rig.status();
  t.rig = *rig;
  return t;
}

Motion RandomMotion(const Skeleton& skeleton, int frames, uint32_t seed) {
  Motion m = MakeRestMotion(skeleton, frames, 30);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  const int nj = skeleton.num_joints();
  for (int f = 0; f < frames; ++f) {
    for (int j = 0; j < nj; ++j) {
      m.rotations[f * nj + j] = Eigen::Quaterniond(Eigen::AngleAxisd(
          1.5 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()));
    }
    m.translations[f * nj] = Eigen::Vector3d(u(rng), 10 + u(rng), u(rng)) * 5;
  }
  return m;
}

TEST(MirrorTest, RigPairsJointsThroughSlotsAndNames) {
  const SymmetricRig t = MakeSymmetricRig();
  absl::StatusOr<RigMirror> mirror = MirrorOfRig(t.skeleton, t.rig);
  ASSERT_TRUE(mirror.ok()) << mirror.status();
  auto partner = [&](const char* name) { return t.skeleton.joint(mirror->partner[t.skeleton.FindJoint(name)]).name; };
  EXPECT_EQ(partner("LeftArm"), "RightArm");
  EXPECT_EQ(partner("RightFoot"), "LeftFoot");
  EXPECT_EQ(partner("lprop"), "rprop");  // ignored, paired by name
  EXPECT_EQ(partner("spine"), "spine");
  EXPECT_EQ(mirror->axis, Eigen::Vector3d(1, 0, 0));
}

TEST(MirrorTest, MotionMirrorTwiceIsTheOriginal) {
  const SymmetricRig t = MakeSymmetricRig();
  const Motion m = RandomMotion(t.skeleton, 5, 3);
  absl::StatusOr<Motion> once = MirrorMotion(m, t.rig);
  ASSERT_TRUE(once.ok()) << once.status();
  absl::StatusOr<Motion> twice = MirrorMotion(*once, t.rig);
  ASSERT_TRUE(twice.ok()) << twice.status();
  for (size_t i = 0; i < m.rotations.size(); ++i) {
    EXPECT_LT((twice->rotations[i].coeffs() - m.rotations[i].coeffs()).norm(), 1e-12);
    EXPECT_LT((twice->translations[i] - m.translations[i]).norm(), 1e-12);
  }
}

// World positions of the mirror are the original's partners' reflected.
double WorldMirrorError(const Motion& original, const Motion& mirrored, const RigMirror& mirror) {
  std::vector<Eigen::Vector3d> p, q;
  std::vector<Eigen::Quaterniond> po, qo;
  double worst = 0;
  for (int f = 0; f < original.num_frames; ++f) {
    ForwardKinematics(original, f, &p, &po);
    ForwardKinematics(mirrored, f, &q, &qo);
    for (int j = 0; j < original.skeleton.num_joints(); ++j) {
      Eigen::Vector3d reflected = p[mirror.partner[j]];
      reflected -= 2.0 * mirror.axis.dot(reflected) * mirror.axis;
      worst = std::max(worst, (q[j] - reflected).norm());
    }
  }
  return worst;
}

TEST(MirrorTest, MirroredMotionIsTheReflectedWorldMotion) {
  const SymmetricRig t = MakeSymmetricRig();
  const Motion m = RandomMotion(t.skeleton, 4, 8);
  absl::StatusOr<Motion> mirrored = MirrorMotion(m, t.rig);
  ASSERT_TRUE(mirrored.ok()) << mirrored.status();
  EXPECT_LT(WorldMirrorError(m, *mirrored, *MirrorOfRig(t.skeleton, t.rig)), 1e-9);
}

TEST(MirrorTest, JointAngleMirrorOfFeaturesIsTheFeaturesOfTheMirror) {
  const SymmetricRig t = MakeSymmetricRig();
  const Motion m = RandomMotion(t.skeleton, 6, 21);
  absl::StatusOr<Motion> mirrored = MirrorMotion(m, t.rig);
  ASSERT_TRUE(mirrored.ok()) << mirrored.status();
  const FeatureMatrix expected = MirrorFeatures(JointAngleFeatures(m, t.rig), FeatureKind::kJointAngles);
  const FeatureMatrix actual = JointAngleFeatures(*mirrored, t.rig);
  EXPECT_LT((expected - actual).cwiseAbs().maxCoeff(), 1e-5f);
}

TEST(MirrorTest, RigWithoutSidesIsAnError) {
  SymmetricRig t = MakeSymmetricRig();
  std::vector<Joint> joints = t.skeleton.joints();
  for (Joint& j : joints) j.offset.x() = 0;  // both sides on the midline
  const Skeleton flat = *Skeleton::Create(joints);
  absl::StatusOr<RigMirror> mirror = MirrorOfRig(flat, t.rig);
  ASSERT_FALSE(mirror.ok());
  EXPECT_NE(mirror.status().message().find("left-right axis"), std::string::npos) << mirror.status();
}

TEST(MirrorTest, RealCmuTakeMirrorsInTheWorld) {
  MS_CMU_DATA_OR_SKIP(data);
  absl::StatusOr<Motion> m = LoadMotion(data + "/64_01.bvh");
  ASSERT_TRUE(m.ok()) << m.status();
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(m->skeleton, {});
  ASSERT_TRUE(rig.ok()) << rig.status();
  absl::StatusOr<RigMirror> mirror = MirrorOfRig(m->skeleton, *rig);
  ASSERT_TRUE(mirror.ok()) << mirror.status();
  EXPECT_EQ(mirror->axis, Eigen::Vector3d(1, 0, 0));  // CMU's left is +x
  auto partner = [&](const char* name) { return m->skeleton.joint(mirror->partner[m->skeleton.FindJoint(name)]).name; };
  EXPECT_EQ(partner("LHipJoint"), "RHipJoint");
  EXPECT_EQ(partner("LeftHandIndex1"), "RightHandIndex1");
  absl::StatusOr<Motion> once = MirrorMotion(*m, *rig);
  ASSERT_TRUE(once.ok()) << once.status();
  absl::StatusOr<Motion> twice = MirrorMotion(*once, *rig);
  ASSERT_TRUE(twice.ok()) << twice.status();
  double rot = 0, trans = 0;
  for (size_t i = 0; i < m->rotations.size(); ++i) {
    rot = std::max(rot, (twice->rotations[i].coeffs() - m->rotations[i].coeffs()).norm());
    trans = std::max(trans, (twice->translations[i] - m->translations[i]).norm());
  }
  EXPECT_LT(rot, 1e-9);
  EXPECT_LT(trans, 1e-9);
  // CMU's rest offsets are mirror images only to within the subject's own
  // asymmetry as calibrated, so the mirror is the reflected world motion to
  // within that, summed along a chain: under 3% of the rig's rest height
  // for every joint of every frame (64_01: 0.68 of 26.25, 2.6%, at the
  // worst joint and frame; docs/mirror.md).
  std::vector<Eigen::Vector3d> rest(m->skeleton.num_joints());
  double low = 0, high = 0;
  for (int j = 0; j < m->skeleton.num_joints(); ++j) {
    const Joint& joint = m->skeleton.joint(j);
    rest[j] = joint.parent < 0 ? Eigen::Vector3d::Zero().eval() : Eigen::Vector3d(rest[joint.parent] + joint.offset);
    low = std::min(low, rest[j].y());
    high = std::max(high, rest[j].y());
  }
  const double error = WorldMirrorError(*m, *once, *mirror);
  EXPECT_LT(error, 0.03 * (high - low)) << "worst joint position error " << error << ", rest height " << high - low;
  std::cout << "64_01 mirrored: worst joint position error " << error << " of rest height " << high - low << "\n";

  // The same take on its skeleton made symmetric (each right joint's offset
  // the reflection of its left partner's, the midline's x set to 0): exact.
  std::vector<Joint> joints = m->skeleton.joints();
  for (int j = 0; j < m->skeleton.num_joints(); ++j) {
    const int p = mirror->partner[j];
    if (p == j) {
      joints[j].offset.x() = 0;
    } else if (m->skeleton.joint(j).name.find("Right") != std::string::npos || m->skeleton.joint(j).name[0] == 'R') {
      joints[j].offset = m->skeleton.joint(p).offset;
      joints[j].offset.x() = -joints[j].offset.x();
    }
  }
  Motion symmetric = *m;
  symmetric.skeleton = *Skeleton::Create(joints);
  for (int f = 0; f < symmetric.num_frames; ++f) {
    for (int j = 1; j < symmetric.skeleton.num_joints(); ++j) {
      symmetric.translations[static_cast<size_t>(f) * symmetric.skeleton.num_joints() + j] = joints[j].offset;
    }
  }
  absl::StatusOr<Motion> symmetric_mirror = MirrorMotion(symmetric, *rig);
  ASSERT_TRUE(symmetric_mirror.ok()) << symmetric_mirror.status();
  EXPECT_LT(WorldMirrorError(symmetric, *symmetric_mirror, *mirror), 1e-9);
}

}  // namespace
}  // namespace motionsearch
