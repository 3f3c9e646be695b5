// LoadIndexedTake and ExportTakeRange on synthetic takes written to files:
// what they give back, in which order, and every error they promise.
#include "common/search/take_export.h"

#include <map>
#include <set>
#include <string>
#include <vector>

#include "common/body/hierarchy.h"
#include "common/body/mirror.h"
#include "common/import/bvh_writer.h"
#include "common/import/import.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

Motion SyntheticWalk(int num_frames) {
  absl::StatusOr<synth::TakeParams> params = synth::SampleTakeParams("walk", 7, 120);
  EXPECT_TRUE(params.ok()) << params.status();
  params->num_frames = num_frames;
  absl::StatusOr<Motion> take = synth::GenerateTake(*params);
  EXPECT_TRUE(take.ok()) << take.status();
  return *take;
}

class TakeExportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = dir_.File("walk.bvh");
    ASSERT_TRUE(WriteBvhFile(SyntheticWalk(240), path_).ok());
    absl::StatusOr<Motion> written = LoadMotion(path_);
    ASSERT_TRUE(written.ok()) << written.status();
    take_ = *written;
    info_ = MotionInfo::Of(take_);
  }
  testing::TempDir dir_;
  std::string path_;
  Motion take_;
  MotionInfo info_;
};

TEST_F(TakeExportTest, LoadsTheFileTheIndexRecorded) {
  absl::StatusOr<Motion> loaded = LoadIndexedTake(info_);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->num_frames, 240);
  EXPECT_EQ(loaded->skeleton.num_joints(), take_.skeleton.num_joints());
  ASSERT_EQ(loaded->rotations.size(), take_.rotations.size());
  EXPECT_TRUE(loaded->rotations[1000].isApprox(take_.rotations[1000]));
}

