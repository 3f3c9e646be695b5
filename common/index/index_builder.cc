#include "common/index/index_builder.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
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

// What the import stage keeps of a file: its features and its description.
struct Imported {
  absl::Status status;
  MotionInfo info;
  FeatureMatrix features;
  int64_t bytes = 0;
  const MetadataTable::Row* metadata_row = nullptr;  // the sidecar's row for the take
};

// The sidecar row's metadata for the take, and any disagreement of its
// frames and fps columns with the take (a warning: the take's own values win).
void ApplyMetadata(const MetadataTable& table, Imported* out) {
  out->metadata_row = table.Find(out->info.id, out->info.source_path);
  if (out->metadata_row == nullptr) return;
  const MetadataTable::Row& row = *out->metadata_row;
  out->info.metadata = row.metadata;
}

std::vector<std::string> MetadataWarnings(const MetadataTable& table, const std::vector<Imported>& imported) {
  std::vector<std::string> warnings;
  std::set<const MetadataTable::Row*> used;
  for (const Imported& in : imported) {
    const MetadataTable::Row* row = in.metadata_row;
    if (!in.status.ok() || row == nullptr) continue;
    used.insert(row);
    const std::string where = absl::StrCat(table.path, ":", row->line, ": ");
    if (row->frames && *row->frames != in.info.num_frames) {
      warnings.push_back(absl::StrCat(where, "frames ", *row->frames, ", but take '", in.info.id, "' has ",
                                      in.info.num_frames, " (the take's count is kept)"));
    }
    // A sidecar gives the rate rounded (CMU's 120 for a frame time of 0.0083333 s, 120.0005 fps).
    if (row->fps && std::abs(*row->fps - in.info.fps) > 1e-3 * in.info.fps) {
      warnings.push_back(absl::StrCat(where, "fps ", *row->fps, ", but take '", in.info.id, "' is at ", in.info.fps,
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

Imported ImportOne(const std::string& path, const std::string& id, const IndexBuildOptions& options) {
  Imported out;
  absl::StatusOr<Motion> motion = LoadMotion(path, options.limits);
  if (!motion.ok()) {
    out.status = motion.status();
    return out;
  }
  motion->id = id;
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, options.rig_maps);
  if (!rig.ok()) {
    out.status = absl::InvalidArgumentError(absl::StrCat(path, ": ", rig.status().message()));
    return out;
  }
  out.info = MotionInfo::Of(*motion);
  ApplyMetadata(options.metadata, &out);
  out.features = CanonicalFeatures(*motion, *rig, options.params);
  if (out.features.rows() < 2) {
    out.status = absl::InvalidArgumentError(absl::StrCat(path, ": too short to index (", motion->num_frames,
                                                         " frames at ", motion->fps, " fps)"));
  }
  std::error_code ec;
  out.bytes = static_cast<int64_t>(fs::file_size(path, ec));
  return out;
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
    imported[i] = ImportOne(files[i], ids[i], options);
    progress.Report("import", ++loaded, static_cast<int64_t>(files.size()));
  });
  std::vector<const FeatureMatrix*> features;
  std::vector<size_t> kept;
  for (size_t i = 0; i < files.size(); ++i) {
    if (!imported[i].status.ok()) {
      report.skipped.push_back(std::string(imported[i].status.message()));
      continue;
    }
    if (ids[i] != fs::path(files[i]).stem().string()) report.renamed.push_back(absl::StrCat(files[i], ": ", ids[i]));
    kept.push_back(i);
    features.push_back(&imported[i].features);
    report.source_frames += imported[i].info.num_frames;
    report.canonical_frames += imported[i].features.rows();
    report.source_bytes += imported[i].bytes;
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

  start = std::chrono::steady_clock::now();
  std::vector<MotionCuts> cuts;
  absl::StatusOr<PatternLibrary> library =
      BuildLibrary(features, options.params, options.threads, options.progress, &report.library, &cuts);
  if (!library.ok()) return library.status();
  report.library_id = library->id();
  report.library_seconds = Since(start);

  start = std::chrono::steady_clock::now();
  std::vector<absl::StatusOr<EncodedMotion>> encoded(kept.size());
  std::atomic<int64_t> done{0};
  ParallelFor(static_cast<int64_t>(kept.size()), options.threads, [&](int64_t k) {
    const Imported& in = imported[kept[k]];
    encoded[k] = EncodeFeatures(in.features, in.info, *library, &cuts[k]);
    progress.Report("encode", ++done, static_cast<int64_t>(kept.size()));
  });
  std::vector<ShardIndex> shards(options.num_shards);
  for (int s = 0; s < options.num_shards; ++s) {
    shards[s].library_id = library->id();
    shards[s].shard = s;
    shards[s].num_shards = options.num_shards;
  }
  for (absl::StatusOr<EncodedMotion>& e : encoded) {
    if (!e.ok()) return e.status();
    shards[ShardOf(e->info.id, options.num_shards)].motions.push_back(*std::move(e));
  }
  report.encode_seconds = Since(start);

  start = std::chrono::steady_clock::now();
  if (absl::Status st = WriteBuiltIndex(*library, std::move(shards), out_dir, options, &report); !st.ok()) return st;
  report.write_seconds = Since(start);
  return report;
}

}  // namespace motionsearch
