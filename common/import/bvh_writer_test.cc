#include "common/import/bvh_writer.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>

#include "common/import/bvh_reader.h"
#include "common/motion/rotation.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

constexpr Channel kX = Channel::kXrotation, kY = Channel::kYrotation, kZ = Channel::kZrotation;
constexpr Channel kPx = Channel::kXposition, kPy = Channel::kYposition, kPz = Channel::kZposition;

Joint MakeJoint(std::string name, int parent, Eigen::Vector3d offset, std::vector<Channel> channels,
                std::optional<Eigen::Vector3d> end_site = std::nullopt) {
  Joint j;
  j.name = std::move(name);
  j.parent = parent;
  j.offset = offset;
  j.channels = std::move(channels);
  j.end_site = end_site;
  return j;
}

// A small rig with every feature the writer must keep: a 6-channel root, a
// second joint with position channels, unusual rotation orders, two
// branches, and End Sites.
Skeleton TestSkeleton() {
  std::vector<Joint> joints = {
      MakeJoint("Hips", -1, {0, 0, 0}, {kPx, kPy, kPz, kZ, kY, kX}),
      MakeJoint("Spine", 0, {0.5, 2.25, -0.125}, {kX, kY, kZ}),
      MakeJoint("Head", 1, {0, 3, 0.25}, {kY, kX, kZ}, Eigen::Vector3d(0, 1.5, 0)),
      MakeJoint("Slider", 0, {-1, -2, 0}, {kZ, kPx, kX, kPy, kY, kPz}),
      MakeJoint("Foot", 3, {0, -7.5, 1}, {kZ, kY, kX}, Eigen::Vector3d(0, -0.5, 2)),
  };
  return *Skeleton::Create(std::move(joints));
}

Eigen::Quaterniond RandomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;  // only the test's own data; exact values do not matter
  Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
  return q.normalized();
}

// Random rotations everywhere, and for joints with position channels random
// displacements from the offset.
Motion RandomMotion(Skeleton skeleton, int frames, double fps, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> shift(-20, 20);
  Motion m = MakeRestMotion(std::move(skeleton), frames, fps);
  const int nj = m.skeleton.num_joints();
  for (int f = 0; f < frames; ++f) {
    for (int j = 0; j < nj; ++j) {
      const size_t i = static_cast<size_t>(f) * nj + j;
      m.rotations[i] = RandomRotation(rng);
      for (Channel c : m.skeleton.joint(j).channels) {
        if (!IsRotation(c)) m.translations[i][ChannelAxis(c)] += shift(rng);
      }
    }
  }
  return m;
}

Motion ParseOrDie(const std::string& text) {
  absl::StatusOr<Motion> m = ParseBvh(text, "roundtrip.bvh");
  EXPECT_TRUE(m.ok()) << m.status();
  return m.ok() ? *std::move(m) : Motion();
}

// The rotation error a value rounded to `decimals` digits can cause: half a
// unit in the last place per angle, three angles.
double RotationTolerance(int decimals) { return 3 * 0.5 * std::pow(10.0, -decimals) * std::numbers::pi / 180 + 1e-12; }

TEST(BvhWriterTest, RoundTripKeepsSkeletonAndChannels) {
  const Motion original = RandomMotion(TestSkeleton(), 3, 120, 1);
  const Motion back = ParseOrDie(WriteBvh(original));
  ASSERT_EQ(back.skeleton.num_joints(), original.skeleton.num_joints());
  for (int j = 0; j < original.skeleton.num_joints(); ++j) {
    const Joint& a = original.skeleton.joint(j);
    const Joint& b = back.skeleton.joint(j);
    EXPECT_EQ(b.name, a.name);
    EXPECT_EQ(b.parent, a.parent) << a.name;
    EXPECT_EQ(b.channels, a.channels) << a.name;
    EXPECT_LT((b.offset - a.offset).norm(), 1e-12) << a.name;
    ASSERT_EQ(b.end_site.has_value(), a.end_site.has_value()) << a.name;
    if (a.end_site) {
      EXPECT_LT((*b.end_site - *a.end_site).norm(), 1e-12) << a.name;
    }
  }
}

TEST(BvhWriterTest, RoundTripKeepsRotationsAndTranslationsToThePrintedPrecision) {
  for (int decimals : {3, 5, 8}) {
    const Motion original = RandomMotion(TestSkeleton(), 50, 120, 2);
    const Motion back = ParseOrDie(WriteBvh(original, decimals));
    ASSERT_EQ(back.num_frames, original.num_frames);
    ASSERT_EQ(back.rotations.size(), original.rotations.size());
    for (size_t i = 0; i < original.rotations.size(); ++i) {
      EXPECT_LE(AngleBetween(back.rotations[i], original.rotations[i]), RotationTolerance(decimals))
          << "decimals " << decimals << " value " << i;
      EXPECT_LE((back.translations[i] - original.translations[i]).cwiseAbs().maxCoeff(),
                0.5 * std::pow(10.0, -decimals) + 1e-12)
          << "decimals " << decimals << " value " << i;
    }
  }
}

TEST(BvhWriterTest, CommonFrameRatesRoundTripExactly) {
  for (double fps : {120.0, 60.0, 30.0, 24.0, 25.0, 100.0}) {
    const Motion back = ParseOrDie(WriteBvh(RandomMotion(TestSkeleton(), 2, fps, 3)));
    EXPECT_EQ(back.fps, fps);
    EXPECT_EQ(back.num_frames, 2);
  }
}

