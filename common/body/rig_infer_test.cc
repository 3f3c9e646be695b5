#include "common/body/rig_infer.h"

#include <map>

#include "absl/strings/str_join.h"

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

enum class Style { kMixamo, kUnreal, kHumanIk, kRokoko, kIClone, kBlender, kNumbers };

struct Options {
  bool extras = false;   // twist/roll/ik/end/face joints
  bool fingers = true;   // index, middle and thumb chains
  // Turns the rest pose about +Y (radians): 0 faces +Z, pi/2 faces +X.
  double facing = 0;
  // Puts the joints named left on the right of the body.
  bool mislabel = false;
};

// A humanoid in T-pose with the naming convention of `style`. The skeleton's
// own name table is `names`: part -> joint name, filled as joints are made,
// for the test's expectations.
class HumanoidBuilder {
 public:
  HumanoidBuilder(Style style, Options options) : style_(style), opt_(options) {}

  Skeleton Build() {
    const bool unreal = style_ == Style::kUnreal, iclone = style_ == Style::kIClone;
    int root;
    int hub, spine_parent;
    if (unreal) {
      root = Add("root", "root", -1, {0, 0, 0});
      hub = spine_parent = Add("pelvis", "pelvis", root, {0, 100, 0});
    } else if (iclone) {
      root = Add("hip", "CC_Base_Hip", -1, {0, 100, 0});
      hub = Add("pelvis", "CC_Base_Pelvis", root, {0, 0, 0});
      spine_parent = root;
    } else if (style_ == Style::kHumanIk && opt_.extras) {
      root = Add("reference", "Reference", -1, {0, 0, 0});
      hub = spine_parent = Add("hips", "Hips", root, {0, 100, 0});
    } else {
      root = hub = spine_parent = Add("hips", Trunk("hips", 0), -1, {0, 100, 0});
    }
    if (opt_.extras && unreal) {
      const int ik_root = Add("", "ik_foot_root", root, {0, 0, 0});
      Add("", "ik_foot_l", ik_root, {10, 8, 0});
      Add("", "ik_foot_r", ik_root, {-10, 8, 0});
      const int ik_hand = Add("", "ik_hand_root", root, {0, 0, 0});
      const int gun = Add("", "ik_hand_gun", ik_hand, {0, 140, 0});
      Add("", "ik_hand_l", gun, {10, 0, 0});
      Add("", "ik_hand_r", gun, {-10, 0, 0});
    }
    for (int side : {0, 1}) AddLeg(side, hub);
    int chest = spine_parent;
    for (int i = 0; i < SpineCount(); ++i) chest = Add(absl::StrCat("spine", i), Trunk("spine", i), chest, {0, 10, 0});
    int neck = chest;
    for (int i = 0; i < NeckCount(); ++i) neck = Add(absl::StrCat("neck", i), Trunk("neck", i), neck, {0, 10, 0});
    const int head = Add("head", Trunk("head", 0), neck, {0, 6, 0});
    if (opt_.extras) {
      if (iclone) {
        const int face = Add("", "CC_Base_FacialBone", head, {0, 0, 0});
        Add("", "CC_Base_JawRoot", face, {0, 2, 1});
        Add("", "CC_Base_L_Eye", face, {3, 8, 3});
        Add("", "CC_Base_R_Eye", face, {-3, 8, 3});
        Add("", "CC_Base_L_RibsTwist", chest, {8, 0, 8});
      } else if (style_ == Style::kMixamo) {
        Add("", "mixamorig:HeadTop_End", head, {0, 18, 0}, /*channels=*/false);
      }
    }
    for (int side : {0, 1}) AddArm(side, chest);
    return *Skeleton::Create(joints_);
  }

  const std::string& operator[](const std::string& part) const { return names_.at(part); }
  bool Has(const std::string& part) const { return names_.contains(part); }

 private:
  // +1 for the left side, as geometry has it.
  double Lateral(int side) const { return (side == 0) != opt_.mislabel ? 1.0 : -1.0; }

