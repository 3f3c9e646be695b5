#include "common/body/rig_map.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

// A skeleton with the given joints, each the child of the one named with it.
Skeleton Chain(const std::vector<std::pair<std::string, std::string>>& joints) {
  std::vector<Joint> out;
  for (const auto& [name, parent] : joints) {
    Joint j;
    j.name = name;
    for (size_t i = 0; i < out.size(); ++i) {
      if (out[i].name == parent) j.parent = static_cast<int>(i);
    }
    out.push_back(j);
  }
  return *Skeleton::Create(std::move(out));
}

// Every CMU BVH joint (but `without`), in the files' order and parent structure.
Skeleton CmuBvhSkeleton(const std::string& without = "") {
  std::vector<std::pair<std::string, std::string>> j = {{"Hips", ""}};
  for (const char* side : {"Left", "Right"}) {
    const std::string s = side, h = s == "Left" ? "LHipJoint" : "RHipJoint";
    j.insert(j.end(), {{h, "Hips"}, {s + "UpLeg", h}, {s + "Leg", s + "UpLeg"}, {s + "Foot", s + "Leg"},
                       {s + "ToeBase", s + "Foot"}});
  }
  j.insert(j.end(), {{"LowerBack", "Hips"}, {"Spine", "LowerBack"}, {"Spine1", "Spine"}, {"Neck", "Spine1"},
                     {"Neck1", "Neck"}, {"Head", "Neck1"}});
  for (const char* side : {"Left", "Right"}) {
    const std::string s = side, t = s == "Left" ? "LThumb" : "RThumb";
    j.insert(j.end(), {{s + "Shoulder", "Spine1"}, {s + "Arm", s + "Shoulder"}, {s + "ForeArm", s + "Arm"},
                       {s + "Hand", s + "ForeArm"}, {s + "FingerBase", s + "Hand"},
                       {s + "HandIndex1", s + "FingerBase"}, {t, s + "Hand"}});
  }
  std::erase_if(j, [&](const auto& joint) { return joint.first == without; });
  return Chain(j);
}

TEST(RigMapTest, SlotsAreGroupedByLeafAndCoverEveryLeaf) {
  int total = 0;
  for (int leaf = kFirstLeaf; leaf < kNumBodyNodes; ++leaf) {
    const SlotRange r = LeafSlots(NodeAt(leaf));
    ASSERT_GT(r.count, 0);
    EXPECT_EQ(r.first, total) << "slots must follow leaf order";
    for (int s = r.first; s < r.first + r.count; ++s) EXPECT_EQ(SlotLeaf(s), NodeAt(leaf));
    total += r.count;
  }
  EXPECT_EQ(total, kNumSlots);
  EXPECT_EQ(SlotName(kPelvisSlot), "pelvis");
}

TEST(RigMapTest, BuiltInCmuBvhMapResolvesEveryJoint) {
  const Skeleton s = CmuBvhSkeleton();
  ASSERT_EQ(s.num_joints(), 31);
  absl::StatusOr<const RigMap*> map = BuiltInRigMapFor(s);
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ((*map)->name, "cmu-bvh");
  absl::StatusOr<ResolvedRig> rig = ResolveRig(**map, s);
  ASSERT_TRUE(rig.ok()) << rig.status();
  EXPECT_TRUE(rig->missing_joints.empty());
  EXPECT_TRUE(rig->empty_slots.empty());
  for (int j = 0; j < s.num_joints(); ++j) EXPECT_GE(rig->joint_slot[j], 0) << s.joint(j).name;
  const int thigh = *SlotFromName("left_thigh");
  EXPECT_EQ(rig->chains[thigh], (std::vector<int>{s.FindJoint("LHipJoint"), s.FindJoint("LeftUpLeg")}));
}

TEST(RigMapTest, ReportsUnmappedJointsByName) {
  Skeleton s = CmuBvhSkeleton();
  std::vector<Joint> joints = s.joints();
  Joint prop;
  prop.name = "Sword";
  prop.parent = s.FindJoint("RightHand");
  joints.push_back(prop);
  Joint tail;
  tail.name = "Tail";
  tail.parent = 0;
  joints.push_back(tail);
  absl::StatusOr<ResolvedRig> rig = ResolveRig(CmuBvhRigMap(), *Skeleton::Create(joints));
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(rig.status().message(), HasSubstr("Sword, Tail"));
}

