// A fresh folder for one run's temporary files. Thread-safe to create.
#ifndef MOTIONSEARCH_COMMON_UTIL_SCRATCH_DIR_H_
#define MOTIONSEARCH_COMMON_UTIL_SCRATCH_DIR_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace motionsearch {

// "<$TMPDIR, else /tmp>/<prefix>XXXXXX" (mkdtemp), removed with everything in
// it when the ScratchDir is destroyed.
class ScratchDir {
 public:
  // InternalError naming the folder when it cannot be made.
  static absl::StatusOr<std::unique_ptr<ScratchDir>> Create(absl::string_view prefix);
  ~ScratchDir();
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;

  const std::string& path() const { return path_; }

 private:
  explicit ScratchDir(std::string path) : path_(std::move(path)) {}
  std::string path_;
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_UTIL_SCRATCH_DIR_H_