  int SpineCount() const {
    return style_ == Style::kHumanIk || style_ == Style::kRokoko ? 4 : 3;
  }
  int NeckCount() const { return style_ == Style::kIClone ? 2 : 1; }

  std::string Trunk(const std::string& part, int i) const {
    switch (style_) {
      case Style::kMixamo: {
        const std::string n = part == "hips" ? "Hips" : part == "head" ? "Head" : part == "neck" ? "Neck"
                                                    : i == 0 ? "Spine" : absl::StrCat("Spine", i);
        return "mixamorig:" + n;
      }
      case Style::kHumanIk:
        return part == "hips" ? "Hips" : part == "head" ? "Head" : part == "neck" ? "Neck"
                                 : i == 0 ? "Spine" : absl::StrCat("Spine", i);
      case Style::kRokoko:
        return part == "hips" ? "Hips" : part == "head" ? "Head" : part == "neck" ? "Neck" : absl::StrCat("Spine", i + 1);
      case Style::kUnreal:
        return part == "head" ? "head" : absl::StrCat(part, "_0", i + 1);
      case Style::kIClone:
        return part == "head" ? "CC_Base_Head"
               : part == "neck" ? absl::StrCat("CC_Base_NeckTwist0", i + 1)
               : i == 0 ? "CC_Base_Waist" : absl::StrCat("CC_Base_Spine0", i);
      case Style::kBlender:
        return part == "hips" ? "DEF-hips" : part == "head" ? "DEF-head" : part == "neck" ? "DEF-neck"
                                                    : absl::StrCat("DEF-spine.00", i + 1);
      case Style::kNumbers:
        return "";
    }
    return "";
  }

  // The name of a limb part (thigh shin foot toe clavicle upperarm forearm
  // hand index1..3 thumb1..3 middle1..3 and helpers) on `side` (0 left).
  std::string Limb(const std::string& part, int side) const {
    const bool l = side == 0;
    static const std::map<std::string, std::array<const char*, 5>> kTable = {
        // part: mixamo/humanik, unreal, rokoko, iclone, blender
        {"thigh", {"UpLeg", "thigh", "Thigh", "Thigh", "thigh"}},
        {"shin", {"Leg", "calf", "Shin", "Calf", "shin"}},
        {"foot", {"Foot", "foot", "Foot", "Foot", "foot"}},
        {"toe", {"ToeBase", "ball", "Toe", "ToeBase", "toe"}},
        {"clavicle", {"Shoulder", "clavicle", "Shoulder", "Clavicle", "shoulder"}},
        {"upperarm", {"Arm", "upperarm", "Arm", "Upperarm", "upper_arm"}},
        {"forearm", {"ForeArm", "lowerarm", "ForeArm", "Forearm", "forearm"}},
        {"hand", {"Hand", "hand", "Hand", "Hand", "hand"}},
        {"index1", {"HandIndex1", "index_01", "IndexProximal", "Index1", "f_index.01"}},
        {"index2", {"HandIndex2", "index_02", "IndexMedial", "Index2", "f_index.02"}},
        {"index3", {"HandIndex3", "index_03", "IndexDistal", "Index3", "f_index.03"}},
        {"thumb1", {"HandThumb1", "thumb_01", "ThumbProximal", "Thumb1", "thumb.01"}},
        {"thumb2", {"HandThumb2", "thumb_02", "ThumbMedial", "Thumb2", "thumb.02"}},
        {"thumb3", {"HandThumb3", "thumb_03", "ThumbDistal", "Thumb3", "thumb.03"}},
        {"middle1", {"HandMiddle1", "middle_01", "MiddleProximal", "Mid1", "f_middle.01"}},
        {"middle2", {"HandMiddle2", "middle_02", "MiddleMedial", "Mid2", "f_middle.02"}},
        {"middle3", {"HandMiddle3", "middle_03", "MiddleDistal", "Mid3", "f_middle.03"}},
        {"uparm_twist", {"ArmRoll", "upperarm_twist_01", "", "UpperarmTwist01", ""}},
        {"forearm_twist", {"ForeArmRoll", "lowerarm_twist_01", "", "ForearmTwist01", ""}},
        {"thigh_twist", {"UpLegRoll", "thigh_twist_01", "", "ThighTwist01", ""}},
        {"shin_twist", {"LegRoll", "calf_twist_01", "", "CalfTwist01", ""}},
    };
    const auto& row = kTable.at(part);
    switch (style_) {
      case Style::kMixamo: return absl::StrCat("mixamorig:", l ? "Left" : "Right", row[0]);
      case Style::kHumanIk: return absl::StrCat(l ? "Left" : "Right", row[0]);
      case Style::kUnreal: return absl::StrCat(row[1], l ? "_l" : "_r");
      case Style::kRokoko: return *row[2] ? absl::StrCat(l ? "Left" : "Right", row[2]) : "";
      case Style::kIClone: return absl::StrCat("CC_Base_", l ? "L_" : "R_", row[3]);
      case Style::kBlender: return *row[4] ? absl::StrCat("DEF-", row[4], l ? ".L" : ".R") : "";
      case Style::kNumbers: return "";
    }
    return "";
  }

