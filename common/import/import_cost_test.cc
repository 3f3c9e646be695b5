#include "common/import/import_cost.h"

#include <string>

#include "absl/strings/str_cat.h"
#include "common/import/asf_amc_reader.h"
#include "common/import/assimp_writer.h"
#include "common/import/bvh_reader.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

// A root with 6 channels and `zero_joints` joints of CHANNELS 0 below it,
// declaring `frames` frames but holding only `lines` frame lines.
std::string ZeroChannelBvh(int zero_joints, int frames, int lines) {
  std::string text = "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation "
                     "Xrotation Yrotation\n";
  for (int j = 0; j < zero_joints; ++j) absl::StrAppend(&text, "JOINT J", j, "\n{\nOFFSET 0 1 0\nCHANNELS 0\n");
  text += "End Site\n{\nOFFSET 0 1 0\n}\n";
  for (int j = 0; j < zero_joints; ++j) text += "}\n";
  absl::StrAppend(&text, "}\nMOTION\nFrames: ", frames, "\nFrame Time: 0.008333\n");
  for (int f = 0; f < lines; ++f) text += "0 0 0 0 0 0\n";
  return text;
}

TEST(ImportCostTest, BvhCountsEveryJointWhateverItsChannels) {
  // 30 joints of CHANNELS 0 still cost 56 bytes a frame each.
  const std::string text = ZeroChannelBvh(30, 1'600'000, 3);
  absl::StatusOr<ImportCost> cost = EstimateBvhCost(text, "amp.bvh");
  ASSERT_TRUE(cost.ok()) << cost.status();
  EXPECT_EQ(cost->joints, 31);
  EXPECT_EQ(cost->channels, 6);
  EXPECT_EQ(cost->frames, 1'600'000);
  EXPECT_NEAR(cost->fps, 120.0, 0.01);
  EXPECT_EQ(cost->motion_bytes(), int64_t{1'600'000} * 31 * 56);
}

TEST(ImportCostTest, BvhEstimateMatchesWhatTheReaderBuilds) {
  const std::string text = ZeroChannelBvh(4, 50, 50);
  absl::StatusOr<ImportCost> cost = EstimateBvhCost(text, "a.bvh");
  absl::StatusOr<Motion> motion = ParseBvh(text, "a.bvh");
  ASSERT_TRUE(cost.ok() && motion.ok());
  EXPECT_EQ(cost->frames, motion->num_frames);
  EXPECT_EQ(cost->joints, motion->skeleton.num_joints());
  EXPECT_EQ(cost->motion_bytes(), static_cast<int64_t>(motion->rotations.size() * sizeof(Eigen::Quaterniond) +
                                                       motion->translations.size() * sizeof(Eigen::Vector3d)));
}

TEST(ImportCostTest, BvhHeaderErrorsAreTheReadersOwn) {
  absl::StatusOr<ImportCost> cost = EstimateBvhCost("HIERARCHY\nROOT\n", "bad.bvh");
  ASSERT_FALSE(cost.ok());
  EXPECT_EQ(cost.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(cost.status().message(), HasSubstr("bad.bvh:2: expected a joint name"));
  ImportLimits limits;
  limits.max_frames = 1000;
  EXPECT_THAT(EstimateBvhCost(ZeroChannelBvh(1, 5000, 0), "a.bvh", limits).status().message(),
              HasSubstr("expected at most 1000 frames"));
}

TEST(ImportCostTest, BvhEstimateDoesNotReadTheFrames) {
  // Frame lines that are not numbers: only the reader finds them.
  std::string text = ZeroChannelBvh(2, 2, 0) + "x y z\nnot numbers\n";
  EXPECT_TRUE(EstimateBvhCost(text, "a.bvh").ok());
  EXPECT_FALSE(ParseBvh(text, "a.bvh").ok());
}

constexpr absl::string_view kAsf = R"(:version 1.10
:name t
:units
  angle deg
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    id 1
    name a
    direction 0 1 0
    length 1
    axis 0 0 0 XYZ
    dof rx
  end
  begin
    id 2
    name b
    direction 0 1 0
    length 1
    axis 0 0 0 XYZ
  end
:hierarchy
  begin
    root a
    a b
  end
)";

