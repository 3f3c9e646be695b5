#include "common/import/import.h"

#include <unistd.h>

#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

constexpr char kTinyBvh[] =
    "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n"
    "End Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: 2\nFrame Time: 0.01\n1 2 3\n4 5 6\n";

// root/
//   a.bvh  B.BVH  notes.txt
//   sub/c.amc  sub/deeper/d.Amc  sub/deeper/e.bvh.txt
void MakeTree(const testing::TempDir& dir) {
  for (const char* name : {"a.bvh", "B.BVH", "notes.txt", "sub/c.amc", "sub/deeper/d.Amc", "sub/deeper/e.bvh.txt"}) {
    testing::WriteFileOrDie(dir.File(name), "x");
  }
}

TEST(FindMotionFilesTest, FolderIsSearchedRecursivelyCaseInsensitiveSorted) {
  testing::TempDir dir;
  MakeTree(dir);
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({dir.path()});
  ASSERT_TRUE(files.ok()) << files.status();
  EXPECT_THAT(*files,
              ElementsAre(dir.File("B.BVH"), dir.File("a.bvh"), dir.File("sub/c.amc"), dir.File("sub/deeper/d.Amc")));
}

TEST(FindMotionFilesTest, FilesAndFoldersAreMergedWithoutDuplicates) {
  testing::TempDir dir;
  MakeTree(dir);
  absl::StatusOr<std::vector<std::string>> files =
      FindMotionFiles({dir.File("sub"), dir.File("a.bvh"), dir.path() + "/./sub/c.amc", dir.File("a.bvh")});
  ASSERT_TRUE(files.ok()) << files.status();
  EXPECT_THAT(*files, ElementsAre(dir.File("a.bvh"), dir.File("sub/c.amc"), dir.File("sub/deeper/d.Amc")));
}

TEST(FindMotionFilesTest, DanglingLinkInFolderIsSkipped) {
  testing::TempDir dir;
  MakeTree(dir);
  ASSERT_EQ(symlink(dir.File("gone.bvh").c_str(), dir.File("sub/link.bvh").c_str()), 0);
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({dir.File("sub")});
  ASSERT_TRUE(files.ok()) << files.status();
  EXPECT_THAT(*files, ElementsAre(dir.File("sub/c.amc"), dir.File("sub/deeper/d.Amc")));
}

TEST(FindMotionFilesTest, EmptyFolderGivesNoFiles) {
  testing::TempDir dir;
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({dir.path()});
  ASSERT_TRUE(files.ok()) << files.status();
  EXPECT_THAT(*files, IsEmpty());
}

TEST(FindMotionFilesTest, MissingPathIsAnError) {
  testing::TempDir dir;
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({dir.path(), dir.File("nope.bvh")});
  ASSERT_FALSE(files.ok());
  EXPECT_EQ(files.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(files.status().message(), HasSubstr(dir.File("nope.bvh") + ": no such file or folder"));
}

TEST(FindMotionFilesTest, NamedFileOfAnotherTypeIsAnError) {
  testing::TempDir dir;
  MakeTree(dir);
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({dir.File("notes.txt")});
  ASSERT_FALSE(files.ok());
  EXPECT_EQ(files.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(files.status().message(), HasSubstr(dir.File("notes.txt") + ": expected a .bvh, .amc, .fbx, .glb or .gltf file"));
}

TEST(FindAsfForAmcTest, PrefersTheSubjectsAsf) {
  testing::TempDir dir;
  for (const char* name : {"16.asf", "35.asf", "16_15.amc"}) testing::WriteFileOrDie(dir.File(name), "x");
  absl::StatusOr<std::string> asf = FindAsfForAmc(dir.File("16_15.amc"));
  ASSERT_TRUE(asf.ok()) << asf.status();
  EXPECT_EQ(*asf, dir.File("16.asf"));
}

TEST(FindAsfForAmcTest, FallsBackToTheOnlyAsf) {
  testing::TempDir dir;
  for (const char* name : {"skeleton.ASF", "walk.amc"}) testing::WriteFileOrDie(dir.File(name), "x");
  absl::StatusOr<std::string> asf = FindAsfForAmc(dir.File("walk.amc"));
  ASSERT_TRUE(asf.ok()) << asf.status();
  EXPECT_EQ(*asf, dir.File("skeleton.ASF"));
}

TEST(FindAsfForAmcTest, DanglingLinkDoesNotHideTheOnlyAsf) {
  testing::TempDir dir;
  for (const char* name : {"skeleton.asf", "walk.amc"}) testing::WriteFileOrDie(dir.File(name), "x");
  ASSERT_EQ(symlink(dir.File("gone").c_str(), dir.File("a_link").c_str()), 0);
  absl::StatusOr<std::string> asf = FindAsfForAmc(dir.File("walk.amc"));
  ASSERT_TRUE(asf.ok()) << asf.status();
  EXPECT_EQ(*asf, dir.File("skeleton.asf"));
}

TEST(FindAsfForAmcTest, AmbiguousOrMissingAsfIsAnError) {
  testing::TempDir dir;
  for (const char* name : {"1.asf", "2.asf", "16_15.amc"}) testing::WriteFileOrDie(dir.File(name), "x");
  absl::StatusOr<std::string> asf = FindAsfForAmc(dir.File("16_15.amc"));
  ASSERT_FALSE(asf.ok());
  EXPECT_EQ(asf.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(asf.status().message(),
              HasSubstr("expected " + dir.File("16.asf") + " or exactly one .asf file in its folder, found 2"));
}

TEST(LoadMotionTest, BvhByExtensionInAnyCase) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("Walk.BVH"), kTinyBvh);
  absl::StatusOr<Motion> m = LoadMotion(dir.File("Walk.BVH"));
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->format, "bvh");
  EXPECT_EQ(m->id, "Walk");
  EXPECT_EQ(m->num_frames, 2);
}

TEST(LoadMotionTest, AmcGoesToTheAsfAmcReader) {
  // Without an ASF beside it, the AMC path fails while looking for one.
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("07_03.amc"), "1\n");
  absl::StatusOr<Motion> m = LoadMotion(dir.File("07_03.amc"));
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.status().message(), HasSubstr(dir.File("07.asf")));
}

TEST(LoadMotionTest, AmcWithAsfLoadsFromRealSample) {
  MS_CMU_DATA_OR_SKIP(data);
  absl::StatusOr<Motion> m = LoadMotion(data + "/asfamc_samples/16_15.amc");
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->format, "asf/amc");
  EXPECT_GT(m->num_frames, 0);
}

TEST(LoadMotionTest, OtherExtensionIsAnError) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("walk.obj"), "x");
  absl::StatusOr<Motion> m = LoadMotion(dir.File("walk.obj"));
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(m.status().message(), HasSubstr(dir.File("walk.obj") + ": expected a .bvh, .amc, .fbx, .glb or .gltf file"));
}

TEST(LoadMotionTest, SizeLimitApplies) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("walk.bvh"), kTinyBvh);
  ImportLimits limits;
  limits.max_file_bytes = 10;
  absl::StatusOr<Motion> m = LoadMotion(dir.File("walk.bvh"), limits);
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.status().message(), HasSubstr("more than the limit of 10 bytes"));
}

}  // namespace
}  // namespace motionsearch