  void AddLeg(int side, int hub) {
    const double x = 10 * Lateral(side);
    const std::string s = side == 0 ? "l_" : "r_";
    const int thigh = Add(s + "thigh", Limb("thigh", side), hub, {x, -2, 0});
    const int shin = Add(s + "shin", Limb("shin", side), thigh, {0, -45, 0});
    const int foot = Add(s + "foot", Limb("foot", side), shin, {0, -45, 0});
    const int toe = Add(s + "toe", Limb("toe", side), foot, {0, -6, 12});
    if (style_ == Style::kMixamo && opt_.extras) Add("", Limb("toe", side) + "_End", toe, {0, 0, 4}, false);
    if (opt_.extras) {
      AddHelper(Limb("thigh_twist", side), thigh, {0, -20, 0});
      AddHelper(Limb("shin_twist", side), shin, {0, -20, 0});
    }
  }

  void AddArm(int side, int chest) {
    const double x = Lateral(side);
    const std::string s = side == 0 ? "l_" : "r_";
    const int clavicle = Add(s + "clavicle", Limb("clavicle", side), chest, {4 * x, 5, 0});
    const int upper = Add(s + "upperarm", Limb("upperarm", side), clavicle, {12 * x, 0, 0});
    const int fore = Add(s + "forearm", Limb("forearm", side), upper, {28 * x, 0, 0});
    const int hand = Add(s + "hand", Limb("hand", side), fore, {25 * x, 0, 0});
    if (opt_.extras) {
      AddHelper(Limb("uparm_twist", side), upper, {14 * x, 0, 0});
      AddHelper(Limb("forearm_twist", side), fore, {12 * x, 0, 0});
    }
    if (!opt_.fingers) return;
    struct Finger {
      const char* name;
      Eigen::Vector3d base;
    };
    for (const Finger& f : {Finger{"thumb", {3 * x, 0, 4}}, Finger{"index", {9 * x, 0, 2.5}},
                            Finger{"middle", {9.5 * x, 0, 0}}}) {
      int parent = hand;
      for (int k = 1; k <= 3; ++k) {
        const std::string part = absl::StrCat(f.name, k);
        parent = Add(s + part, Limb(part, side), parent, k == 1 ? f.base : Eigen::Vector3d(3 * x, 0, 0));
      }
    }
  }

  void AddHelper(const std::string& name, int parent, const Eigen::Vector3d& offset) {
    if (!name.empty()) Add("", name, parent, offset);
  }

