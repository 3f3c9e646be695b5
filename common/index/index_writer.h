// The one writer of a living index folder (docs/repository.md): adds,
// replaces and deletes takes, each batch one commit (a new generation), and
// merges small segments. A batch is atomic: it is committed whole or not at
// all, and Add/Remove return only once the commit is durable (segment and
// source files and the generation fsynced, and the folder too).
//
// One writer per folder: Open takes an exclusive lock on `write.lock`
// (flock, released by the kernel when the process dies, so a crash never
// leaves a stale lock) and fails with FailedPrecondition while another
// process holds it. Readers never take the lock.
//
// Thread-safety: every method may be called from many threads; commits are
// serialized, encoding runs outside the commit lock.
#ifndef MOTIONSEARCH_COMMON_INDEX_INDEX_WRITER_H_
#define MOTIONSEARCH_COMMON_INDEX_INDEX_WRITER_H_

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/body/rig_map.h"
#include "common/import/limits.h"
#include "common/index/generations.h"
#include "common/library/library_builder.h"
#include "common/index/motion_metadata.h"
#include "common/util/files.h"

namespace motionsearch {

// A take to add: its file's bytes (kept in the index folder's `sources/`,
// so nothing a user sent is lost and the take can be exported and
// re-indexed) and its id.
struct NewTake {
  std::string id;
  std::string file_name;    // its extension says the format; errors name it
  std::string content;
  std::string asf_content;  // an .amc file's skeleton
  MotionMetadata metadata;  // checked with ValidateMetadata
};

struct TakeAdded {
  std::string id;
  int shard = 0;
  bool replaced = false;  // a take with this id was live and is no longer
  int64_t frames = 0;
  double seconds = 0;
  // How well the library fits the take (DriftStats over its segments alone).
  DriftStats fit;
};

struct CommitResult {
  int64_t generation = 0;
  std::vector<TakeAdded> added;
  std::vector<std::string> removed;  // ids that were live
};

// What a reindex did (IndexWriter::Reindex).
struct ReindexResult {
  int64_t generation = 0;
  std::string old_library_id, library_id;
  int64_t takes = 0;      // live takes, all encoded against the new library
  int64_t caught_up = 0;  // of them, added or replaced while the library was built
  DriftStats fit_before;  // the old library's fit: its own takes and those added since
  DriftStats fit;         // the new library's fit to every live take
  LibraryBuildStats library;
  double seconds = 0;
};

struct WriterOptions {
  std::vector<RigMap> rig_maps;  // tried before the built-in maps
  ImportLimits limits;
  int threads = 2;  // for encoding a batch
  // A shard with more segments than this merges its smallest ones.
  int max_segments_per_shard = 8;
  // Generation files (and the files only they name) are kept for at least
  // this long after a newer one is committed, so that a reader loading one
  // is not left without its files; the newest `keep_generations` are kept
  // whatever their age.
  int64_t keep_seconds = 30;
  int keep_generations = 3;
};

// At most 200 bytes of [A-Za-z0-9_.-] in components joined by '/', no
// component "." or "..": ids may name folders of takes but never point out
// of one. InvalidArgument otherwise, quoting the id.
absl::Status ValidateTakeId(const std::string& id);

class IndexWriter {
 public:
  // Opens the index in `dir` (its newest generation that loads) for
  // writing, removing files no kept generation names (temporary files and
  // segments of commits that never finished).
  static absl::StatusOr<std::unique_ptr<IndexWriter>> Open(const std::string& dir, WriterOptions options = {});
  ~IndexWriter();

  // Imports and encodes every take against the library, then commits them
  // as one generation. Refused whole, with every take's error, when any take
  // does not import or an id is invalid or given twice. A live id is
  // replaced.
  absl::StatusOr<CommitResult> Add(std::vector<NewTake> takes);
  // Deletes the given ids in one commit. NotFound (naming them) when any id
  // is not live, and then nothing is deleted.
  absl::StatusOr<CommitResult> Remove(const std::vector<std::string>& ids);
  // Merges the smallest segments of every shard over the limit, one commit
  // per merge; returns the commits made. Concurrent adds and removes go on
  // while a merge is written.
  absl::StatusOr<int> MergeIfNeeded();
  // Builds a new pattern library from every live take, with the current
  // library's parameters, and commits one generation naming it in which
  // every shard is one new segment of all its live takes encoded against it
  // (docs/repository.md, "Reindex"). Each take is read again from its
  // source file; FailedPrecondition, naming every file that does not read,
  // and nothing changes, when any cannot. Adds and removes go on while the
  // library is built and are caught up before the commit; readers keep
  // serving the old generation until they load the new one. One reindex at
  // a time: FailedPrecondition while another runs.
  absl::StatusOr<ReindexResult> Reindex(const ProgressFn& progress = nullptr);

  Generation current() const;
  // The ids live in the current generation, sorted.
  std::vector<std::string> LiveIds() const;
  // The library of the current generation; a reindex replaces it.
  std::shared_ptr<const PatternLibrary> library() const;
  // The folder, absolute.
  const std::string& dir() const { return dir_; }

 private:
  IndexWriter(std::string dir, WriterOptions options, ExclusiveFileLock lock)
      : dir_(std::move(dir)), options_(std::move(options)), lock_(std::move(lock)) {}
  absl::Status LoadCurrent();
  // live_ from current_. Needs mu_.
  absl::Status RebuildLive();
  // current_, numbered for the next commit.
  Generation NextGeneration() const;
  // Writes `next` (numbered current + 1) after the files it names and makes
  // it current, with `library` when it names a new one. Needs commit_mu_.
  absl::StatusOr<int64_t> Commit(Generation next, std::shared_ptr<const PatternLibrary> library = nullptr);
  // The live takes of `g` (of `library`), all shards, in id order.
  absl::StatusOr<std::vector<EncodedMotion>> LiveMotions(const Generation& g, const PatternLibrary& library);
  // Writes `motions` as a new segment of `shard` for generation `number`.
  absl::StatusOr<SegmentRef> WriteSegment(int64_t number, int shard, std::vector<EncodedMotion> motions);
  // Tombstones `id` (live) in `g`.
  void Tombstone(const std::string& id, Generation* g) const;
  // Merges the smallest segments of `shard` in one commit. Needs commit_mu_.
  absl::Status MergeShard(int shard);
  absl::Status DeleteUnusedFiles();

  const std::string dir_;
  const WriterOptions options_;
  ExclusiveFileLock lock_;
  SegmentCache cache_;
  std::mutex reindex_mu_;  // one reindex at a time; taken before commit_mu_
  std::mutex commit_mu_;  // one commit at a time; taken before mu_
  // Replaced (by a reindex) under commit_mu_ and mu_, so either one is
  // enough to read it.
  std::shared_ptr<const PatternLibrary> library_;
  mutable absl::Mutex mu_;  // guards the fields below
  Generation current_;
  // The highest generation number in the folder, loaded or not: the next
  // commit is numbered above it.
  int64_t highest_number_ = 0;
  // Each live id's segment file.
  std::map<std::string, std::string> live_;
  // Generations still on disk, oldest first, with when each stopped being
  // the newest (steady seconds).
  std::vector<std::pair<Generation, double>> kept_;
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_INDEX_INDEX_WRITER_H_
