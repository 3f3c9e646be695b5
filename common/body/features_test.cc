#include "common/body/features.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <vector>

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
  for (FeatureKind kind : {FeatureKind::kJointAngles, FeatureKind::kBoneDirections}) {
    SCOPED_TRACE(FeatureKindName(kind));
    EXPECT_EQ(NodeColumns(BodyNode::kWholeBody, kind).first, 0);
    EXPECT_EQ(NodeColumns(BodyNode::kWholeBody, kind).count, FeatureColumns(kind));
    for (int i = 0; i < kNumBodyNodes; ++i) {
      const BodyNode n = NodeAt(i);
      const ColumnRange c = NodeColumns(n, kind);
      if (IsLeaf(n)) EXPECT_EQ(c.count, LeafSlots(n).count * ValuesPerSlot(kind));
      if (std::optional<BodyNode> p = NodeParent(n)) {
        const ColumnRange pc = NodeColumns(*p, kind);
        EXPECT_GE(c.first, pc.first);
        EXPECT_LE(c.first + c.count, pc.first + pc.count);
      }
    }
    const ColumnRange up = NodeColumns(BodyNode::kUpperBody, kind), low = NodeColumns(BodyNode::kLowerBody, kind);
    EXPECT_EQ(up.first + up.count, low.first);
    EXPECT_EQ(low.first + low.count, FeatureColumns(kind));
  }
  EXPECT_EQ(FeatureKindFromName("bone_directions"), FeatureKind::kBoneDirections);
  EXPECT_EQ(FeatureKindFromName("joint_angles"), FeatureKind::kJointAngles);
  EXPECT_EQ(FeatureKindFromName("angles"), std::nullopt);
}

constexpr int kValuesPerSlot = ValuesPerSlot(FeatureKind::kJointAngles);
constexpr int kFeatureColumns = FeatureColumns(FeatureKind::kJointAngles);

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


// ---- Bone directions -------------------------------------------------------

// A humanoid described by rest-pose world positions (T-pose facing +Z, left
// toward +X), so that variants of it (renamed, rescaled, re-posed, with a
// twist joint) can be built from the same description.
struct JointSpec {
  std::string name;
  std::string parent;  // "" for the root
  Eigen::Vector3d rest;
  std::string slot;    // "" for an ignored joint
  std::optional<Eigen::Vector3d> end_site;
};

std::vector<JointSpec> Humanoid() {
  std::vector<JointSpec> j = {
      {"hips", "", {0, 10, 0}, "pelvis", std::nullopt},
      {"spine", "hips", {0, 12, 0.1}, "spine", std::nullopt},
      {"chest", "spine", {0, 14, 0}, "chest", std::nullopt},
      {"neck", "chest", {0, 16, 0}, "neck", std::nullopt},
      // No end site: the bone ends at the mean of the eyes (ignored joints).
      {"head", "neck", {0, 17, 0.3}, "head", std::nullopt},
      {"face", "head", {0, 17, 0.3}, "", std::nullopt},  // sits on the head
      {"leye", "face", {0.4, 18, 1}, "", std::nullopt},
      {"reye", "face", {-0.4, 18, 1}, "", std::nullopt},
  };
  for (double side : {1.0, -1.0}) {
    const std::string s = side > 0 ? "l" : "r", slot = side > 0 ? "left_" : "right_";
    const auto v = [side](double x, double y, double z) { return Eigen::Vector3d(side * x, y, z); };
    j.push_back({s + "clav", "chest", v(0.5, 15.5, 0), slot + "clavicle", std::nullopt});
    j.push_back({s + "arm", s + "clav", v(2, 15.6, -0.1), slot + "upper_arm", std::nullopt});
    j.push_back({s + "fore", s + "arm", v(5, 15.5, 0), slot + "forearm", std::nullopt});
    j.push_back({s + "hand", s + "fore", v(8, 15.4, 0.2), slot + "wrist", std::nullopt});
    j.push_back({s + "fing", s + "hand", v(9, 15.4, 0.2), slot + "fingers", v(1, 0, 0)});
    j.push_back({s + "thumb", s + "hand", v(8.5, 15.4, 0.6), slot + "thumb", v(0.4, 0, 0.4)});
    // The hips sit on the line through the spine's joint, so that scaling the
    // bones keeps the pelvis's up direction (mid-hips to spine).
    j.push_back({s + "thigh", "hips", v(1, 9.5, -0.025), slot + "thigh", std::nullopt});
    j.push_back({s + "shin", s + "thigh", v(1, 5, 0.2), slot + "shin", std::nullopt});
    j.push_back({s + "foot", s + "shin", v(1, 1, 0), slot + "foot", std::nullopt});
    j.push_back({s + "toes", s + "foot", v(1, 0, 1.5), slot + "toes", Eigen::Vector3d(0, 0, 1)});
  }
  return j;
}