  int Add(const std::string& part, std::string name, int parent, Eigen::Vector3d offset, bool channels = true) {
    if (style_ == Style::kNumbers || name.empty()) name = absl::StrCat("j", joints_.size());
    const double c = std::cos(opt_.facing), s = std::sin(opt_.facing);
    Joint j;
    j.name = name;
    j.parent = parent;
    j.offset = Eigen::Vector3d(c * offset.x() + s * offset.z(), offset.y(), -s * offset.x() + c * offset.z());
    if (channels) j.channels = {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
    if (parent < 0) j.channels.insert(j.channels.begin(), {Channel::kXposition, Channel::kYposition, Channel::kZposition});
    if (!part.empty()) names_[part] = name;
    joints_.push_back(std::move(j));
    return static_cast<int>(joints_.size()) - 1;
  }

  Style style_;
  Options opt_;
  std::vector<Joint> joints_;
  std::map<std::string, std::string> names_;
};

std::vector<std::string> Slot(const InferredRig& rig, absl::string_view slot) {
  return rig.map.slots[*SlotFromName(slot)];
}

// The slots a humanoid of HumanoidBuilder should get, from its name table.
void ExpectHumanoidMap(const InferredRig& rig, const HumanoidBuilder& b, Style style, const Options& opt) {
  using V = std::vector<std::string>;
  const bool unreal = style == Style::kUnreal, iclone = style == Style::kIClone;
  if (unreal) {
    EXPECT_EQ(Slot(rig, "pelvis"), (V{b["root"], b["pelvis"]}));
  } else if (iclone) {
    EXPECT_EQ(Slot(rig, "pelvis"), (V{b["hip"], b["pelvis"]}));
  } else if (b.Has("reference")) {
    EXPECT_EQ(Slot(rig, "pelvis"), (V{b["reference"], b["hips"]}));
  } else {
    EXPECT_EQ(Slot(rig, "pelvis"), (V{b["hips"]}));
  }
  if (b.Has("spine3")) {  // four spine joints: two below, one between, the chest
    EXPECT_EQ(Slot(rig, "lower_back"), (V{b["spine0"], b["spine1"]}));
    EXPECT_EQ(Slot(rig, "spine"), (V{b["spine2"]}));
    EXPECT_EQ(Slot(rig, "chest"), (V{b["spine3"]}));
  } else {
    EXPECT_EQ(Slot(rig, "lower_back"), (V{b["spine0"]}));
    EXPECT_EQ(Slot(rig, "spine"), (V{b["spine1"]}));
    EXPECT_EQ(Slot(rig, "chest"), (V{b["spine2"]}));
  }
  EXPECT_EQ(Slot(rig, "neck"), (V{b["neck0"]}));
  EXPECT_EQ(Slot(rig, "upper_neck"), b.Has("neck1") ? V{b["neck1"]} : V{});
  EXPECT_EQ(Slot(rig, "head"), (V{b["head"]}));
  for (const auto& [side, p] : {std::pair{"left_", "l_"}, std::pair{"right_", "r_"}}) {
    const std::string s = side, q = p;
    EXPECT_EQ(Slot(rig, s + "thigh"), (V{b[q + "thigh"]})) << s;
    EXPECT_EQ(Slot(rig, s + "shin"), (V{b[q + "shin"]})) << s;
    EXPECT_EQ(Slot(rig, s + "foot"), (V{b[q + "foot"]})) << s;
    EXPECT_EQ(Slot(rig, s + "toes"), (V{b[q + "toe"]})) << s;
    EXPECT_EQ(Slot(rig, s + "clavicle"), (V{b[q + "clavicle"]})) << s;
    EXPECT_EQ(Slot(rig, s + "upper_arm"), (V{b[q + "upperarm"]})) << s;
    EXPECT_EQ(Slot(rig, s + "forearm"), (V{b[q + "forearm"]})) << s;
    EXPECT_EQ(Slot(rig, s + "wrist"), (V{b[q + "hand"]})) << s;
    if (opt.fingers) {
      EXPECT_EQ(Slot(rig, s + "fingers"), (V{b[q + "index1"], b[q + "index2"]})) << s;
      EXPECT_EQ(Slot(rig, s + "thumb"), (V{b[q + "thumb1"]})) << s;
    } else {
      EXPECT_TRUE(Slot(rig, s + "fingers").empty()) << s;
      EXPECT_TRUE(Slot(rig, s + "thumb").empty()) << s;
    }
  }
}

struct ConventionCase {
  Style style;
  const char* convention;
};

class ConventionTest : public ::testing::TestWithParam<std::tuple<ConventionCase, bool, bool>> {};

TEST_P(ConventionTest, InfersEverySlotWithCertainty) {
  const auto& [c, extras, fingers] = GetParam();
  const Options opt{.extras = extras, .fingers = fingers};
  HumanoidBuilder b(c.style, opt);
  const Skeleton skeleton = b.Build();
  const InferredRig rig = InferRigMap(skeleton);
  EXPECT_EQ(rig.convention, c.convention);
  EXPECT_TRUE(rig.unplaced.empty()) << absl::StrJoin(rig.unplaced, ", ");
  ExpectHumanoidMap(rig, b, c.style, opt);
  EXPECT_EQ(rig.confidence, InferConfidence::kCertain) << FormatInferredRig(rig);
  // The map resolves, and every joint of the skeleton is in it.
  absl::StatusOr<ResolvedRig> resolved = ResolveRig(rig.map, skeleton);
  ASSERT_TRUE(resolved.ok()) << resolved.status();
  EXPECT_TRUE(resolved->missing_joints.empty());
  // What inspect prints reads back as the same map.
  absl::StatusOr<RigMap> back = ParseRigMap(FormatInferredRig(rig), "inferred");
  ASSERT_TRUE(back.ok()) << back.status() << "\n" << FormatInferredRig(rig);
  EXPECT_EQ(back->slots, rig.map.slots);
  EXPECT_EQ(back->ignored, rig.map.ignored);
}

INSTANTIATE_TEST_SUITE_P(
    Conventions, ConventionTest,
    ::testing::Combine(::testing::Values(ConventionCase{Style::kMixamo, "mixamo"},
                                         ConventionCase{Style::kUnreal, "unreal"},
                                         ConventionCase{Style::kHumanIk, "humanik"},
                                         ConventionCase{Style::kRokoko, "rokoko"},
                                         ConventionCase{Style::kIClone, "iclone"},
                                         ConventionCase{Style::kBlender, "generic"}),
                       ::testing::Bool(), ::testing::Bool()));

TEST(RigInferTest, HelperJointsAreIgnored) {
  HumanoidBuilder b(Style::kUnreal, {.extras = true});
  const InferredRig rig = InferRigMap(b.Build());
  for (const char* helper : {"ik_foot_root", "ik_hand_gun", "upperarm_twist_01_l", "calf_twist_01_r"}) {
    EXPECT_NE(std::find(rig.map.ignored.begin(), rig.map.ignored.end(), helper), rig.map.ignored.end()) << helper;
  }
}

TEST(RigInferTest, TwistJointsInsideAChainJoinTheirSlot) {
  // A twist joint between the upper arm and the forearm carries the forearm:
  // it composes into the upper arm's slot rather than being dropped.
  std::vector<Joint> joints = HumanoidBuilder(Style::kHumanIk, {}).Build().joints();
  Skeleton base = *Skeleton::Create(joints);
  const int arm = base.FindJoint("LeftArm"), fore = base.FindJoint("LeftForeArm");
  Joint twist;
  twist.name = "LeftArmTwist";
  twist.parent = arm;
  twist.offset = joints[fore].offset / 2;
  twist.channels = joints[fore].channels;
  joints[fore].offset /= 2;
  // Insert right after LeftArm so parents stay before children.
  joints.insert(joints.begin() + arm + 1, twist);
  for (size_t j = arm + 2; j < joints.size(); ++j) {
    if (joints[j].parent > arm) ++joints[j].parent;
  }
  joints[fore + 1].parent = arm + 1;
  const Skeleton skeleton = *Skeleton::Create(joints);
  const InferredRig rig = InferRigMap(skeleton);
  EXPECT_EQ(Slot(rig, "left_upper_arm"), (std::vector<std::string>{"LeftArm", "LeftArmTwist"}));
  EXPECT_EQ(Slot(rig, "left_forearm"), (std::vector<std::string>{"LeftForeArm"}));
  EXPECT_TRUE(ResolveRig(rig.map, skeleton).ok());
}

TEST(RigInferTest, MeaninglessNamesFallBackToTopologyAndGeometry) {
  for (double facing : {0.0, 1.5707963267948966, 3.14159, -2.0}) {
    for (bool fingers : {true, false}) {
      HumanoidBuilder b(Style::kNumbers, {.fingers = fingers, .facing = facing});
      const Skeleton skeleton = b.Build();
      const InferredRig rig = InferRigMap(skeleton);
      SCOPED_TRACE(absl::StrCat("facing ", facing, " fingers ", fingers));
      EXPECT_EQ(rig.convention, "none");
      EXPECT_TRUE(rig.unplaced.empty());
      ExpectHumanoidMap(rig, b, Style::kNumbers, {.fingers = fingers});
      EXPECT_EQ(rig.confidence, InferConfidence::kGuess);
      EXPECT_EQ(rig.sources[*SlotFromName("left_thigh")], SlotSource::kTopology);
      EXPECT_TRUE(ResolveRig(rig.map, skeleton).ok());
    }
  }
}

TEST(RigInferTest, SideTokensAtEitherEndAndInAnyCase) {
  // Blender's ".L" suffix, Unreal's "_l", "Left" prefixes and "L_" all tell the side.
  for (Style style : {Style::kBlender, Style::kUnreal, Style::kHumanIk, Style::kIClone}) {
    for (double facing : {0.0, 3.14159}) {
      HumanoidBuilder b(style, {.facing = facing});
      const InferredRig rig = InferRigMap(b.Build());
      EXPECT_EQ(Slot(rig, "left_thigh"), (std::vector<std::string>{b["l_thigh"]}));
      EXPECT_EQ(Slot(rig, "right_wrist"), (std::vector<std::string>{b["r_hand"]}));
    }
  }
}

TEST(RigInferTest, NamesThatContradictTheGeometryDecideButLowerTheConfidence) {
  HumanoidBuilder b(Style::kHumanIk, {.mislabel = true});
  const InferredRig rig = InferRigMap(b.Build());
  EXPECT_EQ(Slot(rig, "left_thigh"), (std::vector<std::string>{"LeftUpLeg"}));
  EXPECT_EQ(rig.sources[*SlotFromName("left_thigh")], SlotSource::kName);
  EXPECT_EQ(rig.confidence, InferConfidence::kLikely);
  ASSERT_FALSE(rig.notes.empty());
  EXPECT_THAT(rig.notes.front(), HasSubstr("named left lie on the right"));
}

Skeleton Without(const Skeleton& skeleton, const std::string& top) {
  const int cut = skeleton.FindJoint(top);
  std::vector<Joint> kept;
  std::vector<int> new_index(skeleton.num_joints(), -1);
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    int a = j;
    while (a >= 0 && a != cut) a = skeleton.joint(a).parent;
    if (a == cut) continue;
    Joint joint = skeleton.joint(j);
    if (joint.parent >= 0) joint.parent = new_index[joint.parent];
    new_index[j] = static_cast<int>(kept.size());
    kept.push_back(joint);
  }
  return *Skeleton::Create(kept);
}

