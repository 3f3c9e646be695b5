#include "common/index/index_builder.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
#include <numeric>
#include <set>


#include "absl/strings/str_cat.h"
#include "common/import/import.h"
#include "common/util/files.h"
#include "common/index/encoded_motion.h"
#include "common/index/generations.h"
#include "common/storage/record_file.h"
#include "common/index/shard_index.h"
#include "common/library/segment_vectors.h"
#include "common/util/parallel.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;

double Since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// What the import stage keeps of a file, with its sidecar row.
struct Imported {
  ImportedTake take;
  const MetadataTable::Row* metadata_row = nullptr;  // the sidecar's row for the take
};

// The sidecar row's metadata for the take.
void ApplyMetadata(const MetadataTable& table, Imported* out) {
  out->metadata_row = table.Find(out->take.info.id, out->take.info.source_path);
  if (out->metadata_row != nullptr) out->take.info.metadata = out->metadata_row->metadata;
}

// Disagreements of the sidecar's frames and fps columns with the takes (a
// warning: the take's own values win), and rows naming no take.
std::vector<std::string> MetadataWarnings(const MetadataTable& table, const std::vector<Imported>& imported) {
  std::vector<std::string> warnings;
  std::set<const MetadataTable::Row*> used;
  for (const Imported& in : imported) {
    const MetadataTable::Row* row = in.metadata_row;
    if (!in.take.status.ok() || row == nullptr) continue;
    used.insert(row);
    const std::string where = absl::StrCat(table.path, ":", row->line, ": ");
    if (row->frames && *row->frames != in.take.info.num_frames) {
      warnings.push_back(absl::StrCat(where, "frames ", *row->frames, ", but take '", in.take.info.id, "' has ",
                                      in.take.info.num_frames, " (the take's count is kept)"));
    }
    // A sidecar gives the rate rounded (CMU's 120 for a frame time of 0.0083333 s, 120.0005 fps).
    if (row->fps && std::abs(*row->fps - in.take.info.fps) > 1e-3 * in.take.info.fps) {
      warnings.push_back(absl::StrCat(where, "fps ", *row->fps, ", but take '", in.take.info.id, "' is at ", in.take.info.fps,
                                      " fps (the take's rate is kept)"));
    }
  }
  for (const MetadataTable::Row& row : table.rows) {
    if (used.count(&row) > 0) continue;
    warnings.push_back(absl::StrCat(table.path, ":", row.line, ": names no take of this index (",
                                    row.id.empty() ? "file " + row.file : "id " + row.id, ")"));
  }
  return warnings;
}

class Progress {
 public:
  explicit Progress(const ProgressFn& fn) : fn_(fn) {}
  void Report(absl::string_view stage, int64_t done, int64_t total) {
    if (!fn_) return;
    std::lock_guard<std::mutex> lock(mu_);
    fn_(stage, done, total);
  }

 private:
  const ProgressFn& fn_;
  std::mutex mu_;
};

// Writes the library, one segment per shard and the generation naming them,
// as the next generation of `out_dir` (under the writer's lock, so never
// beside a running writer); then removes every file of the index that was
// there before: a build replaces the index whole.
absl::Status WriteBuiltIndex(const PatternLibrary& library, std::vector<ShardIndex> shards, const std::string& out_dir,
                             const IndexBuildOptions& options, IndexBuildReport* report) {
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", out_dir, ": ", ec.message()));
  absl::StatusOr<ExclusiveFileLock> lock = ExclusiveFileLock::Acquire((fs::path(out_dir) / kWriteLockFileName).string());
  if (!lock.ok()) return lock.status();
  Generation g;
  absl::StatusOr<std::vector<int64_t>> existing = ListGenerations(out_dir);
  g.number = existing.ok() ? existing->front() + 1 : 1;
  g.library_file = kLibraryFileName;
  g.library_id = library.id();
  g.skipped = report->skipped;
  g.library_fit = report->library_fit;
  if (absl::Status st = library.Save((fs::path(out_dir) / kLibraryFileName).string()); !st.ok()) return st;
  report->library_bytes = static_cast<int64_t>(library.bytes().size());
  for (ShardIndex& shard : shards) {
    const int shard_number = shard.shard;
    absl::StatusOr<SegmentRef> written = WriteSegmentFile(out_dir, g.number, std::move(shard));
    if (!written.ok()) return written.status();
    const SegmentRef& ref = *written;
    g.shards.push_back({ref});
    report->shard_bytes += ref.bytes;
    report->shard_motions.push_back(ref.motions);
    report->motions += ref.motions;
    if (options.progress) options.progress("write", shard_number + 1, options.num_shards);
  }
  if (absl::Status st = WriteGeneration(out_dir, g); !st.ok()) return st;
  return RemoveUnreferencedFiles(out_dir, {g}, {});
}

}  // namespace

