#include "tests/support/test_support.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>


namespace motionsearch::testing {

std::optional<std::string> CmuDataDir() {
  std::string dir;
  if (const char* env = std::getenv("MS_CMU_DATA"); env != nullptr && *env != '\0') {
    dir = env;
  } else {
    dir = std::string(MS_SOURCE_DIR) + "/../shared/data/cmu";
  }
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return std::nullopt;
  return std::filesystem::weakly_canonical(dir, ec).string();
}

TempDir::TempDir() {
  absl::StatusOr<std::unique_ptr<ScratchDir>> dir = ScratchDir::Create("motionsearch-test-");
  if (!dir.ok()) std::abort();
  dir_ = *std::move(dir);
  path_ = dir_->path();
}

TempDir::~TempDir() = default;

void WriteFileOrDie(const std::string& path, const std::string& content) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream out(path, std::ios::binary);
  out << content;
  ASSERT_TRUE(out.good()) << "cannot write " << path;
}

std::string ReadFileForTest(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

std::vector<std::string> FolderEntries(const std::string& folder) {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) {
    names.push_back(entry.path().filename().string());
  }
  return names;
}

}  // namespace motionsearch::testing