TEST(RigInferTest, OneLegMissingIsAnErrorNamingTheJoints) {
  const Skeleton skeleton = Without(HumanoidBuilder(Style::kMixamo, {}).Build(), "mixamorig:RightUpLeg");
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(skeleton, {});
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(rig.status().message(), HasSubstr("no joint is named as a right thigh"));
  EXPECT_THAT(rig.status().message(), HasSubstr("mixamorig:LeftUpLeg"));
  EXPECT_THAT(rig.status().message(), HasSubstr("'partial'"));
}

TEST(RigInferTest, TwoHeadsIsAnErrorNamingThem) {
  std::vector<Joint> joints = HumanoidBuilder(Style::kMixamo, {}).Build().joints();
  const Skeleton base = *Skeleton::Create(joints);
  Joint neck = base.joint(base.FindJoint("mixamorig:Neck"));
  neck.name = "mixamorig:Neck2";
  neck.offset.x() += 5;
  joints.push_back(neck);
  Joint head = base.joint(base.FindJoint("mixamorig:Head"));
  head.name = "mixamorig:Head2";
  head.parent = static_cast<int>(joints.size()) - 1;
  joints.push_back(head);
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(*Skeleton::Create(joints), {});
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(rig.status().message(), HasSubstr("several joints are named as heads: mixamorig:Head, mixamorig:Head2"));
}

