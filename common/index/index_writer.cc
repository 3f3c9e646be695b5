#include "common/index/index_writer.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "common/library/segment_vectors.h"
#include "common/storage/record_file.h"
#include "common/util/parallel.h"

namespace motionsearch {
namespace fs = std::filesystem;
namespace {

constexpr size_t kMaxIdBytes = 200;

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

bool IdCharacter(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '.' ||
         c == '-';
}

// The file's own name if it is plain, for the copy kept under sources/.
std::string SourceFileName(const std::string& file_name) {
  std::string name = fs::path(file_name).filename().string();
  if (name.empty() || name.size() > 128 || !std::all_of(name.begin(), name.end(), IdCharacter) || name[0] == '.') {
    name = absl::StrCat("take", fs::path(file_name).extension().string());
    if (!std::all_of(name.begin(), name.end(), IdCharacter)) name = "take";
  }
  return name;
}

struct EncodedTake {
  absl::Status status;
  EncodedMotion motion;
  DriftStats fit;
};

EncodedTake EncodeTake(const NewTake& take, const PatternLibrary& library, const WriterOptions& options) {
  EncodedTake out;
  if (absl::Status st = ValidateMetadata(take.metadata); !st.ok()) {
    out.status = st;
    return out;
  }
  absl::StatusOr<Motion> motion = ParseMotionFile(take.file_name, take.content, take.asf_content, options.limits);
  if (!motion.ok()) {
    out.status = motion.status();
    return out;
  }
  motion->id = take.id;
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, options.rig_maps);
  if (!rig.ok()) {
    out.status = absl::InvalidArgumentError(absl::StrCat(take.file_name, ": ", rig.status().message()));
    return out;
  }
  absl::StatusOr<EncodedMotion> encoded = EncodeFeatures(CanonicalFeatures(*motion, *rig, library.params()),
                                                         MotionInfo::Of(*motion), library, nullptr, nullptr, &out.fit);
  if (!encoded.ok()) {
    out.status = absl::InvalidArgumentError(absl::StrCat(take.file_name, ": ", encoded.status().message()));
    return out;
  }
  out.fit.takes = 1;
  out.motion = *std::move(encoded);
  out.motion.info.metadata = take.metadata;
  return out;
}

}  // namespace

