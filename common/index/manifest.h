// Reading an index folder's manifest.json (docs/index-format.md): the
// library file and id and the shard files, for a process that loads only a
// part of an index (a shard server) or only needs its layout.
// Thread-safe: no shared state.
#ifndef MOTIONSEARCH_COMMON_INDEX_MANIFEST_H_
#define MOTIONSEARCH_COMMON_INDEX_MANIFEST_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace motionsearch {

// The names of an index folder's files the builder writes and a reader looks for.
inline constexpr char kLibraryFileName[] = "library.msl";
inline constexpr char kManifestFileName[] = "manifest.json";

struct IndexManifest {
  std::string library_path;  // inside the index folder
  std::string library_id;
  std::vector<std::string> shard_paths;  // shard s at [s]
  int num_shards() const { return static_cast<int>(shard_paths.size()); }
};

// NotFound when `dir` has no manifest (not a complete index); DataLoss when
// the manifest is not one motion-search writes.
absl::StatusOr<IndexManifest> ReadIndexManifest(const std::string& dir);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_INDEX_MANIFEST_H_