Skeleton WithTail(const Skeleton& skeleton) {
  std::vector<Joint> joints = skeleton.joints();
  Joint tail;
  tail.name = "Tail";
  tail.parent = 0;
  tail.offset = {0, 0, -10};
  tail.channels = {Channel::kZrotation};
  joints.push_back(tail);
  return *Skeleton::Create(joints);
}

TEST(RigInferTest, PartialOverridePlacesWhatInferenceCannot) {
  const Skeleton skeleton = WithTail(HumanoidBuilder(Style::kIClone, {.extras = true}).Build());
  absl::StatusOr<ResolvedRig> bare = ResolveRigFor(skeleton, {});
  ASSERT_FALSE(bare.ok());
  EXPECT_THAT(bare.status().message(), HasSubstr("joints not placed: Tail"));

  absl::StatusOr<RigMap> partial = ParseRigMap(
      "motionsearch-rig-map 1\nname tail_fix\npartial\nignore Tail\n"
      "left_fingers CC_Base_L_Mid1 CC_Base_L_Mid2\n",
      "tail.rigmap");
  ASSERT_TRUE(partial.ok()) << partial.status();
  EXPECT_TRUE(partial->partial);
  absl::StatusOr<RigChoice> choice = ChooseRigFor(skeleton, {*partial});
  ASSERT_TRUE(choice.ok()) << choice.status();
  EXPECT_TRUE(choice->inferred);
  EXPECT_EQ(choice->rig.map_name, "inferred(iclone)+tail_fix");
  const int fingers = *SlotFromName("left_fingers");
  EXPECT_EQ(choice->inference.sources[fingers], SlotSource::kOverride);
  EXPECT_EQ(choice->rig.chains[fingers],
            (std::vector<int>{skeleton.FindJoint("CC_Base_L_Mid1"), skeleton.FindJoint("CC_Base_L_Mid2")}));
  EXPECT_EQ(choice->rig.joint_slot[skeleton.FindJoint("CC_Base_L_Index1")], -1);
  EXPECT_EQ(choice->rig.joint_slot[skeleton.FindJoint("Tail")], -1);
  // The rest is inferred: the right fingers keep the index.
  EXPECT_EQ(choice->rig.chains[*SlotFromName("right_fingers")].front(), skeleton.FindJoint("CC_Base_R_Index1"));
  // The partial map formats with its keyword and reads back.
  absl::StatusOr<RigMap> back = ParseRigMap(FormatRigMap(*partial), "x");
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(back->partial);
}

