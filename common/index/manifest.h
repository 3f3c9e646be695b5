// The layout of an index folder at a glance (docs/index-format.md): its
// newest generation's library, shard count and number, for a process that
// loads only a part of an index (a shard server, a coordinator) or only
// needs its layout. Reads the generation file alone, not the segments.
// Thread-safe: no shared state.
#ifndef MOTIONSEARCH_COMMON_INDEX_MANIFEST_H_
#define MOTIONSEARCH_COMMON_INDEX_MANIFEST_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"

namespace motionsearch {

// The library file a build writes (a reindex names its own).
inline constexpr char kLibraryFileName[] = "library.msl";

struct IndexManifest {
  std::string library_path;  // inside the index folder
  std::string library_id;
  int shard_count = 0;
  int64_t generation = 0;
  int64_t live_motions = 0;
  int num_shards() const { return shard_count; }
};

// The newest generation file of `dir` that reads and checks. NotFound when
// `dir` has none (not a complete index); DataLoss when none reads.
absl::StatusOr<IndexManifest> ReadIndexManifest(const std::string& dir);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_INDEX_MANIFEST_H_
