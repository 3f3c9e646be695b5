#include "common/index/index_builder.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
#include <numeric>
#include <optional>
#include <set>


#include "absl/strings/str_cat.h"
#include "common/import/import.h"
#include "common/util/files.h"
#include "common/index/encoded_motion.h"
#include "common/index/generations.h"
#include "common/index/library_sample.h"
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

// One take's outcome in a build: what the report counts of it.
struct TakeResult {
  absl::Status status;  // the take's import error; the rest is empty then
  const MetadataTable::Row* metadata_row = nullptr;  // the sidecar's row for the take
  MotionInfo info;
  int64_t canonical_frames = 0;
  int64_t bytes = 0;
};

// Notes what the build keeps of an imported take, with its sidecar row's
// metadata (set on the take too, so that its encoding carries it).
void Record(const MetadataTable& table, ImportedTake* take, TakeResult* out) {
  out->status = take->status;
  if (!take->status.ok()) return;
  out->metadata_row = table.Find(take->info.id, take->info.source_path);
  if (out->metadata_row != nullptr) take->info.metadata = out->metadata_row->metadata;
  out->info = take->info;
  out->canonical_frames = take->features.rows();
  out->bytes = take->bytes;
}

// Disagreements of the sidecar's frames and fps columns with the takes (a
// warning: the take's own values win), and rows naming no take.
std::vector<std::string> MetadataWarnings(const MetadataTable& table, const std::vector<TakeResult>& takes) {
  std::vector<std::string> warnings;
  std::set<const MetadataTable::Row*> used;
  for (const TakeResult& in : takes) {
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
  if (files.empty()) return absl::InvalidArgumentError("no motion files to index");
  return BuildIndex(FileTakeSource(files, options.rig_maps, options.limits), out_dir, options);
}

namespace {

// Pass 1: reads takes in LibrarySampleOrder, a batch at a time in parallel,
// until the sample holds `params.library_sample_frames` canonical frames
// (the take that reaches the budget is in; a take read past it is dropped
// and read again in pass 2). Marks in `read` every take it read and kept:
// returns the sampled takes with their indices, in sample order.
std::vector<std::pair<int64_t, ImportedTake>> ReadSample(const TakeSource& takes, const IndexParams& params,
                                                         int threads, const ProgressFn& progress,
                                                         const ImportHook& on_import, std::vector<bool>* read) {
  const int64_t n = takes.size();
  std::vector<std::string> ids(n);
  for (int64_t i = 0; i < n; ++i) ids[i] = takes.id(i);
  const std::vector<int64_t> order = LibrarySampleOrder(ids, params.seed);
  const int64_t budget = params.library_sample_frames;
  const int64_t batch_size = std::max(16, 4 * threads);
  std::vector<std::pair<int64_t, ImportedTake>> sample;
  int64_t frames = 0;
  for (int64_t next = 0; next < n && frames < budget; next += batch_size) {
    const int64_t count = std::min(batch_size, n - next);
    std::vector<ImportedTake> batch(count);
    ParallelFor(count, threads, [&](int64_t j) { batch[j] = takes.Import(order[next + j], params); });
    for (int64_t j = 0; j < count && frames < budget; ++j) {
      const int64_t i = order[next + j];
      (*read)[i] = true;
      if (on_import) on_import(i, &batch[j]);
      if (!batch[j].status.ok()) continue;
      frames += batch[j].features.rows();
      sample.emplace_back(i, std::move(batch[j]));
    }
    if (progress) progress("sample", std::min(frames, budget), budget);
  }
  return sample;
}

}  // namespace

absl::StatusOr<SourceEncoding> FitSampleAndEncode(const TakeSource& takes, const IndexParams& params, int threads,
                                                  const ProgressFn& progress_fn, const ImportHook& on_import) {
  const int64_t n = takes.size();
  SourceEncoding out;
  out.motions.resize(n);
  out.fits.resize(n);
  auto start = std::chrono::steady_clock::now();
  std::vector<bool> read(n, false);
  std::vector<std::pair<int64_t, ImportedTake>> sample =
      ReadSample(takes, params, threads, progress_fn, on_import, &read);
  out.import_seconds = Since(start);

  // The library, from the sample; the sample's takes encoded with the cuts
  // the library's build found.
  // A sample of every take is the library every take gives, whatever the
  // budget was: its parameters then name no budget (the default's bytes).
  IndexParams library_params = params;
  if (std::all_of(read.begin(), read.end(), [](bool r) { return r; })) {
    library_params.library_sample_frames = IndexParams::kDefaultLibrarySampleFrames;
  }
  if (!sample.empty()) {
    std::vector<const ImportedTake*> sampled;
    for (const auto& [i, take] : sample) sampled.push_back(&take);
    absl::StatusOr<EncodedTakes> built = BuildAndEncode(sampled, library_params, threads, progress_fn);
    if (!built.ok()) return built.status();
    for (size_t k = 0; k < sample.size(); ++k) {
      const int64_t i = sample[k].first;
      out.motions[i] = std::move(built->motions[k]);
      out.fits[i] = built->fits[k];
      out.sample_frames += sample[k].second.features.rows();
    }
    out.sample_takes = static_cast<int>(sample.size());
    out.stats = built->stats;
    out.library_seconds = built->library_seconds;
    out.encode_seconds = built->encode_seconds;
    out.library = std::move(built->library);
  }
  sample.clear();
  sample.shrink_to_fit();

  // Pass 2: every other take through import and encoding, one take per
  // thread in flight; only its encoding is kept.
  start = std::chrono::steady_clock::now();
  std::vector<int64_t> rest;
  for (int64_t i = 0; i < n; ++i) {
    if (!read[i]) rest.push_back(i);
  }
  std::vector<absl::Status> encode_errors(rest.size());
  std::atomic<int64_t> streamed{0};
  Progress progress(progress_fn);
  ParallelFor(static_cast<int64_t>(rest.size()), threads, [&](int64_t j) {
    const int64_t i = rest[j];
    ImportedTake take = takes.Import(i, params);
    if (on_import) on_import(i, &take);
    if (take.status.ok() && out.library.has_value()) {
      absl::StatusOr<EncodedMotion> encoded =
          EncodeFeatures(take.features, take.info, *out.library, nullptr, nullptr, &out.fits[i]);
      if (encoded.ok()) {
        out.motions[i] = *std::move(encoded);
        out.fits[i].takes = 1;
      } else {
        encode_errors[j] = encoded.status();
      }
    }
    progress.Report("stream", ++streamed, static_cast<int64_t>(rest.size()));
  });
  out.encode_seconds += Since(start);
  for (const absl::Status& st : encode_errors) {
    if (!st.ok()) return st;
  }
  return out;
}

absl::StatusOr<IndexBuildReport> BuildIndex(const TakeSource& takes, const std::string& out_dir,
                                            const IndexBuildOptions& options) {
  if (absl::Status st = ValidateIndexParams(options.params); !st.ok()) return st;
  if (options.num_shards < 1 || options.num_shards > 4096) {
    return absl::InvalidArgumentError("the shard count must be from 1 to 4096");
  }
  const int64_t n = takes.size();
  if (n == 0) return absl::InvalidArgumentError("no motion files to index");
  IndexBuildReport report;
  std::vector<TakeResult> results(n);
  absl::StatusOr<SourceEncoding> encoded =
      FitSampleAndEncode(takes, options.params, options.threads, options.progress,
                         [&](int64_t i, ImportedTake* take) { Record(options.metadata, take, &results[i]); });
  if (!encoded.ok()) return encoded.status();
  report.sample_takes = encoded->sample_takes;
  report.sample_frames = encoded->sample_frames;
  report.library = encoded->stats;
  report.import_seconds = encoded->import_seconds;
  report.library_seconds = encoded->library_seconds;
  report.encode_seconds = encoded->encode_seconds;

  std::vector<EncodedMotion> motions;
  for (int64_t i = 0; i < n; ++i) {
    TakeResult& r = results[i];
    if (!r.status.ok()) {
      report.skipped.push_back(std::string(r.status.message()));
      continue;
    }
    if (std::string note = takes.RenameNote(i); !note.empty()) report.renamed.push_back(std::move(note));
    report.source_frames += r.info.num_frames;
    report.canonical_frames += r.canonical_frames;
    report.source_bytes += r.bytes;
    if (r.metadata_row != nullptr) ++report.with_metadata;
  }
  report.metadata_warnings = MetadataWarnings(options.metadata, results);
  if (!report.skipped.empty() && !options.skip_bad_files) {
    std::string message = absl::StrCat(report.skipped.size(), " of ", n,
                                       " files could not be indexed (pass --skip-bad to leave them out):");
    for (const std::string& s : report.skipped) absl::StrAppend(&message, "\n  ", s);
    return absl::InvalidArgumentError(message);
  }
  if (!encoded->library.has_value()) return absl::InvalidArgumentError("none of the files could be indexed");
  results.clear();
  motions.reserve(n - report.skipped.size());
  for (int64_t i = 0; i < n; ++i) {
    if (!encoded->motions[i].has_value()) continue;
    report.library_fit.Add(encoded->fits[i]);
    motions.push_back(*std::move(encoded->motions[i]));
    encoded->motions[i].reset();
  }
  const PatternLibrary& library = *encoded->library;
  report.library_id = library.id();

  const auto start = std::chrono::steady_clock::now();
  std::vector<ShardIndex> shards = SplitIntoShards(std::move(motions), options.num_shards, library.id());
  if (absl::Status st = WriteBuiltIndex(library, std::move(shards), out_dir, options, &report); !st.ok()) return st;
  report.write_seconds = Since(start);
  return report;
}

}  // namespace motionsearch
