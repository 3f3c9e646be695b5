// An index folder that grows while it is served (docs/repository.md): the
// EmbeddedIndex of its newest generation, replaced by Refresh when a newer
// generation is committed. A caller takes current() once per request and
// answers from that one snapshot, so no answer mixes two generations.
// Segments already loaded are kept and reused, so a refresh reads only the
// files the new generation added.
//
// While a generation switches the library (reindex), the snapshot before
// the switch stays available through ForLibrary, so requests already encoded
// against the old library are still answered.
//
// Thread-safety: every method may be called from many threads at once;
// Refresh calls are serialized.
#ifndef MOTIONSEARCH_COMMON_SEARCH_LIVE_INDEX_H_
#define MOTIONSEARCH_COMMON_SEARCH_LIVE_INDEX_H_

#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/index/generations.h"
#include "common/search/searcher.h"

namespace motionsearch {

class LiveIndex {
 public:
  // Loads the newest generation of `dir` that loads (all shards, or only
  // `only_shard`).
  static absl::StatusOr<std::unique_ptr<LiveIndex>> Open(const std::string& dir,
                                                         std::optional<int> only_shard = std::nullopt);

  std::shared_ptr<const EmbeddedIndex> current() const;
  // The current snapshot if it uses library `library_id`, else the one
  // before a library switch if that one does, else null.
  std::shared_ptr<const EmbeddedIndex> ForLibrary(const std::string& library_id) const;

  // Loads the newest generation if it is newer than the current one and
  // loads whole; true when the snapshot changed. A newer generation that does
  // not load leaves the current one serving and returns its error.
  absl::StatusOr<bool> Refresh();

  const std::string& dir() const { return dir_; }

 private:
  LiveIndex(std::string dir, std::optional<int> only_shard) : dir_(std::move(dir)), only_shard_(only_shard) {}

  const std::string dir_;
  const std::optional<int> only_shard_;
  SegmentCache cache_;
  absl::Mutex refresh_mu_;
  mutable absl::Mutex mu_;
  std::shared_ptr<const EmbeddedIndex> current_ ABSL_GUARDED_BY(mu_);
  std::shared_ptr<const EmbeddedIndex> before_switch_ ABSL_GUARDED_BY(mu_);
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEARCH_LIVE_INDEX_H_
