// Builds an index folder from motion files or any TakeSource: fits the
// shared pattern library on a bounded sample of the takes (all of them when
// they fit IndexParams::library_sample_frames), then streams every take
// through import and encoding, keeping only what the index stores, and
// writes the library plus `num_shards` disjoint shard files and a manifest
// (written last, so a folder with a manifest is a complete index). Layout:
// docs/index-format.md; the sample and the memory bound: docs/scale.md.
// Parallel over takes and nodes; the bytes written do not depend on the
// thread count.
#ifndef MOTIONSEARCH_COMMON_INDEX_INDEX_BUILDER_H_
#define MOTIONSEARCH_COMMON_INDEX_INDEX_BUILDER_H_

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/body/rig_map.h"
#include "common/import/limits.h"
#include "common/index/encoded_motion.h"
#include "common/index/manifest.h"  // kLibraryFileName, kManifestFileName
#include "common/index/shard_index.h"
#include "common/index/take_source.h"  // ImportedTake, ImportTake, MotionIds
#include "common/index/motion_metadata.h"
#include "common/library/library_builder.h"
#include "common/library/params.h"

namespace motionsearch {

struct IndexBuildOptions {
  IndexParams params;
  int num_shards = 1;
  int threads = 2;
  // For the files overload of BuildIndex (a TakeSource brings its own).
  std::vector<RigMap> rig_maps;  // tried before the built-in maps
  ImportLimits limits;
  // Files that fail to read or map are reported; by default they fail the
  // build, with `skip_bad_files` they are left out and listed.
  bool skip_bad_files = false;
  ProgressFn progress;
  // Each take's metadata, by id or file name (ReadMetadataSidecar); a take
  // no row names has none. Empty: no sidecar.
  MetadataTable metadata;
};

struct IndexBuildReport {
  std::string library_id;
  int motions = 0;
  int64_t source_frames = 0;
  int64_t canonical_frames = 0;
  int64_t source_bytes = 0;
  std::vector<std::string> skipped;  // "file: reason"
  std::vector<std::string> renamed;  // "file: id" where stems collided
  // The sidecar's: rows naming no take, frames or fps columns that disagree
  // with the take ("sidecar:line: ..."). Not errors: the index is built.
  std::vector<std::string> metadata_warnings;
  int with_metadata = 0;  // takes a sidecar row described
  std::vector<int> shard_motions;
  LibraryBuildStats library;
  // How well the library fits the takes it was built from: every take
  // indexed (the sample and the takes streamed past it).
  DriftStats library_fit;
  int64_t library_bytes = 0;
  int64_t shard_bytes = 0;  // all shards
  // The library's sample (docs/scale.md): its takes and canonical frames;
  // all the takes when they fit the budget.
  int sample_takes = 0;
  int64_t sample_frames = 0;
  // import: reading the sample; library: fitting it; encode: encoding the
  // sample and streaming every other take through import and encoding.
  double import_seconds = 0, library_seconds = 0, encode_seconds = 0, write_seconds = 0;
};

// A library built from takes and each take encoded against it.
struct EncodedTakes {
  PatternLibrary library;
  std::vector<EncodedMotion> motions;  // in the order the takes were given
  LibraryBuildStats stats;
  std::vector<DriftStats> fits;  // per motion, how well the library fits it
  DriftStats fit;                // their sum: the fit to the takes it was built from
  double library_seconds = 0, encode_seconds = 0;
};

// Builds the pattern library from `takes` (all imported without error) and
// encodes every one against it, reusing the segment cuts the build found.
// Deterministic: the same takes give the same library, in whatever order
// they are given (it is built from them in id order).
absl::StatusOr<EncodedTakes> BuildAndEncode(const std::vector<const ImportedTake*>& takes, const IndexParams& params,
                                            int threads, const ProgressFn& progress);

// A library fitted on a bounded sample of a source's takes and every take
// encoded against it (docs/scale.md): what a build and a reindex both do.
struct SourceEncoding {
  std::optional<PatternLibrary> library;  // none when no take imported
  // Per take of the source, in its order: its encoding, none when it did
  // not import (the on_import hook saw its error).
  std::vector<std::optional<EncodedMotion>> motions;
  std::vector<DriftStats> fits;
  LibraryBuildStats stats;
  int sample_takes = 0;
  int64_t sample_frames = 0;  // canonical
  double import_seconds = 0, library_seconds = 0, encode_seconds = 0;
};

// Called once for every take imported and kept (from several threads, never
// twice at once for one take), before it is sampled or encoded: it may note
// the take's error or change its info (a sidecar's metadata).
using ImportHook = std::function<void(int64_t take, ImportedTake* imported)>;

// Pass 1 reads takes in LibrarySampleOrder until their canonical frames
// reach params.library_sample_frames and fits the library on them
// (BuildAndEncode); pass 2 streams every other take through import and
// encoding, one per thread in flight. Holds the sample, the encodings and one
// take per thread, not the source. A sample of every take fits the library
// of every take, whose parameters then name no budget. An encoding's error
// fails the whole; an import's goes to `on_import` and the take is left out.
absl::StatusOr<SourceEncoding> FitSampleAndEncode(const TakeSource& takes, const IndexParams& params, int threads,
                                                  const ProgressFn& progress, const ImportHook& on_import);

// `motions` in `num_shards` shards of library `library_id`, each motion in
// the shard its id hashes to (ShardOf).
std::vector<ShardIndex> SplitIntoShards(std::vector<EncodedMotion> motions, int num_shards,
                                        const std::string& library_id);

// `files`: motion files (see FindMotionFiles). `out_dir` is created; files
// of an index already there are replaced.
absl::StatusOr<IndexBuildReport> BuildIndex(const std::vector<std::string>& files, const std::string& out_dir,
                                            const IndexBuildOptions& options);

// The same from any source of takes (the files overload is this with a
// FileTakeSource). Holds at once the library's sample, the encoded index
// and one take per thread in flight, not the repository.
absl::StatusOr<IndexBuildReport> BuildIndex(const TakeSource& takes, const std::string& out_dir,
                                            const IndexBuildOptions& options);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_INDEX_INDEX_BUILDER_H_