TEST(RigInferTest, CompleteMapsAndBuiltInsComeFirst) {
  HumanoidBuilder b(Style::kIClone, {});
  const Skeleton skeleton = b.Build();
  absl::StatusOr<RigChoice> inferred = ChooseRigFor(skeleton, {});
  ASSERT_TRUE(inferred.ok()) << inferred.status();
  EXPECT_TRUE(inferred->inferred);
  EXPECT_EQ(inferred->rig.map_name, "inferred(iclone)");
  // A complete map that fits is used as it is.
  RigMap full = inferred->inference.map;
  full.name = "hand_written";
  std::swap(full.slots[*SlotFromName("lower_back")], full.slots[*SlotFromName("spine")]);
  absl::StatusOr<RigChoice> chosen = ChooseRigFor(skeleton, {full});
  ASSERT_TRUE(chosen.ok()) << chosen.status();
  EXPECT_FALSE(chosen->inferred);
  EXPECT_EQ(chosen->rig.map_name, "hand_written");
  // A complete map meant for this rig that does not fit stays an error.
  full.slots[*SlotFromName("head")].clear();
  absl::StatusOr<RigChoice> broken = ChooseRigFor(skeleton, {full});
  ASSERT_FALSE(broken.ok());
  EXPECT_THAT(broken.status().message(), HasSubstr("CC_Base_Head"));
}

