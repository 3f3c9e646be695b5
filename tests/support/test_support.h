// Helpers shared by the tests: where the real CMU data is, and temporary folders.
#ifndef MOTIONSEARCH_TESTS_SUPPORT_TEST_SUPPORT_H_
#define MOTIONSEARCH_TESTS_SUPPORT_TEST_SUPPORT_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/util/scratch_dir.h"
#include "gtest/gtest.h"

namespace motionsearch::testing {

// $MS_CMU_DATA if set, else ../shared/data/cmu beside the source tree;
// nullopt when that folder does not exist.
std::optional<std::string> CmuDataDir();

// A fresh folder under $TMPDIR (or /tmp), removed with everything in it on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::unique_ptr<ScratchDir> dir_;
  std::string path_;
};

// Writes `content` to `path`, creating parent folders; fails the test on error.
void WriteFileOrDie(const std::string& path, const std::string& content);

// The whole file's bytes ("" if it cannot be read).
std::string ReadFileForTest(const std::string& path);

// The names of the entries of `folder` (not recursive, unsorted).
std::vector<std::string> FolderEntries(const std::string& folder);

}  // namespace motionsearch::testing

// Skips the current test, saying why, when the CMU data is absent.
#define MS_CMU_DATA_OR_SKIP(var)                                                          \
  const std::optional<std::string> var##_opt = ::motionsearch::testing::CmuDataDir();      \
  if (!var##_opt) GTEST_SKIP() << "CMU data not found: set MS_CMU_DATA or place it at "   \
                                  "../shared/data/cmu beside the project; skipping";       \
  const std::string& var = *var##_opt

#endif  // MOTIONSEARCH_TESTS_SUPPORT_TEST_SUPPORT_H_