struct BuiltRig {
  Motion motion;
  ResolvedRig rig;
};

// The skeleton of `specs` (offsets from the rest positions) with every joint
// at rest in `frames` frames; each joint may then be posed.
BuiltRig Build(const std::vector<JointSpec>& specs, int frames) {
  std::vector<Joint> joints;
  RigMap map;
  map.name = "test";
  for (const JointSpec& spec : specs) {
    Joint j;
    j.name = spec.name;
    int parent = -1;
    for (size_t i = 0; i < joints.size(); ++i) {
      if (joints[i].name == spec.parent) parent = static_cast<int>(i);
    }
    j.parent = parent;
    const Eigen::Vector3d parent_rest = parent < 0 ? Eigen::Vector3d::Zero() : specs[parent].rest;
    j.offset = spec.rest - parent_rest;
    j.end_site = spec.end_site;
    joints.push_back(j);
    if (spec.slot.empty()) {
      map.ignored.push_back(spec.name);
    } else {
      map.slots[*SlotFromName(spec.slot)].push_back(spec.name);
    }
  }
  BuiltRig b;
  absl::StatusOr<Skeleton> skeleton = Skeleton::Create(joints);
  EXPECT_TRUE(skeleton.ok()) << skeleton.status();
  absl::StatusOr<ResolvedRig> rig = ResolveRig(map, *skeleton);
  EXPECT_TRUE(rig.ok()) << rig.status();
  b.rig = *rig;
  b.motion = MakeRestMotion(*skeleton, frames, 30);
  return b;
}

// A reproducible random rotation of at most `max_angle` radians.
Eigen::Quaterniond RandomRotation(std::mt19937_64& rng, double max_angle) {
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::Vector3d axis(u(rng), u(rng), u(rng));
  if (axis.norm() < 1e-3) axis = Eigen::Vector3d::UnitY();
  return Eigen::Quaterniond(Eigen::AngleAxisd(max_angle * u(rng), axis.normalized()));
}

// Poses every joint by a rotation drawn per frame and joint name (so renamed
// or reordered rigs can be given the same motion), and moves and turns the root.
void Animate(Motion* m, const std::function<std::string(const std::string&)>& canonical_name = nullptr) {
  const int nj = m->skeleton.num_joints();
  for (int f = 0; f < m->num_frames; ++f) {
    for (int j = 0; j < nj; ++j) {
      std::string name = m->skeleton.joint(j).name;
      if (canonical_name) name = canonical_name(name);
      std::mt19937_64 rng(std::hash<std::string>()(name) + 7919 * f);
      m->rotations[f * nj + j] = RandomRotation(rng, 0.8);
    }
    m->rotations[f * nj] = AxisRotation(1, 0.7 * f) * m->rotations[f * nj];
    m->translations[f * nj] = m->skeleton.joint(0).offset + Eigen::Vector3d(0.3 * f, 0.1 * f, -0.2 * f);
  }
}

void ExpectNear(const FeatureMatrix& a, const FeatureMatrix& b, double tolerance) {
  ASSERT_EQ(a.rows(), b.rows());
  ASSERT_EQ(a.cols(), b.cols());
  for (int f = 0; f < a.rows(); ++f) {
    for (int c = 0; c < a.cols(); ++c) {
      EXPECT_NEAR(a(f, c), b(f, c), tolerance) << "frame " << f << " slot " << SlotName(c / 3) << " value " << c % 3;
    }
  }
}

constexpr int kFrames = 12;

FeatureMatrix AnimatedFeatures(const std::vector<JointSpec>& specs) {
  BuiltRig b = Build(specs, kFrames);
  Animate(&b.motion);
  return BoneDirectionFeatures(b.motion, b.rig);
}

Eigen::Vector3f SlotValue(const FeatureMatrix& f, int frame, const char* slot) {
  return f.row(frame).segment<3>(3 * *SlotFromName(slot)).transpose();
}

