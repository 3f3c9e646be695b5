#include "common/search/live_index.h"

#include <utility>

namespace motionsearch {

absl::StatusOr<std::unique_ptr<LiveIndex>> LiveIndex::Open(const std::string& dir, std::optional<int> only_shard) {
  auto live = std::unique_ptr<LiveIndex>(new LiveIndex(dir, only_shard));
  LoadOptions load;
  load.only_shard = only_shard;
  load.cache = &live->cache_;
  absl::StatusOr<LoadedGeneration> loaded = LoadNewestGeneration(dir, load);
  if (!loaded.ok()) return loaded.status();
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::FromGeneration(dir, *std::move(loaded));
  if (!index.ok()) return index.status();
  {
    absl::MutexLock lock(&live->mu_);
    live->current_ = std::shared_ptr<const EmbeddedIndex>(*std::move(index));
  }
  return live;
}

std::shared_ptr<const EmbeddedIndex> LiveIndex::current() const {
  absl::MutexLock lock(&mu_);
  return current_;
}

std::shared_ptr<const EmbeddedIndex> LiveIndex::ForLibrary(const std::string& library_id) const {
  absl::MutexLock lock(&mu_);
  if (current_->library().id() == library_id) return current_;
  if (before_switch_ != nullptr && before_switch_->library().id() == library_id) return before_switch_;
  return nullptr;
}

absl::StatusOr<bool> LiveIndex::Refresh() {
  absl::MutexLock refreshing(&refresh_mu_);
  const std::shared_ptr<const EmbeddedIndex> serving = current();
  LoadOptions load;
  load.only_shard = only_shard_;
  load.cache = &cache_;
  load.library = serving->shared_library();
  load.newer_than = serving->generation();
  absl::StatusOr<LoadedGeneration> loaded = LoadNewestGeneration(dir_, load);
  if (!loaded.ok()) {
    // Nothing newer is the usual answer, not a failure.
    if (loaded.status().code() == absl::StatusCode::kNotFound) return false;
    return loaded.status();
  }
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::FromGeneration(dir_, *std::move(loaded));
  if (!index.ok()) return index.status();
  std::shared_ptr<const EmbeddedIndex> next(*std::move(index));
  cache_.Retain({next->manifest()});
  absl::MutexLock lock(&mu_);
  if (next->library().id() != current_->library().id()) before_switch_ = current_;
  current_ = std::move(next);
  return true;
}

}  // namespace motionsearch