absl::Status ValidateTakeId(const std::string& id) {
  const auto refuse = [&](absl::string_view why) {
    std::string shown = id.substr(0, 80);
    for (char& c : shown) {
      if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) c = '?';
    }
    return absl::InvalidArgumentError(absl::StrCat("take id '", shown, id.size() > 80 ? "...'" : "'", ": ", why));
  };
  if (id.empty()) return absl::InvalidArgumentError("a take id is empty");
  if (id.size() > kMaxIdBytes) return refuse(absl::StrCat(id.size(), " bytes, more than ", kMaxIdBytes));
  for (absl::string_view part : absl::StrSplit(id, '/')) {
    if (part.empty() || part == "." || part == "..") {
      return refuse("ids are names joined by '/', with no empty, '.' or '..' part");
    }
    if (!std::all_of(part.begin(), part.end(), IdCharacter)) {
      return refuse("ids hold only letters, digits, '_', '.', '-' and '/'");
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<IndexWriter>> IndexWriter::Open(const std::string& dir, WriterOptions options) {
  absl::StatusOr<ExclusiveFileLock> lock = ExclusiveFileLock::Acquire((fs::path(dir) / kWriteLockFileName).string());
  if (!lock.ok()) return lock.status();
  // Absolute: the sources' paths stored in segments must not depend on the working folder.
  const std::string absolute = fs::absolute(dir).lexically_normal().string();
  auto writer = std::unique_ptr<IndexWriter>(new IndexWriter(absolute, std::move(options), *std::move(lock)));
  if (absl::Status st = writer->LoadCurrent(); !st.ok()) return st;
  return writer;
}

IndexWriter::~IndexWriter() = default;

absl::Status IndexWriter::LoadCurrent() {
  LoadOptions load;
  load.cache = &cache_;
  absl::StatusOr<LoadedGeneration> loaded = LoadNewestGeneration(dir_, load);
  if (!loaded.ok()) return loaded.status();
  library_ = loaded->library;
  {
    absl::MutexLock lock(&mu_);
    current_ = loaded->manifest;
    if (absl::Status st = RebuildLive(); !st.ok()) return st;
    // Generations newer than the one that loaded did not load: their
    // numbers are passed over, so that no reader takes them for a later commit.
    absl::StatusOr<std::vector<int64_t>> numbers = ListGenerations(dir_);
    highest_number_ = std::max(current_.number, numbers.ok() ? numbers->front() : 0);
    // The newest few older generations, which a reader may still be
    // loading, are kept as if superseded now (when they were died with the
    // last writer), of whatever library: after a reindex, the generations
    // before it are what a reader falls back on if the newest is damaged,
    // as they are in the writer that made the reindex (ingest_crash_test
    // tore the one generation a restart had left).
    std::vector<std::pair<Generation, double>> older;
    for (size_t i = 0; numbers.ok() && i < numbers->size() && older.size() + 1 < static_cast<size_t>(options_.keep_generations); ++i) {
      if ((*numbers)[i] >= current_.number) continue;
      absl::StatusOr<Generation> g = ReadGeneration((fs::path(dir_) / GenerationFileName((*numbers)[i])).string());
      if (g.ok()) older.push_back({*std::move(g), 0.0});
    }
    kept_.assign(older.rbegin(), older.rend());
    kept_.push_back({current_, SteadySeconds()});
  }
  return DeleteUnusedFiles();
}

absl::Status IndexWriter::RebuildLive() {
  live_.clear();
  for (int s = 0; s < current_.num_shards(); ++s) {
    for (const SegmentRef& ref : current_.shards[s]) {
      absl::StatusOr<std::shared_ptr<const ShardIndex>> segment =
          cache_.Get(dir_, ref, s, current_.num_shards(), *library_);
      if (!segment.ok()) return segment.status();
      for (const EncodedMotion& m : (*segment)->motions) {
        if (!std::binary_search(ref.deleted.begin(), ref.deleted.end(), m.info.id)) live_[m.info.id] = ref.file;
      }
    }
  }
  return absl::OkStatus();
}

std::shared_ptr<const PatternLibrary> IndexWriter::library() const {
  absl::MutexLock lock(&mu_);
  return library_;
}

Generation IndexWriter::current() const {
  absl::MutexLock lock(&mu_);
  return current_;
}

std::vector<std::string> IndexWriter::LiveIds() const {
  absl::MutexLock lock(&mu_);
  std::vector<std::string> ids;
  ids.reserve(live_.size());
  for (const auto& [id, file] : live_) ids.push_back(id);
  return ids;
}

Generation IndexWriter::NextGeneration() const {
  absl::MutexLock lock(&mu_);
  Generation next = current_;
  next.number = highest_number_ + 1;
  return next;
}

absl::StatusOr<SegmentRef> IndexWriter::WriteSegment(int64_t number, int shard, std::vector<EncodedMotion> motions) {
  ShardIndex segment;
  segment.library_id = library_->id();
  segment.shard = shard;
  segment.num_shards = static_cast<int>(current().shards.size());
  segment.motions = std::move(motions);
  return WriteSegmentFile(dir_, number, std::move(segment));
}

void IndexWriter::Tombstone(const std::string& id, Generation* g) const {
  const std::string& file = live_.at(id);
  for (std::vector<SegmentRef>& shard : g->shards) {
    for (SegmentRef& s : shard) {
      if (s.file != file) continue;
      s.deleted.insert(std::lower_bound(s.deleted.begin(), s.deleted.end(), id), id);
      return;
    }
  }
}

absl::StatusOr<int64_t> IndexWriter::Commit(Generation next, std::shared_ptr<const PatternLibrary> library) {
  if (absl::Status st = WriteGeneration(dir_, next); !st.ok()) return st;
  absl::MutexLock lock(&mu_);
  if (library != nullptr) library_ = std::move(library);
  kept_.back().second = SteadySeconds();
  kept_.push_back({next, SteadySeconds()});
  highest_number_ = next.number;
  current_ = std::move(next);
  // Every segment of the new generation was just written or is cached.
  if (absl::Status st = RebuildLive(); !st.ok()) return st;
  return current_.number;
}

absl::Status IndexWriter::DeleteUnusedFiles() {
  std::vector<Generation> kept;
  {
    absl::MutexLock lock(&mu_);
    const double now = SteadySeconds();
    // The newest keep_generations stay, and any superseded less than keep_seconds ago.
    std::vector<std::pair<Generation, double>> still;
    for (size_t i = 0; i < kept_.size(); ++i) {
      const bool recent_enough = i + options_.keep_generations >= kept_.size();
      if (recent_enough || now - kept_[i].second < options_.keep_seconds) still.push_back(kept_[i]);
    }
    kept_ = std::move(still);
    for (const auto& [g, since] : kept_) kept.push_back(g);
  }
  cache_.Retain(kept);
  // A take's source is needed while any kept generation holds it live. A
  // segment's tombstones only grow, so the oldest kept generation naming a
  // segment has the fewest: that one decides for the segment.
  std::map<std::string, std::pair<int, SegmentRef>> segments;
  for (const Generation& g : kept) {
    // A generation before a reindex: its segments are of the old library,
    // and its live takes' sources are those of the reindexed takes, less the
    // ones deleted since (only a reader of that generation would miss them).
    if (g.library_id != library_->id()) continue;
    for (int s = 0; s < g.num_shards(); ++s) {
      for (const SegmentRef& ref : g.shards[s]) segments.emplace(ref.file, std::pair{s, ref});
    }
  }
  std::set<std::string> live_sources;
  for (const auto& [file, at] : segments) {
    const auto& [shard, ref] = at;
    absl::StatusOr<std::shared_ptr<const ShardIndex>> segment =
        cache_.Get(dir_, ref, shard, kept.back().num_shards(), *library_);
    if (!segment.ok()) continue;  // a damaged file of an older generation: nothing to keep for it
    for (const EncodedMotion& m : (*segment)->motions) {
      if (!std::binary_search(ref.deleted.begin(), ref.deleted.end(), m.info.id)) live_sources.insert(m.info.source_path);
    }
  }
  return RemoveUnreferencedFiles(dir_, kept, live_sources);
}

absl::StatusOr<CommitResult> IndexWriter::Add(std::vector<NewTake> takes) {
  if (takes.empty()) return absl::InvalidArgumentError("no takes to add");
  std::vector<std::string> errors;
  std::set<std::string> ids;
  for (const NewTake& t : takes) {
    if (absl::Status st = ValidateTakeId(t.id); !st.ok()) errors.push_back(std::string(st.message()));
    if (!ids.insert(t.id).second) errors.push_back(absl::StrCat("take id '", t.id, "' is given twice in the batch"));
  }
  std::vector<EncodedTake> encoded(takes.size());
  const auto encode = [&](const PatternLibrary& library) {
    ParallelFor(static_cast<int64_t>(takes.size()), options_.threads,
                [&](int64_t i) { encoded[i] = EncodeTake(takes[i], library, options_); });
  };
  std::shared_ptr<const PatternLibrary> library = this->library();
  if (errors.empty()) {
    encode(*library);
    for (size_t i = 0; i < takes.size(); ++i) {
      if (!encoded[i].status.ok()) errors.push_back(absl::StrCat(takes[i].id, ": ", encoded[i].status.message()));
    }
  }
  if (!errors.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("the batch of ", takes.size(),
                                                   " takes was refused, nothing of it added:\n  ",
                                                   absl::StrJoin(errors, "\n  ")));
  }

  std::lock_guard<std::mutex> commit(commit_mu_);
  // A reindex committed while the batch was encoded: encode it again
  // against the new library (the takes imported once already, so they do again).
  if (library_ != library) {
    encode(*library_);
    for (size_t i = 0; i < takes.size(); ++i) {
      if (!encoded[i].status.ok()) return encoded[i].status;
    }
  }
  Generation next = NextGeneration();
  const fs::path sources = SourcesFolder(dir_);
  if (absl::Status st = CreateFolderDurably(sources.string()); !st.ok()) return st;
  CommitResult result;
  std::vector<std::vector<EncodedMotion>> per_shard(next.num_shards());
  for (size_t i = 0; i < takes.size(); ++i) {
    // Content-addressed, so a take sent twice is stored once.
    const fs::path folder = sources / ContentHash(absl::StrCat(takes[i].content, "\n--asf--\n", takes[i].asf_content));
    if (absl::Status st = CreateFolderDurably(folder.string()); !st.ok()) return st;
    const fs::path file = folder / SourceFileName(takes[i].file_name);
    if (absl::Status st = WriteFileAtomically(file.string(), takes[i].content); !st.ok()) return st;
    if (!takes[i].asf_content.empty()) {
      const fs::path asf = folder / (file.stem().string() + ".asf");
      if (absl::Status st = WriteFileAtomically(asf.string(), takes[i].asf_content); !st.ok()) return st;
    }
    EncodedMotion& m = encoded[i].motion;
    m.info.source_path = file.string();
    TakeAdded added;
    added.id = m.info.id;
    added.shard = ShardOf(m.info.id, next.num_shards());
    {
      absl::MutexLock lock(&mu_);
      added.replaced = live_.count(m.info.id) > 0;
      if (added.replaced) Tombstone(m.info.id, &next);
    }
    added.frames = m.info.num_frames;
    added.seconds = m.info.fps > 0 ? m.info.num_frames / m.info.fps : 0;
    added.fit = encoded[i].fit;
    next.drift.Add(encoded[i].fit);
    result.added.push_back(added);
    per_shard[added.shard].push_back(std::move(m));
  }
  for (int s = 0; s < next.num_shards(); ++s) {
    if (per_shard[s].empty()) continue;
    absl::StatusOr<SegmentRef> ref = WriteSegment(next.number, s, std::move(per_shard[s]));
    if (!ref.ok()) return ref.status();
    next.shards[s].push_back(*std::move(ref));
  }
  absl::StatusOr<int64_t> number = Commit(std::move(next));
  if (!number.ok()) return number.status();
  result.generation = *number;
  if (absl::Status st = DeleteUnusedFiles(); !st.ok()) return st;
  return result;
}

absl::StatusOr<CommitResult> IndexWriter::Remove(const std::vector<std::string>& ids) {
  if (ids.empty()) return absl::InvalidArgumentError("no take ids to remove");
  std::lock_guard<std::mutex> commit(commit_mu_);
  Generation next = NextGeneration();
  CommitResult result;
  std::vector<std::string> missing;
  {
    absl::MutexLock lock(&mu_);
    std::set<std::string> seen;
    for (const std::string& id : ids) {
      if (!seen.insert(id).second) continue;
      if (!live_.count(id)) {
        missing.push_back(id);
        continue;
      }
      Tombstone(id, &next);
      result.removed.push_back(id);
    }
  }
  if (!missing.empty()) {
    return absl::NotFoundError(absl::StrCat("no live take ", absl::StrJoin(missing, ", "), "; nothing was removed"));
  }
  absl::StatusOr<int64_t> number = Commit(std::move(next));
  if (!number.ok()) return number.status();
  result.generation = *number;
  if (absl::Status st = DeleteUnusedFiles(); !st.ok()) return st;
  return result;
}

absl::Status IndexWriter::MergeShard(int shard) {
  Generation next = NextGeneration();
  std::vector<SegmentRef>& segments = next.shards[shard];
  // The smallest segments go together, down to half the limit, as a tiered
  // merge does: large segments are rewritten rarely.
  std::vector<size_t> order(segments.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return segments[a].bytes < segments[b].bytes; });
  const size_t take = std::max<size_t>(2, segments.size() - options_.max_segments_per_shard / 2 + 1);
  std::set<size_t> chosen(order.begin(), order.begin() + std::min(take, order.size()));
  std::vector<EncodedMotion> motions;
  for (size_t i : chosen) {
    absl::StatusOr<std::shared_ptr<const ShardIndex>> segment =
        cache_.Get(dir_, segments[i], shard, next.num_shards(), *library_);
    if (!segment.ok()) return segment.status();
    for (const EncodedMotion& m : (*segment)->motions) {
      if (!std::binary_search(segments[i].deleted.begin(), segments[i].deleted.end(), m.info.id)) motions.push_back(m);
    }
  }
  std::vector<SegmentRef> kept_segments;
  for (size_t i = 0; i < segments.size(); ++i) {
    if (!chosen.count(i)) kept_segments.push_back(segments[i]);
  }
  if (!motions.empty()) {
    absl::StatusOr<SegmentRef> merged = WriteSegment(next.number, shard, std::move(motions));
    if (!merged.ok()) return merged.status();
    kept_segments.push_back(*std::move(merged));
  }
  segments = std::move(kept_segments);
  absl::StatusOr<int64_t> number = Commit(std::move(next));
  if (!number.ok()) return number.status();
  return DeleteUnusedFiles();
}