TEST(BoneDirectionsTest, RestPoseInTheBodyFrame) {
  BuiltRig b = Build(Humanoid(), 2);
  // Frame 1 faces another way: the same values.
  const int nj = b.motion.skeleton.num_joints();
  b.motion.rotations[nj] = AxisRotation(1, 2.5);
  b.motion.translations[nj] = Eigen::Vector3d(4, 10, -7);
  const FeatureMatrix f = ComputeFeatures(b.motion, b.rig, FeatureKind::kBoneDirections);
  ASSERT_EQ(f.cols(), FeatureColumns(FeatureKind::kBoneDirections));
  const float r2 = std::sqrt(2.0f);
  for (int frame : {0, 1}) {
    SCOPED_TRACE(frame);
    EXPECT_TRUE(SlotValue(f, frame, "left_forearm").isApprox(r2 * Eigen::Vector3f(3, -0.1, 0.2).normalized(), 1e-5));
    EXPECT_TRUE(SlotValue(f, frame, "right_forearm").isApprox(r2 * Eigen::Vector3f(-3, -0.1, 0.2).normalized(), 1e-5));
    EXPECT_TRUE(SlotValue(f, frame, "left_toes").isApprox(Eigen::Vector3f(0, 0, r2), 1e-5));
    // The pelvis: from mid-hips (0, 9.5, -0.025) up to the spine's joint (0, 12, 0.1).
    EXPECT_TRUE(SlotValue(f, frame, "pelvis").isApprox(r2 * Eigen::Vector3f(0, 2.5, 0.125).normalized(), 1e-5));
    // The head: toward the mean of the eyes, through the joint that sits on it.
    EXPECT_TRUE(SlotValue(f, frame, "head").isApprox(r2 * Eigen::Vector3f(0, 1, 0.7).normalized(), 1e-5));
    // Empty slots repeat the one before: lower_back the pelvis, upper_neck the neck.
    EXPECT_EQ(SlotValue(f, frame, "lower_back"), SlotValue(f, frame, "pelvis"));
    EXPECT_EQ(SlotValue(f, frame, "upper_neck"), SlotValue(f, frame, "neck"));
    for (int s = 0; s < kNumSlots; ++s) EXPECT_NEAR(f.row(frame).segment<3>(3 * s).norm(), r2, 1e-5) << SlotName(s);
  }
}

TEST(BoneDirectionsTest, RenamedJointsEncodeAlike) {
  std::vector<JointSpec> renamed = Humanoid();
  for (JointSpec& j : renamed) {
    j.name = "Rig:" + j.name + "_jnt";
    if (!j.parent.empty()) j.parent = "Rig:" + j.parent + "_jnt";
  }
  BuiltRig a = Build(Humanoid(), kFrames), b = Build(renamed, kFrames);
  Animate(&a.motion);
  Animate(&b.motion, [](const std::string& n) { return n.substr(4, n.size() - 8); });
  ExpectNear(BoneDirectionFeatures(a.motion, a.rig), BoneDirectionFeatures(b.motion, b.rig), 0);
}

TEST(BoneDirectionsTest, BoneLengthsDoNotMatter) {
  // Every bone scaled by its own factor (left and right alike, and the eyes
  // alike, so that the hips line and the eyes' mean keep their direction).
  const std::vector<JointSpec> base = Humanoid();
  BuiltRig a = Build(base, kFrames), b = Build(base, kFrames);
  Animate(&a.motion);
  Animate(&b.motion);
  Skeleton& sk = b.motion.skeleton;
  std::vector<Joint> joints = sk.joints();
  for (size_t j = 0; j < joints.size(); ++j) {
    const std::string stem = j == 0 ? "" : joints[j].name.substr(1);
    const double factor = 0.4 + 0.15 * (std::hash<std::string>()(stem) % 11);
    joints[j].offset *= factor;
    if (joints[j].end_site) *joints[j].end_site *= 1.7;
  }
  sk = *Skeleton::Create(joints);
  const int nj = sk.num_joints();
  for (int f = 0; f < kFrames; ++f) {
    for (int j = 1; j < nj; ++j) b.motion.translations[f * nj + j] = sk.joint(j).offset;
  }
  ExpectNear(BoneDirectionFeatures(a.motion, a.rig), BoneDirectionFeatures(b.motion, b.rig), 1e-5);
}