TEST_F(TakeExportTest, MissingSourceIsFailedPreconditionNamingTakeAndPathOnlyWhenShown) {
  MotionInfo gone = info_;
  gone.source_path = dir_.File("gone.bvh");
  absl::StatusOr<Motion> shown = LoadIndexedTake(gone);
  EXPECT_EQ(shown.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(shown.status().message(), HasSubstr("motion 'walk'"));
  EXPECT_THAT(shown.status().message(), HasSubstr(gone.source_path));
  absl::StatusOr<Motion> hidden = LoadIndexedTake(gone, {}, SourcePathInErrors::kHidden);
  EXPECT_EQ(hidden.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(hidden.status().message(), HasSubstr("motion 'walk'"));
  EXPECT_THAT(hidden.status().message(), Not(HasSubstr(dir_.path())));
}

TEST_F(TakeExportTest, ChangedSourceIsFailedPreconditionWithBothFrameCounts) {
  ASSERT_TRUE(WriteBvhFile(SliceFrames(take_, 0, 100), path_).ok());
  absl::StatusOr<Motion> shown = LoadIndexedTake(info_);
  EXPECT_EQ(shown.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(shown.status().message(), HasSubstr(path_ + " changed since it was indexed: the index has 240 frames"));
  EXPECT_THAT(shown.status().message(), HasSubstr("the file now 100"));
  absl::StatusOr<Motion> hidden = LoadIndexedTake(info_, {}, SourcePathInErrors::kHidden);
  EXPECT_EQ(hidden.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(hidden.status().message(), HasSubstr("the source of motion 'walk' changed since it was indexed"));
  EXPECT_THAT(hidden.status().message(), Not(HasSubstr(dir_.path())));
}

TEST_F(TakeExportTest, AStoppedRequestStopsReading) {
  const StopToken expired(StopToken::Clock::now() - std::chrono::seconds(1));
  ImportLimits limits;
  limits.stop = &expired;
  EXPECT_EQ(LoadIndexedTake(info_, limits).status().code(), absl::StatusCode::kDeadlineExceeded);
}

TEST_F(TakeExportTest, ExportsTheRangeWithEveryJointsLeafNode) {
  absl::StatusOr<TakeExport> out = ExportTakeRange(take_, FrameRange{30, 130}, false, {});
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->motion.num_frames, 100);
  EXPECT_EQ(out->motion.fps, take_.fps);
  EXPECT_TRUE(out->motion.rotation(0, 3).isApprox(take_.rotation(30, 3)));
  ASSERT_EQ(static_cast<int>(out->joint_nodes.size()), take_.skeleton.num_joints());
  std::set<std::string> named;
  for (const std::string& node : out->joint_nodes) {
    if (node.empty()) continue;
    const std::optional<BodyNode> n = NodeFromName(node);
    ASSERT_TRUE(n.has_value()) << node;
    EXPECT_TRUE(IsLeaf(*n)) << node;
    named.insert(node);
  }
  // CMU31's limbs all place: every leaf of the hierarchy carries some joint.
  EXPECT_EQ(static_cast<int>(named.size()), kNumBodyNodes - kFirstLeaf);
  const int left_elbow = take_.skeleton.FindJoint("LeftForeArm");
  ASSERT_GE(left_elbow, 0);
  EXPECT_EQ(out->joint_nodes[left_elbow], "left_arm");  // file order is index order for a parsed BVH
}

TEST_F(TakeExportTest, MirroredIsMirrorMotionOfTheRange) {
  absl::StatusOr<TakeExport> out = ExportTakeRange(take_, FrameRange{0, 240}, true, {});
  ASSERT_TRUE(out.ok()) << out.status();
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(take_.skeleton, {});
  ASSERT_TRUE(rig.ok());
  absl::StatusOr<Motion> expected = MirrorMotion(take_, *rig);
  ASSERT_TRUE(expected.ok());
  ASSERT_EQ(out->motion.rotations.size(), expected->rotations.size());
  for (size_t i = 0; i < expected->rotations.size(); i += 97) {
    EXPECT_TRUE(out->motion.rotations[i].isApprox(expected->rotations[i])) << i;
  }
  // Not the unmirrored frames.
  EXPECT_FALSE(out->motion.rotation(60, take_.skeleton.FindJoint("LeftArm"))
                   .isApprox(take_.rotation(60, take_.skeleton.FindJoint("LeftArm")), 1e-3));
  EXPECT_EQ(out->joint_nodes.size(), static_cast<size_t>(take_.skeleton.num_joints()));
}

TEST_F(TakeExportTest, JointNodesFollowTheFilesOrderNotTheSkeletons) {
  // The same take with its joints breadth first: a valid skeleton (parents
  // first) that the BVH file lists in another order than its indices.
  const Skeleton& dfs = take_.skeleton;
  std::vector<int> bfs = {0};
  for (size_t i = 0; i < bfs.size(); ++i) {
    for (int j = 0; j < dfs.num_joints(); ++j) {
      if (dfs.joint(j).parent == bfs[i]) bfs.push_back(j);
    }
  }
  std::vector<int> new_index(dfs.num_joints());
  for (int k = 0; k < dfs.num_joints(); ++k) new_index[bfs[k]] = k;
  std::vector<Joint> joints;
  for (int old : bfs) {
    Joint j = dfs.joint(old);
    if (j.parent >= 0) j.parent = new_index[j.parent];
    joints.push_back(j);
  }
  absl::StatusOr<Skeleton> skeleton = Skeleton::Create(joints);
  ASSERT_TRUE(skeleton.ok()) << skeleton.status();
  Motion reordered = MakeRestMotion(*skeleton, take_.num_frames, take_.fps);
  for (int f = 0; f < take_.num_frames; ++f) {
    for (int k = 0; k < dfs.num_joints(); ++k) {
      reordered.rotations[f * dfs.num_joints() + k] = take_.rotation(f, bfs[k]);
      reordered.translations[f * dfs.num_joints() + k] = take_.translation(f, bfs[k]);
    }
  }
  ASSERT_NE(BvhJointOrder(*skeleton), bfs) << "the test needs an order the file does not keep";

  absl::StatusOr<TakeExport> original = ExportTakeRange(take_, FrameRange{0, 10}, false, {});
  absl::StatusOr<TakeExport> out = ExportTakeRange(reordered, FrameRange{0, 10}, false, {});
  ASSERT_TRUE(original.ok() && out.ok());
  std::map<std::string, std::string> node_of;  // by joint name
  for (int j = 0; j < dfs.num_joints(); ++j) node_of[dfs.joint(j).name] = original->joint_nodes[j];
  const std::vector<int> order = BvhJointOrder(out->motion.skeleton);
  ASSERT_EQ(out->joint_nodes.size(), order.size());
  for (size_t i = 0; i < order.size(); ++i) {
    EXPECT_EQ(out->joint_nodes[i], node_of[out->motion.skeleton.joint(order[i]).name]) << i;
  }
}

TEST(TakeExport, EveryJointGetsThreeRotationChannels) {
  std::vector<Joint> joints(2);
  joints[0].name = "root";
  joints[0].channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition, Channel::kXrotation};
  joints[1].name = "bone";
  joints[1].parent = 0;
  joints[1].offset = Eigen::Vector3d(0, 1, 0);
  absl::StatusOr<Skeleton> skeleton = Skeleton::Create(joints);
  ASSERT_TRUE(skeleton.ok());
  absl::StatusOr<TakeExport> out = ExportTakeRange(MakeRestMotion(*skeleton, 5, 30), FrameRange{1, 4}, false, {});
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->motion.num_frames, 3);
  for (const Joint& j : out->motion.skeleton.joints()) {
    int rotations = 0;
    for (Channel c : j.channels) rotations += IsRotation(c) ? 1 : 0;
    EXPECT_EQ(rotations, 3) << j.name;
  }
  EXPECT_EQ(out->motion.skeleton.joint(0).channels.size(), 6u);  // positions kept
  // Two joints place no body node: no rig, so no joint nodes, and no mirror.
  EXPECT_TRUE(out->joint_nodes.empty());
  absl::StatusOr<TakeExport> mirrored = ExportTakeRange(MakeRestMotion(*skeleton, 5, 30), FrameRange{0, 5}, true, {});
  EXPECT_EQ(mirrored.status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST_F(TakeExportTest, ARangeOutsideTheTakeIsInvalidArgument) {
  for (const FrameRange& r : {FrameRange{0, 241}, FrameRange{-1, 10}, FrameRange{50, 50}, FrameRange{0, -1}}) {
    absl::StatusOr<TakeExport> out = ExportTakeRange(take_, r, false, {});
    EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument) << r.begin << ":" << r.end;
    EXPECT_THAT(out.status().message(), HasSubstr("240 frames"));
  }
}

}  // namespace
}  // namespace motionsearch