std::vector<std::string> MotionIds(const std::vector<std::string>& files) {
  std::map<std::string, int> stem_count;
  for (const std::string& f : files) ++stem_count[fs::path(f).stem().string()];
  fs::path common;
  for (const std::string& f : files) {
    const fs::path parent = fs::path(f).parent_path();
    if (common.empty()) {
      common = parent;
      continue;
    }
    fs::path shared;
    for (auto a = common.begin(), b = parent.begin(); a != common.end() && b != parent.end() && *a == *b; ++a, ++b) {
      shared /= *a;
    }
    common = shared;
  }
  std::vector<std::string> ids;
  for (const std::string& f : files) {
    const fs::path p(f);
    if (stem_count[p.stem().string()] == 1) {
      ids.push_back(p.stem().string());
    } else {
      ids.push_back((p.parent_path().lexically_relative(common) / p.stem()).lexically_normal().generic_string());
    }
  }
  return ids;
}

ImportedTake ImportTake(const std::string& path, const std::string& id, const IndexParams& params,
                        const std::vector<RigMap>& rig_maps, const ImportLimits& limits) {
  ImportedTake out;
  absl::StatusOr<Motion> motion = LoadMotion(path, limits);
  if (!motion.ok()) {
    out.status = motion.status();
    return out;
  }
  motion->id = id;
  motion->source_path = fs::absolute(path).lexically_normal().string();
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, rig_maps);
  if (!rig.ok()) {
    out.status = absl::InvalidArgumentError(absl::StrCat(path, ": ", rig.status().message()));
    return out;
  }
  out.info = MotionInfo::Of(*motion);
  out.features = CanonicalFeatures(*motion, *rig, params);
  if (out.features.rows() < 2) {
    out.status = absl::InvalidArgumentError(absl::StrCat(path, ": too short to index (", motion->num_frames,
                                                         " frames at ", motion->fps, " fps)"));
  }
  std::error_code ec;
  out.bytes = static_cast<int64_t>(fs::file_size(path, ec));
  return out;
}

absl::StatusOr<EncodedTakes> BuildAndEncode(const std::vector<const ImportedTake*>& takes, const IndexParams& params,
                                            int threads, const ProgressFn& progress_fn) {
  if (takes.empty()) return absl::InvalidArgumentError("no takes to build a library from");
  Progress progress(progress_fn);
  auto start = std::chrono::steady_clock::now();
  // The library is built from the takes in id order, so that the same takes
  // give the same library however they were listed (a build lists files by
  // path, a reindex its live takes by id).
  std::vector<size_t> order(takes.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return takes[a]->info.id < takes[b]->info.id; });
  std::vector<const FeatureMatrix*> features;
  features.reserve(takes.size());
  for (size_t i : order) features.push_back(&takes[i]->features);
  std::vector<MotionCuts> cuts;  // in `order`
  LibraryBuildStats stats;
  absl::StatusOr<PatternLibrary> library = BuildLibrary(features, params, threads, progress_fn, &stats, &cuts);
  if (!library.ok()) return library.status();
  EncodedTakes out{*std::move(library), {}, stats, {}, {}, Since(start), 0};

  start = std::chrono::steady_clock::now();
  std::vector<absl::StatusOr<EncodedMotion>> encoded(takes.size());
  std::vector<DriftStats>& fits = out.fits;
  fits.resize(takes.size());
  std::atomic<int64_t> done{0};
  ParallelFor(static_cast<int64_t>(takes.size()), threads, [&](int64_t k) {
    const size_t i = order[k];
    encoded[i] = EncodeFeatures(takes[i]->features, takes[i]->info, out.library, &cuts[k], nullptr, &fits[i]);
    progress.Report("encode", ++done, static_cast<int64_t>(takes.size()));
  });
  out.motions.reserve(takes.size());
  for (size_t k = 0; k < takes.size(); ++k) {
    if (!encoded[k].ok()) return encoded[k].status();
    out.motions.push_back(*std::move(encoded[k]));
    fits[k].takes = 1;
    out.fit.Add(fits[k]);
  }
  out.encode_seconds = Since(start);
  return out;
}

