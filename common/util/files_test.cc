#include "common/util/files.h"

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

// ---------------------------------------------------------------- ReadFileToString

TEST(ReadFileToStringTest, ReadsBytesExactly) {
  testing::TempDir dir;
  const std::string content("a\r\nb\0c", 6);
  testing::WriteFileOrDie(dir.File("f"), content);
  absl::StatusOr<std::string> text = ReadFileToString(dir.File("f"), 6);
  ASSERT_TRUE(text.ok()) << text.status();
  EXPECT_EQ(*text, content);
}

TEST(ReadFileToStringTest, ReadsAnEmptyFileWithALimitOfZero) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("f"), "");
  absl::StatusOr<std::string> text = ReadFileToString(dir.File("f"), 0);
  ASSERT_TRUE(text.ok()) << text.status();
  EXPECT_EQ(*text, "");
}

TEST(ReadFileToStringTest, RefusesFileAboveLimit) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("f"), std::string(101, 'x'));
  absl::StatusOr<std::string> text = ReadFileToString(dir.File("f"), 100);
  ASSERT_FALSE(text.ok());
  EXPECT_EQ(text.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(text.status().message(), HasSubstr(dir.File("f") + ": file is 101 bytes, more than the limit of 100"));
  EXPECT_EQ(text.status().message(), dir.File("f") + ": file is 101 bytes, more than the limit of 100 bytes");
}

TEST(ReadFileToStringTest, SizeErrorNamesTheLimitWhenGiven) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("f"), std::string(101, 'x'));
  absl::StatusOr<std::string> text = ReadFileToString(dir.File("f"), 100, "Limits::max_bytes");
  ASSERT_FALSE(text.ok());
  EXPECT_EQ(text.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(text.status().message(),
            dir.File("f") + ": file is 101 bytes, more than the limit of 100 bytes (Limits::max_bytes)");
}

TEST(ReadFileToStringTest, FileAtTheLimitIsRead) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("f"), std::string(100, 'x'));
  absl::StatusOr<std::string> text = ReadFileToString(dir.File("f"), 100);
  ASSERT_TRUE(text.ok()) << text.status();
  EXPECT_EQ(text->size(), 100u);
}

TEST(ReadFileToStringTest, OversizedFileBytesRecognizesOnlyTheSizeRefusal) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("f"), std::string(101, 'x'));
  EXPECT_EQ(OversizedFileBytes(ReadFileToString(dir.File("f"), 100).status()), std::optional<int64_t>(101));
  EXPECT_EQ(OversizedFileBytes(ReadFileToString(dir.File("f"), 100, "named").status()), std::optional<int64_t>(101));
  EXPECT_EQ(OversizedFileBytes(ReadFileToString(dir.File("f"), 101).status()), std::nullopt);
  EXPECT_EQ(OversizedFileBytes(ReadFileToString(dir.File("missing"), 100).status()), std::nullopt);
  EXPECT_EQ(OversizedFileBytes(ReadFileToString(dir.path(), 100).status()), std::nullopt);
  EXPECT_EQ(OversizedFileBytes(absl::InvalidArgumentError("f: file is 101 bytes")), std::nullopt);
}

TEST(ReadFileToStringTest, MissingFileIsNotFound) {
  testing::TempDir dir;
  absl::StatusOr<std::string> text = ReadFileToString(dir.File("missing.bvh"), 100);
  ASSERT_FALSE(text.ok());
  EXPECT_EQ(text.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(text.status().message(), HasSubstr(dir.File("missing.bvh") + ": cannot open"));
  EXPECT_EQ(text.status().message(), dir.File("missing.bvh") + ": cannot open: No such file or directory");
}

TEST(ReadFileToStringTest, FolderIsRefused) {
  testing::TempDir dir;
  absl::StatusOr<std::string> text = ReadFileToString(dir.path(), 100);
  ASSERT_FALSE(text.ok());
  EXPECT_THAT(text.status().message(), HasSubstr(dir.path() + ": not a regular file"));
  EXPECT_EQ(text.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(text.status().message(), dir.path() + ": not a regular file");
}

TEST(ReadFileToStringTest, UnreadableFileIsPermissionDenied) {
  if (geteuid() == 0) GTEST_SKIP() << "root can read any file";
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("secret"), "x");
  ASSERT_EQ(chmod(dir.File("secret").c_str(), 0), 0);
  absl::StatusOr<std::string> text = ReadFileToString(dir.File("secret"), 100);
  EXPECT_EQ(text.status().code(), absl::StatusCode::kPermissionDenied);
}

// ---------------------------------------------------------------- WriteFileAtomically

TEST(WriteFileAtomicallyTest, CreatesANewFile) {
  testing::TempDir dir;
  const std::string path = dir.File("out.bin");
  const std::string bytes("a\0b\xff", 4);
  ASSERT_TRUE(WriteFileAtomically(path, bytes).ok());
  EXPECT_EQ(testing::ReadFileForTest(path), bytes);
  EXPECT_EQ(testing::FolderEntries(dir.path()), std::vector<std::string>{"out.bin"});
}

TEST(WriteFileAtomicallyTest, ReplacesAndLeavesNoTemporaryFiles) {
  testing::TempDir dir;
  const std::string path = dir.File("out.bin");
  testing::WriteFileOrDie(path, "old content, longer than the new one");
  ASSERT_TRUE(WriteFileAtomically(path, "new").ok());
  EXPECT_EQ(testing::ReadFileForTest(path), "new");
  ASSERT_TRUE(WriteFileAtomically(path, "newer").ok());
  EXPECT_EQ(testing::ReadFileForTest(path), "newer");
  EXPECT_EQ(testing::FolderEntries(dir.path()), std::vector<std::string>{"out.bin"});
}

TEST(WriteFileAtomicallyTest, IntoAMissingFolderFails) {
  testing::TempDir dir;
  const std::string path = dir.File("missing/out.bin");
  const absl::Status status = WriteFileAtomically(path, "data");
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(status.message()), StartsWith(path + ": cannot create the temporary file"));
  EXPECT_THAT(std::string(status.message()), HasSubstr("No such file or directory"));
  EXPECT_TRUE(testing::FolderEntries(dir.path()).empty());
}

TEST(WriteFileAtomicallyTest, FailedRenameRemovesTheTemporaryFile) {
  testing::TempDir dir;
  // A non-empty folder under the final name: the rename cannot replace it.
  const std::string path = dir.File("taken");
  testing::WriteFileOrDie(path + "/inside", "x");
  const absl::Status status = WriteFileAtomically(path, "data");
  EXPECT_FALSE(status.ok());
  EXPECT_THAT(std::string(status.message()), StartsWith(path + ": cannot rename the temporary file"));
  EXPECT_EQ(testing::FolderEntries(dir.path()), std::vector<std::string>{"taken"});
  EXPECT_EQ(testing::ReadFileForTest(path + "/inside"), "x");
}

}  // namespace
}  // namespace motionsearch
