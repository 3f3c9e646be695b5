// The commit points of a living index folder (docs/repository.md). An index
// folder holds immutable segment files per shard and numbered generation
// files; each generation names the library, every shard's segments and the
// ids deleted from each segment since it was written (tombstones). The
// newest generation that loads whole is the index: a writer commits by
// writing the next generation file atomically (WriteFileAtomically: fsynced
// file, rename, fsynced folder) after the files it names are durable.
// Files are never changed once written; a reader that cached a segment by
// name never has to read it again.
//
// Thread-safety: free functions have no shared state; SegmentCache is
// thread-safe.
#ifndef MOTIONSEARCH_COMMON_INDEX_GENERATIONS_H_
#define MOTIONSEARCH_COMMON_INDEX_GENERATIONS_H_

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/index/shard_index.h"
#include "common/library/pattern_library.h"

namespace motionsearch {

// One segment as a generation names it.
struct SegmentRef {
  std::string file;          // inside the index folder: "seg-000000000007-0002.mss"
  std::string content_hash;  // ContentHash of the file's bytes, checked on load
  int64_t bytes = 0;
  int motions = 0;                   // motions in the file, deleted ones included
  std::vector<std::string> deleted;  // tombstones: ids of the file no longer live, sorted

  int live() const { return motions - static_cast<int>(deleted.size()); }
  bool operator==(const SegmentRef&) const = default;
};

struct Generation {
  int64_t number = 0;  // from 1, one more at each commit
  std::string library_file;  // inside the index folder
  std::string library_id;
  std::vector<std::vector<SegmentRef>> shards;  // [shard]: its segments, oldest first
  // How well the library fits the takes it was built from (by `index` or
  // `reindex`), and the takes added since (replaced and deleted ones
  // included): the repository's drift (docs/repository.md).
  DriftStats library_fit;
  DriftStats drift;
  std::vector<std::string> skipped;  // files the first build left out: "file: reason"

  int num_shards() const { return static_cast<int>(shards.size()); }
  int64_t live_motions() const;
  bool operator==(const Generation&) const = default;
};

// "generation-000000000007.msg", and back (nullopt for a name that is not one).
std::string GenerationFileName(int64_t number);
std::optional<int64_t> GenerationNumberOf(const std::string& file_name);
// "seg-000000000007-0002.mss": the segment of `shard` first written by generation `number`.
std::string SegmentFileName(int64_t number, int shard);

// Writes `segment` (its motions sorted by id here) as segment file
// SegmentFileName(number, segment.shard) of `dir`, atomically, and returns
// how a generation names it.
absl::StatusOr<SegmentRef> WriteSegmentFile(const std::string& dir, int64_t number, ShardIndex segment);

// Writes generation `g` into `dir` atomically; the files it names must be
// durable already.
absl::Status WriteGeneration(const std::string& dir, const Generation& g);
// Reads and checks one generation file (checksums, every field in range,
// segment names and tombstones well formed).
absl::StatusOr<Generation> ReadGeneration(const std::string& path);
// The numbers of the generation files in `dir`, newest first. NotFound when
// `dir` has none (not an index, or one an older motion-search built: the
// message says which).
absl::StatusOr<std::vector<int64_t>> ListGenerations(const std::string& dir);

// Parsed, checked segment files by name, shared by the loads of successive
// generations: a replica that refreshes reads only the segments it has not
// seen. Entries not used by the last Retain are dropped.
class SegmentCache {
 public:
  // The segment `ref` of shard `shard` (of `num_shards`), read from `dir`
  // and checked against its hash, its library and its shard unless cached.
  absl::StatusOr<std::shared_ptr<const ShardIndex>> Get(const std::string& dir, const SegmentRef& ref, int shard,
                                                        int num_shards, const PatternLibrary& library);
  // Keeps only the segments the generations name.
  void Retain(const std::vector<Generation>& generations);
  size_t size() const;

 private:
  mutable std::mutex mu_;
  std::map<std::string, std::shared_ptr<const ShardIndex>> segments_;
};

// One generation made ready to search: its library and, per shard loaded,
// the live motions of all its segments in id order.
struct LoadedGeneration {
  Generation manifest;
  std::shared_ptr<const PatternLibrary> library;
  std::vector<ShardIndex> shards;  // all shards, or only the one asked for (at [0])
  std::vector<std::string> passed_over;  // newer generations that did not load, with why
};

struct LoadOptions {
  std::optional<int> only_shard;
  SegmentCache* cache = nullptr;  // may be null
  // Reused when the generation names this library (a refresh need not
  // rebuild the kd-trees and maps).
  std::shared_ptr<const PatternLibrary> library;
  // Only generations above this are tried: a refresh passes the one it
  // serves, so it never falls back to an older one.
  int64_t newer_than = 0;
};

// The newest generation of `dir` whose files all load and check; newer ones
// that do not are listed in passed_over (a torn or damaged commit). NotFound
// when no generation newer than options.newer_than loads (the message gives
// each one's error).
absl::StatusOr<LoadedGeneration> LoadNewestGeneration(const std::string& dir, const LoadOptions& options);

// The live motions of one shard of `g`, merged from its segments, in id
// order; DataLoss when an id is live in two segments.
absl::StatusOr<ShardIndex> LiveShard(const std::string& dir, const Generation& g, int shard,
                                     const PatternLibrary& library, SegmentCache* cache);

// Deletes the files of ours in `dir` that none of `kept` names: older
// generation files, segments, libraries, temporary files of interrupted
// writes, and the take sources under `sources/` not in `live_sources`
// (absolute paths). Unknown files are left alone.
absl::Status RemoveUnreferencedFiles(const std::string& dir, const std::vector<Generation>& kept,
                                     const std::set<std::string>& live_sources);

// The folder added takes' files are kept in, inside the index folder.
inline constexpr char kSourcesFolder[] = "sources";
// Its absolute, normal path: stored takes' source paths are absolute, so
// they must be compared with this, never with a path relative to the
// working folder.
std::string SourcesFolder(const std::string& dir);
// The lock file the one writer holds (IndexWriter, and a build).
inline constexpr char kWriteLockFileName[] = "write.lock";

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_INDEX_GENERATIONS_H_