TEST(BoneDirectionsTest, RestPoseDoesNotMatter) {
  // Each joint's rest frame turned by R_j (an A-pose, a rig whose bones all
  // run along +Y, ...), the motion compensated so that the world motion is
  // the same: child offsets and end sites in the turned frame, and local
  // rotations r'_j = R_parent r_j R_j^-1.
  BuiltRig a = Build(Humanoid(), kFrames), b = Build(Humanoid(), kFrames);
  Animate(&a.motion);
  Animate(&b.motion);
  const int nj = a.motion.skeleton.num_joints();
  std::mt19937_64 rng(42);
  std::vector<Eigen::Quaterniond> rest(nj);
  for (int j = 0; j < nj; ++j) rest[j] = RandomRotation(rng, 3.0);
  std::vector<Joint> joints = a.motion.skeleton.joints();
  for (int j = 0; j < nj; ++j) {
    const int p = joints[j].parent;
    if (p >= 0) joints[j].offset = rest[p] * joints[j].offset;
    if (joints[j].end_site) joints[j].end_site = rest[j] * *joints[j].end_site;
  }
  b.motion.skeleton = *Skeleton::Create(joints);
  for (int f = 0; f < kFrames; ++f) {
    for (int j = 0; j < nj; ++j) {
      const int p = joints[j].parent;
      const Eigen::Quaterniond parent_rest = p < 0 ? Eigen::Quaterniond::Identity() : rest[p];
      b.motion.rotations[f * nj + j] = parent_rest * a.motion.rotation(f, j) * rest[j].inverse();
      if (p >= 0) b.motion.translations[f * nj + j] = parent_rest * a.motion.translation(f, j);
    }
  }
  ExpectNear(BoneDirectionFeatures(a.motion, a.rig), BoneDirectionFeatures(b.motion, b.rig), 1e-5);
  // The joint-angle kind sees the rest pose: it differs.
  EXPECT_GT((JointAngleFeatures(a.motion, a.rig) - JointAngleFeatures(b.motion, b.rig)).norm(), 1.0f);
}

TEST(BoneDirectionsTest, TwistJointInAChainDoesNotMatter) {
  // A roll joint halfway along the left upper arm, twisting about the bone;
  // the forearm's rotation undoes the twist, so the world motion is the same.
  std::vector<JointSpec> specs = Humanoid();
  const auto arm = std::find_if(specs.begin(), specs.end(), [](const JointSpec& j) { return j.name == "larm"; });
  const auto fore = std::find_if(specs.begin(), specs.end(), [](const JointSpec& j) { return j.name == "lfore"; });
  JointSpec twist{"ltwist", "larm", 0.5 * (arm->rest + fore->rest), "", std::nullopt};
  fore->parent = "ltwist";
  specs.insert(fore, twist);
  for (bool in_chain : {false, true}) {
    SCOPED_TRACE(in_chain ? "twist in the upper_arm chain" : "twist ignored");
    std::vector<JointSpec> variant = specs;
    if (in_chain) {
      for (JointSpec& j : variant) {
        if (j.name == "ltwist") j.slot = "left_upper_arm";
      }
      // A slot's chain is its joints parent to child: larm then ltwist.
    }
    BuiltRig a = Build(Humanoid(), kFrames), b = Build(variant, kFrames);
    Animate(&a.motion);
    Animate(&b.motion);
    const int na = a.motion.skeleton.num_joints(), nb = b.motion.skeleton.num_joints();
    const int t = b.motion.skeleton.FindJoint("ltwist"), fb = b.motion.skeleton.FindJoint("lfore");
    const int fa = a.motion.skeleton.FindJoint("lfore");
    const Eigen::Vector3d axis = b.motion.skeleton.joint(fb).offset.normalized();
    for (int f = 0; f < kFrames; ++f) {
      // The same rotations joint by joint (by name), then the twist and its undoing.
      for (int j = 0; j < nb; ++j) {
        const int ja = a.motion.skeleton.FindJoint(b.motion.skeleton.joint(j).name);
        if (ja >= 0) b.motion.rotations[f * nb + j] = a.motion.rotation(f, ja);
      }
      b.motion.translations[f * nb] = a.motion.translation(f, 0);
      const Eigen::Quaterniond roll(Eigen::AngleAxisd(0.3 + 0.2 * f, axis));
      b.motion.rotations[f * nb + t] = roll;
      b.motion.rotations[f * nb + fb] = roll.inverse() * a.motion.rotation(f, fa);
    }
    (void)na;
    ExpectNear(BoneDirectionFeatures(a.motion, a.rig), BoneDirectionFeatures(b.motion, b.rig), 1e-5);
  }
}

