#include "common/util/files.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <random>
#include <system_error>
#include <utility>

#include "absl/strings/cord.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace motionsearch {
namespace {

// Marks ReadFileToString's size refusal; the payload is the file's size in decimal.
constexpr absl::string_view kOversizedFileUrl = "type.googleapis.com/motionsearch.OversizedFile";

absl::Status ErrnoError(int error, absl::string_view path, absl::string_view doing) {
  return absl::Status(absl::ErrnoToStatusCode(error),
                      absl::StrCat(path, ": ", doing, ": ", std::generic_category().message(error)));
}

// Closes the descriptor on every return path that did not close it already.
class FileDescriptor {
 public:
  explicit FileDescriptor(int fd) : fd_(fd) {}
  ~FileDescriptor() {
    if (fd_ >= 0) ::close(fd_);
  }
  FileDescriptor(const FileDescriptor&) = delete;
  FileDescriptor& operator=(const FileDescriptor&) = delete;
  int get() const { return fd_; }
  // close(2)'s result: on some file systems a failed write only shows here.
  int Close() { return ::close(std::exchange(fd_, -1)); }
  int Release() { return std::exchange(fd_, -1); }

 private:
  int fd_;
};

// Beside `path`, so that the rename stays within one file system; the pid
// and 64 random bits keep concurrent writers, even of one path, apart.
std::string TemporaryPathFor(const std::string& path) {
  std::random_device random;
  const uint64_t suffix = (uint64_t{random()} << 32) ^ random();
  return absl::StrCat(path, ".tmp.", ::getpid(), ".", absl::Hex(suffix, absl::kZeroPad16));
}

// Writes all of `bytes`, retrying short writes and interrupts; errno on failure.
bool WriteAll(int fd, absl::string_view bytes) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return false;
    if (n == 0) {  // no progress and no errno: do not spin
      errno = EIO;
      return false;
    }
    done += static_cast<size_t>(n);
  }
  return true;
}

// Writes, syncs and closes the temporary file; the caller removes it on failure.
absl::Status WriteSyncClose(const std::string& path, absl::string_view bytes, FileDescriptor* fd) {
  if (!WriteAll(fd->get(), bytes)) return ErrnoError(errno, path, "cannot write the temporary file");
  if (::fsync(fd->get()) != 0) return ErrnoError(errno, path, "cannot sync the temporary file");
  if (fd->Close() != 0) return ErrnoError(errno, path, "cannot close the temporary file");
  return absl::OkStatus();
}

// Makes the rename itself durable: without it a crash can bring back the old
// file, or no file, even though the new one was synced.
absl::Status SyncFolderOf(const std::string& path) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  const std::string folder = parent.empty() ? std::string(".") : parent.string();
  constexpr absl::string_view kInPlace = "the new file is in place but may not survive a crash";
  FileDescriptor fd(::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (fd.get() < 0) return ErrnoError(errno, path, absl::StrCat("cannot open folder '", folder, "' (", kInPlace, ")"));
  if (::fsync(fd.get()) != 0) {
    return ErrnoError(errno, path, absl::StrCat("cannot sync folder '", folder, "' (", kInPlace, ")"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::string> ReadFileToString(const std::string& path, int64_t max_bytes,
                                             absl::string_view limit_name) {
  FileDescriptor fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) return ErrnoError(errno, path, "cannot open");
  struct stat st;
  if (::fstat(fd.get(), &st) != 0) return ErrnoError(errno, path, "cannot stat");
  if (!S_ISREG(st.st_mode)) return absl::FailedPreconditionError(absl::StrCat(path, ": not a regular file"));
  // Checked before allocating, so a huge or foreign file costs nothing.
  if (st.st_size > max_bytes) {
    absl::Status status = absl::InvalidArgumentError(
        absl::StrCat(path, ": file is ", st.st_size, " bytes, more than the limit of ", max_bytes, " bytes",
                     limit_name.empty() ? "" : absl::StrCat(" (", limit_name, ")")));
    status.SetPayload(kOversizedFileUrl, absl::Cord(absl::StrCat(st.st_size)));
    return status;
  }
  std::string bytes(static_cast<size_t>(st.st_size), '\0');
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::read(fd.get(), bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return ErrnoError(errno, path, "cannot read");
    if (n == 0) break;  // the file shrank meanwhile: keep what is there
    done += static_cast<size_t>(n);
  }
  bytes.resize(done);
  return bytes;
}

std::optional<int64_t> OversizedFileBytes(const absl::Status& status) {
  if (status.code() != absl::StatusCode::kInvalidArgument) return std::nullopt;
  const auto payload = status.GetPayload(kOversizedFileUrl);  // absl::optional, not always std::optional
  int64_t size = 0;
  if (!payload || !absl::SimpleAtoi(std::string(*payload), &size)) return std::nullopt;
  return size;
}

absl::Status WriteFileAtomically(const std::string& path, absl::string_view bytes) {
  const std::string temp = TemporaryPathFor(path);
  FileDescriptor fd(::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666));
  // Nothing to remove then: on EEXIST the name is another writer's.
  if (fd.get() < 0) return ErrnoError(errno, path, absl::StrCat("cannot create the temporary file '", temp, "'"));
  absl::Status status = WriteSyncClose(path, bytes, &fd);
  if (status.ok() && ::rename(temp.c_str(), path.c_str()) != 0) {
    status = ErrnoError(errno, path, absl::StrCat("cannot rename the temporary file '", temp, "' over it"));
  }
  if (!status.ok()) {
    ::unlink(temp.c_str());
    return status;
  }
  return SyncFolderOf(path);
}

absl::Status CreateFolderDurably(const std::string& path) {
  if (::mkdir(path.c_str(), 0777) != 0 && errno != EEXIST) return ErrnoError(errno, path, "cannot create the folder");
  FileDescriptor fd(::open(path.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (fd.get() < 0) return ErrnoError(errno, path, "cannot open the folder");
  if (::fsync(fd.get()) != 0) return ErrnoError(errno, path, "cannot sync the folder");
  return SyncFolderOf(path);
}

absl::StatusOr<ExclusiveFileLock> ExclusiveFileLock::Acquire(const std::string& path) {
  FileDescriptor fd(::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666));
  if (fd.get() < 0) return ErrnoError(errno, path, "cannot open the lock file");
  if (::flock(fd.get(), LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    if (error != EWOULDBLOCK) return ErrnoError(error, path, "cannot lock");
    char holder[32] = {};
    const ssize_t n = ::pread(fd.get(), holder, sizeof(holder) - 1, 0);
    std::string pid(holder, n > 0 ? static_cast<size_t>(n) : 0);
    while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
    return absl::FailedPreconditionError(absl::StrCat(path, ": held by another writer",
                                                      pid.empty() ? "" : absl::StrCat(" (pid ", pid, ")"),
                                                      "; an index has one writer at a time"));
  }
  const std::string pid = absl::StrCat(::getpid(), "\n");
  if (::ftruncate(fd.get(), 0) != 0 || ::pwrite(fd.get(), pid.data(), pid.size(), 0) < 0) {
    return ErrnoError(errno, path, "cannot write the lock file");
  }
  return ExclusiveFileLock(fd.Release());
}

ExclusiveFileLock& ExclusiveFileLock::operator=(ExclusiveFileLock&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = other.fd_;
    other.fd_ = -1;
  }
  return *this;
}

ExclusiveFileLock::~ExclusiveFileLock() {
  if (fd_ >= 0) ::close(fd_);  // closing the last descriptor releases the flock
}

}  // namespace motionsearch