TEST(RigMapTest, ReportsMissingJointsAndEmptySlots) {
  absl::StatusOr<ResolvedRig> rig = ResolveRig(CmuBvhRigMap(), CmuBvhSkeleton("LThumb"));
  ASSERT_TRUE(rig.ok()) << rig.status();
  EXPECT_EQ(rig->missing_joints, (std::vector<std::string>{"LThumb"}));
  EXPECT_EQ(rig->empty_slots, (std::vector<int>{*SlotFromName("left_thumb")}));
}

TEST(RigMapTest, RefusesABodyPartWithNoJoints) {
  absl::StatusOr<RigMap> map = ParseRigMap("motionsearch-rig-map 1\npelvis root\nhead skull\n", "m.txt");
  ASSERT_TRUE(map.ok()) << map.status();
  absl::StatusOr<ResolvedRig> rig = ResolveRig(*map, Chain({{"root", ""}, {"skull", "root"}}));
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(rig.status().message(), HasSubstr("body part 'left_arm'"));
}

TEST(RigMapTest, ChainsMustRunParentToChild) {
  RigMap map = CmuBvhRigMap();
  map.slots[*SlotFromName("left_thigh")] = {"LeftUpLeg", "LHipJoint"};
  absl::StatusOr<ResolvedRig> rig = ResolveRig(map, CmuBvhSkeleton());
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(rig.status().message(), HasSubstr("'LHipJoint' is not a child of 'LeftUpLeg'"));
}

TEST(RigMapTest, PelvisMustStartAtTheRoot) {
  RigMap map = CmuBvhRigMap();
  map.slots[kPelvisSlot] = {"LowerBack"};
  map.slots[*SlotFromName("lower_back")] = {"Hips"};
  absl::StatusOr<ResolvedRig> rig = ResolveRig(map, CmuBvhSkeleton());
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(rig.status().message(), HasSubstr("'pelvis' must start at the root joint 'Hips'"));
}

TEST(RigMapTest, NoBuiltInMapForAnUnknownRig) {
  absl::StatusOr<const RigMap*> map = BuiltInRigMapFor(Chain({{"CC_Base_Hip", ""}}));
  ASSERT_FALSE(map.ok());
  EXPECT_THAT(map.status().message(), HasSubstr("docs/rig-map.md"));
}

TEST(RigMapTest, FileFormatRoundTrips) {
  absl::StatusOr<RigMap> back = ParseRigMap(FormatRigMap(CmuAsfRigMap()), "x");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->name, "cmu-asf");
  EXPECT_EQ(back->slots, CmuAsfRigMap().slots);
}

TEST(RigMapTest, ParseErrorsNameTheLine) {
  struct Case {
    std::string text, expected;
  };
  const std::vector<Case> cases = {
      {"", "x:1: empty rig map"},
      {"pelvis Hips\n", "x:1: expected the header 'motionsearch-rig-map 1'"},
      {"motionsearch-rig-map 2\n", "x:1: expected the header"},
      {"motionsearch-rig-map 1\n# note\nelbow Arm\n", "x:3: unknown slot 'elbow'"},
      {"motionsearch-rig-map 1\npelvis Hips\nhead Hips\n", "x:3: joint 'Hips' already mapped on line 2"},
      {"motionsearch-rig-map 1\nhead A\nhead B\n", "x:3: slot 'head' given twice"},
      {"motionsearch-rig-map 1\nignore\n", "x:2: 'ignore' names no joint"},
      {"motionsearch-rig-map 1\nname a b\n", "x:2: expected 'name NAME'"},
  };
  for (const Case& c : cases) {
    absl::StatusOr<RigMap> map = ParseRigMap(c.text, "x");
    ASSERT_FALSE(map.ok()) << c.text;
    EXPECT_THAT(map.status().message(), HasSubstr(c.expected)) << c.text;
  }
}

}  // namespace
}  // namespace motionsearch