absl::StatusOr<int> IndexWriter::MergeIfNeeded() {
  int merges = 0;
  for (int s = 0; s < static_cast<int>(current().shards.size()); ++s) {
    std::lock_guard<std::mutex> commit(commit_mu_);
    if (static_cast<int>(current().shards[s].size()) <= options_.max_segments_per_shard) continue;
    if (absl::Status st = MergeShard(s); !st.ok()) return st;
    ++merges;
  }
  return merges;
}

absl::StatusOr<std::vector<EncodedMotion>> IndexWriter::LiveMotions(const Generation& g,
                                                                     const PatternLibrary& library) {
  std::vector<EncodedMotion> motions;
  for (int s = 0; s < g.num_shards(); ++s) {
    absl::StatusOr<ShardIndex> shard = LiveShard(dir_, g, s, library, &cache_);
    if (!shard.ok()) return shard.status();
    for (EncodedMotion& m : shard->motions) motions.push_back(std::move(m));
  }
  std::sort(motions.begin(), motions.end(),
            [](const EncodedMotion& a, const EncodedMotion& b) { return a.info.id < b.info.id; });
  return motions;
}

namespace {

// The stored takes read again from their source files, each keeping what
// the index knows of it (id, metadata, the source path as stored). An error
// names the take and its file, and says when the file no longer holds the
// take that was indexed.
class StoredTakeSource : public TakeSource {
 public:
  StoredTakeSource(const std::vector<EncodedMotion>& motions, const WriterOptions& options)
      : motions_(motions), options_(options) {}
  int64_t size() const override { return static_cast<int64_t>(motions_.size()); }
  std::string id(int64_t i) const override { return motions_[i].info.id; }
  ImportedTake Import(int64_t i, const IndexParams& params) const override {
    const MotionInfo& stored = motions_[i].info;
    ImportedTake take = ImportTake(stored.source_path, stored.id, params, options_.rig_maps, options_.limits);
    if (take.status.ok() && (take.info.num_frames != stored.num_frames || take.info.fps != stored.fps)) {
      take.status = absl::FailedPreconditionError(
          absl::StrCat(stored.source_path, ": has ", take.info.num_frames, " frames at ", take.info.fps,
                       " fps, but the take indexed from it had ", stored.num_frames, " at ", stored.fps));
    }
    if (!take.status.ok()) {
      take.status = absl::FailedPreconditionError(absl::StrCat(stored.id, ": ", take.status.message()));
    }
    take.info = stored;
    return take;
  }

