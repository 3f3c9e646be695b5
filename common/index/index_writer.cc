#include "common/index/index_writer.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/import/import.h"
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
  auto writer = std::unique_ptr<IndexWriter>(new IndexWriter(dir, std::move(options), *std::move(lock)));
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
    // last writer).
    std::vector<std::pair<Generation, double>> older;
    for (size_t i = 0; numbers.ok() && i < numbers->size() && older.size() + 1 < static_cast<size_t>(options_.keep_generations); ++i) {
      if ((*numbers)[i] >= current_.number) continue;
      absl::StatusOr<Generation> g = ReadGeneration((fs::path(dir_) / GenerationFileName((*numbers)[i])).string());
      if (g.ok() && g->library_id == current_.library_id) older.push_back({*std::move(g), 0.0});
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

absl::StatusOr<int64_t> IndexWriter::Commit(Generation next) {
  if (absl::Status st = WriteGeneration(dir_, next); !st.ok()) return st;
  absl::MutexLock lock(&mu_);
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
  if (errors.empty()) {
    ParallelFor(static_cast<int64_t>(takes.size()), options_.threads,
                [&](int64_t i) { encoded[i] = EncodeTake(takes[i], *library_, options_); });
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
  Generation next = NextGeneration();
  const fs::path sources = fs::absolute(fs::path(dir_) / kSourcesFolder);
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

}  // namespace motionsearch