TEST(RigInferTest, RandomTreesNeverCrashAndSucceedOnlyWithAValidMap) {
  // Trees of 1..60 joints with names drawn from body words, helpers and
  // nonsense, random parents and offsets (some zero): inference answers
  // every one, and whatever ChooseRigFor accepts resolves.
  const std::vector<std::string> words = {"Hips", "Spine", "LeftUpLeg", "RightUpLeg", "LeftLeg", "Head",
                                          "Neck", "LeftArm", "RightArm", "LeftHand", "thumb_01_l", "index_01_r",
                                          "Twist", "ik_foot_l", "x", "LeftFoot", "RightToeBase", "root", ""};
  uint64_t state = 12345;
  auto next = [&](uint64_t n) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return (state >> 33) % n;
  };
  int accepted = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const int n = 1 + static_cast<int>(next(60));
    std::vector<Joint> joints(n);
    for (int j = 0; j < n; ++j) {
      joints[j].name = absl::StrCat(words[next(words.size())], "_", j);
      joints[j].parent = j == 0 ? -1 : static_cast<int>(next(j));
      if (next(4) != 0) {
        joints[j].offset = Eigen::Vector3d(static_cast<double>(next(21)) - 10, static_cast<double>(next(21)) - 10,
                                           static_cast<double>(next(21)) - 10);
      }
      if (next(5) != 0) joints[j].channels = {Channel::kZrotation};
    }
    absl::StatusOr<Skeleton> skeleton = Skeleton::Create(joints);
    ASSERT_TRUE(skeleton.ok()) << skeleton.status();
    const InferredRig inferred = InferRigMap(*skeleton);
    if (!inferred.unplaced.empty()) EXPECT_FALSE(inferred.failure.empty());
    absl::StatusOr<RigChoice> choice = ChooseRigFor(*skeleton, {});
    if (!choice.ok()) continue;
    ++accepted;
    EXPECT_TRUE(ResolveRig(choice->inference.map, *skeleton).ok());
  }
  // The humanoid builder's trees are accepted; random ones rarely are.
  EXPECT_LT(accepted, 400);
}

TEST(RigInferTest, CmuLookalikeNamesThatTheBuiltInMapDoesNotFitAreInferred) {
  // HumanIK's Hips/LeftUpLeg match the CMU BVH map's signature, but its four
  // spine joints and its hand do not fit that map.
  HumanoidBuilder b(Style::kHumanIk, {});
  const Skeleton skeleton = b.Build();
  absl::StatusOr<RigChoice> choice = ChooseRigFor(skeleton, {});
  ASSERT_TRUE(choice.ok()) << choice.status();
  EXPECT_TRUE(choice->inferred);
  EXPECT_EQ(choice->rig.map_name, "inferred(humanik)");
}

}  // namespace
}  // namespace motionsearch
