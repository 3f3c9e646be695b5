// A shard index: the encoded motions one shard owns, and the id of the
// library they were encoded with. Motions go to shards by a stable hash of
// their id, so the partition depends on nothing but the ids and the count.
// Loading a shard for another library fails with FailedPrecondition.
// Thread-safety: plain values.
#ifndef MOTIONSEARCH_COMMON_INDEX_SHARD_INDEX_H_
#define MOTIONSEARCH_COMMON_INDEX_SHARD_INDEX_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/index/encoded_motion.h"

namespace motionsearch {

struct ShardIndex {
  std::string library_id;
  int shard = 0;
  int num_shards = 1;
  std::vector<EncodedMotion> motions;  // sorted by id
};

// In [0, num_shards): XXH64 of the id, modulo the count.
int ShardOf(absl::string_view motion_id, int num_shards);

std::string SerializeShard(const ShardIndex& shard);
// The bytes an older writer made (format version 3 or later), so that tests
// can check that such files still load (docs/index-format.md).
std::string SerializeShardAsVersion(const ShardIndex& shard, uint32_t version);
// Writes SerializeShard's bytes to `path` atomically (WriteFileAtomically);
// returns how many bytes were written.
absl::StatusOr<int64_t> SaveShard(const ShardIndex& shard, const std::string& path);
// `expected_library_id` empty accepts any library. ParseShard reads bytes
// already in memory (the tests' way in); LoadShard reads a file.
absl::StatusOr<ShardIndex> ParseShard(absl::string_view bytes, const std::string& file,
                                      absl::string_view expected_library_id);
absl::StatusOr<ShardIndex> LoadShard(const std::string& path, absl::string_view expected_library_id);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_INDEX_SHARD_INDEX_H_