std::vector<ShardIndex> SplitIntoShards(std::vector<EncodedMotion> motions, int num_shards,
                                        const std::string& library_id) {
  std::vector<ShardIndex> shards(num_shards);
  for (int s = 0; s < num_shards; ++s) {
    shards[s].library_id = library_id;
    shards[s].shard = s;
    shards[s].num_shards = num_shards;
  }
  for (EncodedMotion& m : motions) shards[ShardOf(m.info.id, num_shards)].motions.push_back(std::move(m));
  return shards;
}

absl::StatusOr<IndexBuildReport> BuildIndex(const std::vector<std::string>& files, const std::string& out_dir,
                                            const IndexBuildOptions& options) {
  if (absl::Status st = ValidateIndexParams(options.params); !st.ok()) return st;
  if (options.num_shards < 1 || options.num_shards > 4096) {
    return absl::InvalidArgumentError("the shard count must be from 1 to 4096");
  }
  if (files.empty()) return absl::InvalidArgumentError("no motion files to index");
  IndexBuildReport report;
  Progress progress(options.progress);
  const std::vector<std::string> ids = MotionIds(files);

  auto start = std::chrono::steady_clock::now();
  std::vector<Imported> imported(files.size());
  std::atomic<int64_t> loaded{0};
  ParallelFor(static_cast<int64_t>(files.size()), options.threads, [&](int64_t i) {
    imported[i].take = ImportTake(files[i], ids[i], options.params, options.rig_maps, options.limits);
    if (imported[i].take.status.ok()) ApplyMetadata(options.metadata, &imported[i]);
    progress.Report("import", ++loaded, static_cast<int64_t>(files.size()));
  });
  std::vector<const ImportedTake*> kept;
  for (size_t i = 0; i < files.size(); ++i) {
    const ImportedTake& take = imported[i].take;
    if (!take.status.ok()) {
      report.skipped.push_back(std::string(take.status.message()));
      continue;
    }
    if (ids[i] != fs::path(files[i]).stem().string()) report.renamed.push_back(absl::StrCat(files[i], ": ", ids[i]));
    kept.push_back(&take);
    report.source_frames += take.info.num_frames;
    report.canonical_frames += take.features.rows();
    report.source_bytes += take.bytes;
    if (imported[i].metadata_row != nullptr) ++report.with_metadata;
  }
  report.metadata_warnings = MetadataWarnings(options.metadata, imported);
  if (!report.skipped.empty() && !options.skip_bad_files) {
    std::string message = absl::StrCat(report.skipped.size(), " of ", files.size(),
                                       " files could not be indexed (pass --skip-bad to leave them out):");
    for (const std::string& s : report.skipped) absl::StrAppend(&message, "\n  ", s);
    return absl::InvalidArgumentError(message);
  }
  if (kept.empty()) return absl::InvalidArgumentError("none of the files could be indexed");
  report.import_seconds = Since(start);

  absl::StatusOr<EncodedTakes> encoded = BuildAndEncode(kept, options.params, options.threads, options.progress);
  if (!encoded.ok()) return encoded.status();
  report.library_id = encoded->library.id();
  report.library = encoded->stats;
  report.library_fit = encoded->fit;
  report.library_seconds = encoded->library_seconds;
  report.encode_seconds = encoded->encode_seconds;

  start = std::chrono::steady_clock::now();
  std::vector<ShardIndex> shards =
      SplitIntoShards(std::move(encoded->motions), options.num_shards, encoded->library.id());
  if (absl::Status st = WriteBuiltIndex(encoded->library, std::move(shards), out_dir, options, &report); !st.ok()) {
    return st;
  }
  report.write_seconds = Since(start);
  return report;
}

}  // namespace motionsearch