TEST(BoneDirectionsTest, WorldHeadingAndPlaceDoNotMatter) {
  BuiltRig a = Build(Humanoid(), kFrames), b = Build(Humanoid(), kFrames);
  Animate(&a.motion);
  Animate(&b.motion);
  const int nj = a.motion.skeleton.num_joints();
  const Eigen::Quaterniond turn = AxisRotation(1, -2.2);
  for (int f = 0; f < kFrames; ++f) {
    b.motion.rotations[f * nj] = turn * a.motion.rotation(f, 0);
    b.motion.translations[f * nj] = turn * a.motion.translation(f, 0) + Eigen::Vector3d(100, 3, -50);
  }
  ExpectNear(BoneDirectionFeatures(a.motion, a.rig), BoneDirectionFeatures(b.motion, b.rig), 1e-5);
}

TEST(BoneDirectionsTest, MirrorIsASwapOfSidesAndASignOfX) {
  // The motion reflected in the world's X (offsets, end sites and root path
  // reflected, each rotation conjugated by the reflection), and each joint
  // now mapped to the other side's slot: what a mirrored take looks like.
  std::vector<JointSpec> swapped = Humanoid();
  auto other_side = [](const std::string& slot) {
    if (slot.rfind("left_", 0) == 0) return "right_" + slot.substr(5);
    if (slot.rfind("right_", 0) == 0) return "left_" + slot.substr(6);
    return slot;
  };
  for (JointSpec& j : swapped) j.slot = other_side(j.slot);
  BuiltRig a = Build(Humanoid(), kFrames), b = Build(swapped, kFrames);
  Animate(&a.motion);
  const Eigen::Vector3d reflect(-1, 1, 1);
  std::vector<Joint> joints = a.motion.skeleton.joints();
  for (Joint& j : joints) {
    j.offset = reflect.cwiseProduct(j.offset);
    if (j.end_site) j.end_site = reflect.cwiseProduct(*j.end_site);
  }
  b.motion = a.motion;
  b.motion.skeleton = *Skeleton::Create(joints);
  for (size_t i = 0; i < b.motion.rotations.size(); ++i) {
    const Eigen::Quaterniond& q = a.motion.rotations[i];
    b.motion.rotations[i] = Eigen::Quaterniond(q.w(), q.x(), -q.y(), -q.z());  // S R S, S = diag(-1, 1, 1)
    b.motion.translations[i] = reflect.cwiseProduct(a.motion.translations[i]);
  }
  const FeatureMatrix fa = BoneDirectionFeatures(a.motion, a.rig), fb = BoneDirectionFeatures(b.motion, b.rig);
  FeatureMatrix expected(fa.rows(), fa.cols());
  for (int s = 0; s < kNumSlots; ++s) {
    const int from = *SlotFromName(other_side(std::string(SlotName(s))));
    expected.middleCols<3>(3 * s) = fa.middleCols<3>(3 * from);
    expected.col(3 * s) *= -1;
  }
  ExpectNear(fb, expected, 1e-5);
}

TEST(BoneDirectionsTest, DegenerateGeometryStaysFinite) {
  // Every joint on one point: no bone has a length, the hips coincide.
  std::vector<JointSpec> specs = Humanoid();
  for (JointSpec& j : specs) {
    j.rest = Eigen::Vector3d(0, 1, 0);
    j.end_site.reset();
  }
  BuiltRig b = Build(specs, 3);
  Animate(&b.motion);
  const FeatureMatrix f = BoneDirectionFeatures(b.motion, b.rig);
  EXPECT_TRUE(f.allFinite());
  // Nothing has a direction: every slot points straight up.
  for (int s = 0; s < kNumSlots; ++s) {
    EXPECT_TRUE(SlotValue(f, 1, std::string(SlotName(s)).c_str()).isApprox(Eigen::Vector3f(0, std::sqrt(2.0f), 0)));
  }
  // Coincident hips only: the root's heading stands in, so a turned take still encodes alike.
  std::vector<JointSpec> narrow = Humanoid();
  for (JointSpec& j : narrow) {
    if (j.name == "lthigh" || j.name == "rthigh") j.rest = Eigen::Vector3d(0, 9.5, 0);
  }
  BuiltRig c = Build(narrow, kFrames), d = Build(narrow, kFrames);
  Animate(&c.motion);
  Animate(&d.motion);
  const int nj = c.motion.skeleton.num_joints();
  for (int fr = 0; fr < kFrames; ++fr) d.motion.rotations[fr * nj] = AxisRotation(1, 1.1) * c.motion.rotation(fr, 0);
  const FeatureMatrix fc = BoneDirectionFeatures(c.motion, c.rig);
  EXPECT_TRUE(fc.allFinite());
  ExpectNear(fc, BoneDirectionFeatures(d.motion, d.rig), 1e-5);
}

}  // namespace
}  // namespace motionsearch