 private:
  const std::vector<EncodedMotion>& motions_;
  const WriterOptions& options_;
};

absl::Status FirstErrors(const std::vector<absl::Status>& statuses) {
  std::vector<std::string> errors;
  for (const absl::Status& st : statuses) {
    if (!st.ok()) errors.push_back(std::string(st.message()));
  }
  if (errors.empty()) return absl::OkStatus();
  return absl::FailedPreconditionError(absl::StrCat(
      "reindex reads every live take from its source file; ", errors.size(),
      " could not be read, so nothing changed (restore the files, or remove those takes first):\n  ",
      absl::StrJoin(errors, "\n  ")));
}

// Before the library's fit, which takes a while: every source file is there.
absl::Status SourcesExist(const std::vector<EncodedMotion>& motions) {
  std::vector<absl::Status> missing;
  for (const EncodedMotion& m : motions) {
    std::error_code ec;
    if (!fs::is_regular_file(m.info.source_path, ec)) {
      missing.push_back(absl::NotFoundError(absl::StrCat(m.info.id, ": ", m.info.source_path, ": no such file")));
    }
  }
  return FirstErrors(missing);
}

}  // namespace

absl::StatusOr<ReindexResult> IndexWriter::Reindex(const ProgressFn& progress) {
  std::unique_lock<std::mutex> one(reindex_mu_, std::try_to_lock);
  if (!one.owns_lock()) return absl::FailedPreconditionError(absl::StrCat(dir_, ": a reindex is already running"));
  const auto start = std::chrono::steady_clock::now();
  ReindexResult result;
  // The live takes now; adds and removes go on while the library is built
  // (only reindex_mu_ is held, and no commit changes library_ but this one).
  const Generation before = current();
  const std::shared_ptr<const PatternLibrary> old_library = library();
  result.old_library_id = old_library->id();
  result.fit_before = before.library_fit;
  result.fit_before.Add(before.drift);
  absl::StatusOr<std::vector<EncodedMotion>> stored = LiveMotions(before, *old_library);
  if (!stored.ok()) return stored.status();
  if (stored->empty()) return absl::FailedPreconditionError(absl::StrCat(dir_, ": no live take to build a library from"));
  const IndexParams& params = old_library->params();
  if (absl::Status st = SourcesExist(*stored); !st.ok()) return st;
  // Fitted on a bounded sample of the live takes, as a build is, the rest
  // streamed past it: the memory of the sample, not of the repository.
  std::vector<absl::Status> import_errors(stored->size());
  absl::StatusOr<SourceEncoding> built =
      FitSampleAndEncode(StoredTakeSource(*stored, options_), params, options_.threads, progress,
                         [&](int64_t i, ImportedTake* take) { import_errors[i] = take->status; });
  if (!built.ok()) return built.status();
  if (absl::Status st = FirstErrors(import_errors); !st.ok()) return st;
  auto library = std::make_shared<const PatternLibrary>(*std::move(built->library));
  result.library = built->stats;

  std::lock_guard<std::mutex> commit(commit_mu_);
  // Catch up: a take live now is the rebuilt one if it is as it was, else
  // (added or replaced since) it is read and encoded now.
  absl::StatusOr<std::vector<EncodedMotion>> now = LiveMotions(current(), *old_library);
  if (!now.ok()) return now.status();
  std::map<std::string, size_t> rebuilt;
  for (size_t i = 0; i < stored->size(); ++i) rebuilt[(*stored)[i].info.id] = i;
  std::vector<EncodedMotion> motions, changed;
  for (EncodedMotion& m : *now) {
    const auto it = rebuilt.find(m.info.id);
    if (it != rebuilt.end() && (*stored)[it->second].info == m.info) {
      motions.push_back(*std::move(built->motions[it->second]));
      result.fit.Add(built->fits[it->second]);
    } else {
      changed.push_back(std::move(m));
    }
  }
  const StoredTakeSource late_source(changed, options_);
  std::vector<ImportedTake> late(changed.size());
  ParallelFor(late_source.size(), options_.threads, [&](int64_t i) { late[i] = late_source.Import(i, params); });
  std::vector<absl::Status> late_errors;
  for (const ImportedTake& t : late) late_errors.push_back(t.status);
  if (absl::Status st = FirstErrors(late_errors); !st.ok()) return st;
  Generation next = NextGeneration();
  next.library_id = library->id();
  next.library_file = absl::StrFormat("library-%012d.msl", next.number);
  // How well the library fits the takes it was fitted and streamed on: every take live when it began.
  next.library_fit = {};
  for (const DriftStats& fit : built->fits) next.library_fit.Add(fit);
  next.drift = {};
  for (const ImportedTake& t : late) {
    DriftStats fit;
    absl::StatusOr<EncodedMotion> m = EncodeFeatures(t.features, t.info, *library, nullptr, nullptr, &fit);
    if (!m.ok()) return m.status();
    fit.takes = 1;
    next.drift.Add(fit);
    motions.push_back(*std::move(m));
  }
  result.takes = static_cast<int64_t>(motions.size());
  result.caught_up = static_cast<int64_t>(late.size());
  result.fit.Add(next.drift);

  if (absl::Status st = library->Save((fs::path(dir_) / next.library_file).string()); !st.ok()) return st;
  std::vector<ShardIndex> shards = SplitIntoShards(std::move(motions), next.num_shards(), library->id());
  for (ShardIndex& shard : shards) {
    const int s = shard.shard;
    next.shards[s].clear();
    if (shard.motions.empty()) continue;
    absl::StatusOr<SegmentRef> ref = WriteSegmentFile(dir_, next.number, std::move(shard));
    if (!ref.ok()) return ref.status();
    next.shards[s].push_back(*std::move(ref));
  }
  absl::StatusOr<int64_t> number = Commit(std::move(next), library);
  if (!number.ok()) return number.status();
  result.generation = *number;
  result.library_id = library->id();
  if (absl::Status st = DeleteUnusedFiles(); !st.ok()) return st;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace motionsearch