TEST(ImportCostTest, AmcCountsFramesAndBones) {
  std::string amc = ":FULLY-SPECIFIED\n:DEGREES\n";
  for (int f = 1; f <= 40; ++f) absl::StrAppend(&amc, f, "\nroot 0 0 0 0 0 0\na 5\n");
  absl::StatusOr<ImportCost> cost = EstimateAsfAmcCost(kAsf, "t.asf", amc, "t_01.amc", 120);
  ASSERT_TRUE(cost.ok()) << cost.status();
  absl::StatusOr<Motion> motion = ParseAsfAmc(kAsf, "t.asf", amc, "t_01.amc", 120);
  ASSERT_TRUE(motion.ok()) << motion.status();
  EXPECT_EQ(cost->frames, motion->num_frames);
  EXPECT_EQ(cost->joints, motion->skeleton.num_joints());
  EXPECT_EQ(cost->fps, 120);
  ImportLimits limits;
  limits.max_frames = 10;
  EXPECT_THAT(EstimateAsfAmcCost(kAsf, "t.asf", amc, "t_01.amc", 120, limits).status().message(),
              HasSubstr("t_01.amc: expected at most 10 frames"));
}

TEST(ImportCostTest, ReadersStopWhenTheTokenSays) {
  const std::string text = ZeroChannelBvh(2, 5000, 5000);
  const StopToken stopped(StopToken::Clock::now());  // its deadline has passed
  ImportLimits limits;
  limits.stop = &stopped;
  absl::StatusOr<Motion> motion = ParseBvh(text, "a.bvh", limits);
  ASSERT_FALSE(motion.ok());
  EXPECT_EQ(motion.status().code(), absl::StatusCode::kDeadlineExceeded);
  std::string amc = ":FULLY-SPECIFIED\n";
  for (int f = 1; f <= 2000; ++f) absl::StrAppend(&amc, f, "\nroot 0 0 0 0 0 0\na 5\n");
  const StopToken cancelled(StopToken::Clock::time_point::max(), [] { return true; });
  limits.stop = &cancelled;
  absl::StatusOr<Motion> m2 = ParseAsfAmc(kAsf, "t.asf", amc, "t_01.amc", 120, limits);
  ASSERT_FALSE(m2.ok());
  EXPECT_EQ(m2.status().code(), absl::StatusCode::kCancelled);
}

TEST(ImportCostTest, GlbUploadIsMeasuredByReadingIt) {
  std::vector<Joint> joints(2);
  joints[0].name = "Hips";
  joints[1].name = "Spine";
  joints[1].parent = 0;
  joints[1].offset = {0, 5, 0};
  Motion m = MakeRestMotion(*Skeleton::Create(joints), 40, 60);
  m.id = "two";
  for (int f = 0; f < m.num_frames; ++f) m.translations[f * 2] = Eigen::Vector3d(f, 0, 0);
  testing::TempDir dir;
  ASSERT_TRUE(WriteAssimpFile(m, dir.File("two.glb"), AssimpExportFormat::kGlb).ok());
  const std::string bytes = testing::ReadFileForTest(dir.File("two.glb"));
  absl::StatusOr<ImportCost> cost = EstimateAssimpCost(bytes, "two.glb");
  ASSERT_TRUE(cost.ok()) << cost.status();
  EXPECT_EQ(cost->joints, 2);
  EXPECT_EQ(cost->frames, 40);
  EXPECT_NEAR(cost->fps, 60, 1e-3);
  EXPECT_EQ(cost->text_bytes, static_cast<int64_t>(bytes.size()));
  absl::StatusOr<ImportCost> bad = EstimateAssimpCost("glTF", "x.glb");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(), HasSubstr("x.glb: expected a binary glTF"));
}

}  // namespace
}  // namespace motionsearch
