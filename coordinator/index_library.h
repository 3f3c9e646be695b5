// The pattern library of a living index folder (docs/repository.md) for a
// coordinator started with --index DIR: the library its newest generation
// names, and a thread that follows the folder when a newer generation
// names another library (a reindex), so that queries are encoded against
// the library the shards switch to.
//
// Thread-safety: LoadIndexLibrary is a free function without shared state;
// LibraryFollower calls its callback on its own thread.
#ifndef MOTIONSEARCH_COORDINATOR_INDEX_LIBRARY_H_
#define MOTIONSEARCH_COORDINATOR_INDEX_LIBRARY_H_

#include <chrono>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "common/library/pattern_library.h"
#include "common/util/background_thread.h"

namespace motionsearch::coordinator {

struct IndexLibrary {
  int64_t generation = 0;  // the generation that named it
  std::shared_ptr<const PatternLibrary> library;
};

// The library of the newest generation of `dir` that reads, loaded unless
// it is `known`'s (then `known` is returned with the newer generation).
absl::StatusOr<IndexLibrary> LoadIndexLibrary(const std::string& dir,
                                              std::shared_ptr<const PatternLibrary> known = nullptr);

// Checks `dir` every `interval`; calls `on_switch` with the new library
// when the newest generation names another one. Errors are logged once
// each and the old library stays.
class LibraryFollower {
 public:
  LibraryFollower(std::string dir, std::shared_ptr<const PatternLibrary> current, std::chrono::milliseconds interval,
                  std::function<void(std::shared_ptr<const PatternLibrary>)> on_switch);

 private:
  void CheckOnce();

  const std::string dir_;
  const std::function<void(std::shared_ptr<const PatternLibrary>)> on_switch_;
  // Only the thread touches these.
  std::shared_ptr<const PatternLibrary> current_;
  std::string last_error_;
  BackgroundThread thread_;  // last: destroyed first
};

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_INDEX_LIBRARY_H_