TEST(BvhWriterTest, JointWithoutChannelsGetsZyxRotations) {
  std::vector<Joint> joints = {MakeJoint("Root", -1, {0, 0, 0}, {}),
                               MakeJoint("Tip", 0, {0, 1, 0}, {}, Eigen::Vector3d(0, 1, 0))};
  Motion m = MakeRestMotion(*Skeleton::Create(std::move(joints)), 1, 30);
  m.rotations[1] = EulerToQuaternion({2, 1, 0}, Eigen::Vector3d(10, 20, 30));
  const std::string text = WriteBvh(m);
  EXPECT_THAT(text, HasSubstr("CHANNELS 3 Zrotation Yrotation Xrotation"));
  const Motion back = ParseOrDie(text);
  ASSERT_EQ(back.skeleton.num_joints(), 2);
  EXPECT_EQ(back.skeleton.joint(1).channels, (std::vector<Channel>{kZ, kY, kX}));
  EXPECT_LE(AngleBetween(back.rotation(0, 1), m.rotation(0, 1)), RotationTolerance(5));
}

// A rotation about the listed axes survives even when a joint lists fewer
// than three rotation channels.
TEST(BvhWriterTest, PartialRotationChannelsKeepRotationsAboutTheirAxes) {
  std::vector<Joint> joints = {MakeJoint("Root", -1, {0, 0, 0}, {kPy, kX, kZ}),
                               MakeJoint("Hinge", 0, {1, 0, 0}, {kY})};
  Motion m = MakeRestMotion(*Skeleton::Create(std::move(joints)), 1, 60);
  m.rotations[0] = EulerToQuaternion({0, 2, 1}, Eigen::Vector3d(-35, 70, 0));
  m.rotations[1] = AxisRotation(1, 1.25);
  const Motion back = ParseOrDie(WriteBvh(m));
  EXPECT_LE(AngleBetween(back.rotation(0, 0), m.rotation(0, 0)), RotationTolerance(5));
  EXPECT_LE(AngleBetween(back.rotation(0, 1), m.rotation(0, 1)), RotationTolerance(5));
}

// BVH nests children inside their parent, so a skeleton listed breadth-first
// comes back depth-first, each joint keeping its own values.
TEST(BvhWriterTest, NonDepthFirstJointOrderIsWrittenDepthFirst) {
  std::vector<Joint> joints = {MakeJoint("Root", -1, {0, 0, 0}, {kZ, kY, kX}),
                               MakeJoint("A", 0, {1, 0, 0}, {kZ, kY, kX}),
                               MakeJoint("B", 0, {-1, 0, 0}, {kZ, kY, kX}),
                               MakeJoint("A1", 1, {2, 0, 0}, {kZ, kY, kX}, Eigen::Vector3d(1, 0, 0))};
  Motion m = MakeRestMotion(*Skeleton::Create(std::move(joints)), 1, 30);
  for (int j = 0; j < 4; ++j) m.rotations[j] = AxisRotation(2, 0.1 * (j + 1));
  const Motion back = ParseOrDie(WriteBvh(m));
  ASSERT_EQ(back.skeleton.num_joints(), 4);
  EXPECT_EQ(back.skeleton.joint(2).name, "A1");
  EXPECT_EQ(back.skeleton.joint(3).name, "B");
  for (int j = 0; j < 4; ++j) {
    const int original = m.skeleton.FindJoint(back.skeleton.joint(j).name);
    EXPECT_LE(AngleBetween(back.rotation(0, j), m.rotation(0, original)), RotationTolerance(5));
  }
}

TEST(BvhWriterTest, TextUsesFixedDecimalsAndNoNegativeZero) {
  std::vector<Joint> joints = {MakeJoint("Root", -1, {0, -0.0000001, 1.5}, {kPx, kPy, kPz, kZ, kY, kX})};
  Motion m = MakeRestMotion(*Skeleton::Create(std::move(joints)), 1, 120);
  m.translations[0] = Eigen::Vector3d(-0.0000001, 2, 1.5);
  const std::string text = WriteBvh(m, 3);
  EXPECT_THAT(text, HasSubstr("\tOFFSET 0.000 0.000 1.500\n"));
  EXPECT_THAT(text, HasSubstr("Frames: 1\nFrame Time: 0.008333333333333333\n"));
  EXPECT_THAT(text, HasSubstr("\n0.000 2.000 0.000 0.000 0.000 0.000\n"));
  EXPECT_THAT(text, Not(HasSubstr("-0.000")));
}

TEST(BvhWriterFileTest, WritesAndReplacesAtomicallyLeavingNoTemporaryFiles) {
  testing::TempDir dir;
  const std::string path = dir.File("take.bvh");
  testing::WriteFileOrDie(path, "old content");
  const Motion m = RandomMotion(TestSkeleton(), 4, 60, 4);
  ASSERT_TRUE(WriteBvhFile(m, path).ok());
  EXPECT_EQ(testing::ReadFileForTest(path), WriteBvh(m));
  int files = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 1);
  absl::StatusOr<Motion> back = ReadBvhFile(path);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->num_frames, 4);
}

TEST(BvhWriterFileTest, MissingFolderIsAClearError) {
  testing::TempDir dir;
  const std::string path = dir.File("no/such/folder/take.bvh");
  const absl::Status s = WriteBvhFile(RandomMotion(TestSkeleton(), 1, 60, 5), path);
  EXPECT_EQ(s.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(s.message(), HasSubstr(path));
  EXPECT_THAT(s.message(), HasSubstr("No such file or directory"));
}

TEST(BvhWriterFileTest, FailedRenameLeavesNoTemporaryFile) {
  testing::TempDir dir;
  const std::string path = dir.File("taken");
  std::filesystem::create_directories(path + "/child");  // a non-empty folder cannot be replaced by a file
  const absl::Status s = WriteBvhFile(RandomMotion(TestSkeleton(), 1, 60, 6), path);
  EXPECT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr(path + ": cannot rename the temporary file"));
  int files = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 1);
}

}  // namespace
}  // namespace motionsearch
