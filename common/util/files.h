// Whole-file reading with a size limit, and atomic whole-file writing: the one
// implementation every stage uses. Thread-safe: no shared state.
//
// Errors start with the path. Failed system calls keep errno's meaning in the
// code (absl::ErrnoToStatusCode: ENOENT is NotFound, EACCES PermissionDenied,
// ...) and its text in the message, e.g. "a.bvh: cannot open: No such file or
// directory".
#ifndef MOTIONSEARCH_COMMON_UTIL_FILES_H_
#define MOTIONSEARCH_COMMON_UTIL_FILES_H_

#include <cstdint>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace motionsearch {

// Reads the whole of `path`, which must be a regular file (else
// FailedPrecondition, "<path>: not a regular file") of at most `max_bytes`
// bytes. The size is checked before anything is read or allocated; a larger
// file is InvalidArgument, "<path>: file is N bytes, more than the limit of M
// bytes", followed by " (<limit_name>)" when `limit_name` is not empty, so
// that the reader can tell which setting to raise. A file that shrinks while
// being read gives what was there; one that grows gives its first N bytes.
absl::StatusOr<std::string> ReadFileToString(const std::string& path, int64_t max_bytes,
                                             absl::string_view limit_name = "");

// The file's size when `status` is ReadFileToString's refusal of a file over
// its limit, nullopt for any other status: for callers that word that error
// their own way or give it another code.
std::optional<int64_t> OversizedFileBytes(const absl::Status& status);

// Writes `bytes` to "<path>.tmp.<pid>.<random>" (created exclusively, beside
// `path` so that the rename stays within one file system), fsyncs and closes
// it, renames it over `path` and fsyncs the folder, so that a crash never
// leaves a half-written file under the final name. On failure the temporary
// file is removed and `path` is untouched (unless only the final folder fsync
// failed: then the new file is in place but may not survive a crash, and the
// error says so).
absl::Status WriteFileAtomically(const std::string& path, absl::string_view bytes);

// Creates folder `path` if it is missing (its parent must exist) and makes
// its entry durable: the folder and its parent are fsynced.
absl::Status CreateFolderDurably(const std::string& path);

// An exclusive advisory lock (flock) on a file, held until destruction. The
// kernel drops it when the process dies, so a crash never leaves it held.
class ExclusiveFileLock {
 public:
  // Creates `path` if needed and locks it without waiting; writes the pid
  // into it. FailedPrecondition, naming the holder's pid, when another open
  // file holds the lock.
  static absl::StatusOr<ExclusiveFileLock> Acquire(const std::string& path);
  ExclusiveFileLock(ExclusiveFileLock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }
  ExclusiveFileLock& operator=(ExclusiveFileLock&& other) noexcept;
  ExclusiveFileLock(const ExclusiveFileLock&) = delete;
  ~ExclusiveFileLock();

 private:
  explicit ExclusiveFileLock(int fd) : fd_(fd) {}
  int fd_ = -1;
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_UTIL_FILES_H_
