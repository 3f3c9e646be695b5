#include "common/index/generations.h"

#include <algorithm>
#include <filesystem>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/match.h"
#include "common/storage/record_file.h"
#include "common/util/files.h"

namespace motionsearch {
namespace fs = std::filesystem;
namespace {

constexpr char kGenerationKind[] = "generation";
constexpr char kGenerationPrefix[] = "generation-";
constexpr char kGenerationSuffix[] = ".msg";
constexpr size_t kMaxName = 256;
constexpr size_t kMaxId = 4096;
constexpr uint64_t kMaxShards = 4096;
constexpr uint64_t kMaxSegments = 100'000;
constexpr uint64_t kMaxCount = 100'000'000;
constexpr int64_t kMaxSegmentBytes = int64_t{4} << 30;

// A file name the generation may point at: one plain name inside the folder.
bool IsPlainFileName(const std::string& name) {
  return !name.empty() && name.size() <= kMaxName && name != "." && name != ".." &&
         name.find('/') == std::string::npos && name.find('\\') == std::string::npos &&
         name.find('\0') == std::string::npos;
}

void WriteDrift(const DriftStats& d, ByteWriter* w) {
  w->Varint(static_cast<uint64_t>(d.takes));
  w->Varint(static_cast<uint64_t>(d.segments));
  w->F64(d.sum_fit);
  w->Varint(static_cast<uint64_t>(d.outliers));
}

bool ReadDrift(ByteReader* r, DriftStats* d) {
  uint64_t takes = 0, segments = 0, outliers = 0;
  if (!r->Varint(&takes, "drift takes") || !r->Varint(&segments, "drift segments") ||
      !r->F64(&d->sum_fit, "drift sum") || !r->Varint(&outliers, "drift outliers")) {
    return false;
  }
  if (takes > kMaxCount || segments > uint64_t{1} << 40 || outliers > segments || !(d->sum_fit >= 0)) {
    return r->Fail("drift figures out of range");
  }
  d->takes = static_cast<int64_t>(takes);
  d->segments = static_cast<int64_t>(segments);
  d->outliers = static_cast<int64_t>(outliers);
  return true;
}

void WriteSegment(const SegmentRef& s, ByteWriter* w) {
  w->String(s.file);
  w->String(s.content_hash);
  w->U64(static_cast<uint64_t>(s.bytes));
  w->Varint(static_cast<uint64_t>(s.motions));
  w->Varint(s.deleted.size());
  for (const std::string& id : s.deleted) w->String(id);
}

bool ReadSegment(ByteReader* r, SegmentRef* s) {
  uint64_t bytes = 0, motions = 0, deleted = 0;
  if (!r->String(&s->file, "segment file", kMaxName) || !r->String(&s->content_hash, "segment hash", 64) ||
      !r->U64(&bytes, "segment size") || !r->Varint(&motions, "segment motions") ||
      !r->Varint(&deleted, "tombstone count")) {
    return false;
  }
  if (!IsPlainFileName(s->file)) return r->Fail(absl::StrCat("segment file name '", s->file, "' is not a plain name"));
  if (s->content_hash.size() != 32) return r->Fail(absl::StrCat("segment ", s->file, ": a hash of 32 hex digits"));
  if (bytes > static_cast<uint64_t>(kMaxSegmentBytes) || motions > kMaxCount || deleted > motions) {
    return r->Fail(absl::StrCat("segment ", s->file, ": sizes out of range"));
  }
  s->bytes = static_cast<int64_t>(bytes);
  s->motions = static_cast<int>(motions);
  s->deleted.resize(deleted);
  for (std::string& id : s->deleted) {
    if (!r->String(&id, "tombstone", kMaxId)) return false;
  }
  if (!std::is_sorted(s->deleted.begin(), s->deleted.end()) ||
      std::adjacent_find(s->deleted.begin(), s->deleted.end()) != s->deleted.end()) {
    return r->Fail(absl::StrCat("segment ", s->file, ": tombstones not sorted and unique"));
  }
  return true;
}

}  // namespace

int64_t Generation::live_motions() const {
  int64_t n = 0;
  for (const std::vector<SegmentRef>& shard : shards) {
    for (const SegmentRef& s : shard) n += s.live();
  }
  return n;
}

std::string GenerationFileName(int64_t number) {
  return absl::StrFormat("%s%012d%s", kGenerationPrefix, number, kGenerationSuffix);
}

std::optional<int64_t> GenerationNumberOf(const std::string& file_name) {
  const std::string prefix = kGenerationPrefix, suffix = kGenerationSuffix;
  if (file_name.size() != prefix.size() + 12 + suffix.size() || file_name.rfind(prefix, 0) != 0 ||
      file_name.compare(file_name.size() - suffix.size(), suffix.size(), suffix) != 0) {
    return std::nullopt;
  }
  int64_t n = 0;
  for (size_t i = prefix.size(); i < prefix.size() + 12; ++i) {
    if (file_name[i] < '0' || file_name[i] > '9') return std::nullopt;
    n = n * 10 + (file_name[i] - '0');
  }
  if (n < 1) return std::nullopt;
  return n;
}

std::string SegmentFileName(int64_t number, int shard) { return absl::StrFormat("seg-%012d-%04d.mss", number, shard); }

absl::StatusOr<SegmentRef> WriteSegmentFile(const std::string& dir, int64_t number, ShardIndex segment) {
  std::sort(segment.motions.begin(), segment.motions.end(),
            [](const EncodedMotion& a, const EncodedMotion& b) { return a.info.id < b.info.id; });
  const std::string bytes = SerializeShard(segment);
  SegmentRef ref;
  ref.file = SegmentFileName(number, segment.shard);
  ref.content_hash = ContentHash(bytes);
  ref.bytes = static_cast<int64_t>(bytes.size());
  ref.motions = static_cast<int>(segment.motions.size());
  if (absl::Status st = WriteFileAtomically((fs::path(dir) / ref.file).string(), bytes); !st.ok()) return st;
  return ref;
}

absl::Status WriteGeneration(const std::string& dir, const Generation& g) {
  ByteWriter w;
  w.Varint(static_cast<uint64_t>(g.number));
  w.String(g.library_file);
  w.String(g.library_id);
  WriteDrift(g.drift, &w);
  w.Varint(g.skipped.size());
  for (const std::string& s : g.skipped) w.String(s);
  w.Varint(g.shards.size());
  for (const std::vector<SegmentRef>& shard : g.shards) {
    w.Varint(shard.size());
    for (const SegmentRef& s : shard) WriteSegment(s, &w);
  }
  RecordFile file;
  file.kind = kGenerationKind;
  file.sections.push_back({"generation", w.Take()});
  // A section of its own, so that generations written before it still read.
  ByteWriter fit;
  WriteDrift(g.library_fit, &fit);
  file.sections.push_back({"library_fit", fit.Take()});
  return WriteRecordFile((fs::path(dir) / GenerationFileName(g.number)).string(), file);
}

absl::StatusOr<Generation> ReadGeneration(const std::string& path) {
  absl::StatusOr<RecordFile> record = ReadRecordFile(path, kGenerationKind);
  if (!record.ok()) return record.status();
  const RecordSection* section = record->Find("generation");
  if (section == nullptr) return absl::DataLossError(absl::StrCat(path, ": no 'generation' section"));
  ByteReader r(section->bytes, absl::StrCat(path, " section 'generation'"));
  Generation g;
  uint64_t number = 0, skipped = 0, shards = 0;
  if (r.Varint(&number, "generation number") && r.String(&g.library_file, "library file", kMaxName) &&
      r.String(&g.library_id, "library id", 64) && ReadDrift(&r, &g.drift) && r.Varint(&skipped, "skipped count")) {
    if (number < 1 || number > uint64_t{1} << 50) r.Fail("generation number out of range");
    if (!IsPlainFileName(g.library_file)) r.Fail(absl::StrCat("library file name '", g.library_file, "' is not a plain name"));
    if (skipped > kMaxCount) r.Fail("skipped count out of range");
  }
  g.skipped.resize(r.status().ok() ? skipped : 0);
  for (std::string& s : g.skipped) r.String(&s, "skipped file", kMaxId);
  if (r.Varint(&shards, "shard count") && (shards < 1 || shards > kMaxShards)) r.Fail("shard count out of range");
  g.shards.resize(r.status().ok() ? shards : 0);
  std::set<std::string> files;
  for (std::vector<SegmentRef>& shard : g.shards) {
    uint64_t n = 0;
    if (!r.Varint(&n, "segment count")) break;
    if (n > kMaxSegments) {
      r.Fail("segment count out of range");
      break;
    }
    shard.resize(n);
    for (SegmentRef& s : shard) {
      if (!ReadSegment(&r, &s)) break;
      if (!files.insert(s.file).second) r.Fail(absl::StrCat("segment ", s.file, " named twice"));
    }
  }
  if (r.status().ok() && !r.AtEnd()) r.Fail("bytes after the last shard");
  if (!r.status().ok()) return r.status();
  if (const RecordSection* fit = record->Find("library_fit")) {
    ByteReader f(fit->bytes, absl::StrCat(path, " section 'library_fit'"));
    if (ReadDrift(&f, &g.library_fit) && !f.AtEnd()) f.Fail("bytes after the library's fit");
    if (!f.status().ok()) return f.status();
  }
  g.number = static_cast<int64_t>(number);
  if (const std::optional<int64_t> named = GenerationNumberOf(fs::path(path).filename().string());
      named && *named != g.number) {
    return absl::DataLossError(absl::StrCat(path, ": holds generation ", g.number, ", not the one its name says"));
  }
  return g;
}

absl::StatusOr<std::vector<int64_t>> ListGenerations(const std::string& dir) {
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) return absl::NotFoundError(absl::StrCat(dir, ": cannot read the folder: ", ec.message()));
  std::vector<int64_t> numbers;
  for (const fs::directory_entry& e : it) {
    if (std::optional<int64_t> n = GenerationNumberOf(e.path().filename().string())) numbers.push_back(*n);
  }
  if (numbers.empty()) {
    if (fs::exists(fs::path(dir) / "manifest.json")) {
      return absl::NotFoundError(absl::StrCat(dir, " holds an index written by an older motion-search (manifest.json, "
                                              "no generation files); rebuild it with `motionsearch index`"));
    }
    return absl::NotFoundError(absl::StrCat(dir, " is not a motion-search index (no generation files)"));
  }
  std::sort(numbers.rbegin(), numbers.rend());
  return numbers;
}

absl::StatusOr<std::shared_ptr<const ShardIndex>> SegmentCache::Get(const std::string& dir, const SegmentRef& ref,
                                                                    int shard, int num_shards,
                                                                    const PatternLibrary& library) {
  const std::string key = absl::StrCat(ref.file, "@", library.id());
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (auto it = segments_.find(key); it != segments_.end()) return it->second;
  }
  const std::string path = (fs::path(dir) / ref.file).string();
  absl::StatusOr<std::string> bytes = ReadFileToString(path, kMaxSegmentBytes, "");
  if (!bytes.ok()) return bytes.status();
  if (static_cast<int64_t>(bytes->size()) != ref.bytes || ContentHash(*bytes) != ref.content_hash) {
    return absl::DataLossError(absl::StrCat(path, ": ", bytes->size(), " bytes that do not hash to what the generation "
                                            "recorded (", ref.bytes, " bytes, ", ref.content_hash, ")"));
  }
  absl::StatusOr<ShardIndex> parsed = ParseShard(*bytes, path, library.id());
  if (!parsed.ok()) return parsed.status();
  if (parsed->shard != shard || parsed->num_shards != num_shards ||
      static_cast<int>(parsed->motions.size()) != ref.motions) {
    return absl::DataLossError(absl::StrCat(path, ": holds ", parsed->motions.size(), " motions of shard ",
                                            parsed->shard, " of ", parsed->num_shards, ", but the generation lists ",
                                            ref.motions, " of shard ", shard, " of ", num_shards));
  }
  for (const EncodedMotion& m : parsed->motions) {
    if (absl::Status st = CheckMotionPatterns(m, library); !st.ok()) {
      return absl::DataLossError(absl::StrCat(path, ": ", st.message()));
    }
  }
  auto segment = std::make_shared<const ShardIndex>(*std::move(parsed));
  std::lock_guard<std::mutex> lock(mu_);
  segments_.emplace(key, segment);
  return segment;
}

void SegmentCache::Retain(const std::vector<Generation>& generations) {
  std::set<std::string> named;
  for (const Generation& g : generations) {
    for (const std::vector<SegmentRef>& shard : g.shards) {
      for (const SegmentRef& s : shard) named.insert(absl::StrCat(s.file, "@", g.library_id));
    }
  }
  std::lock_guard<std::mutex> lock(mu_);
  for (auto it = segments_.begin(); it != segments_.end();) {
    it = named.count(it->first) ? std::next(it) : segments_.erase(it);
  }
}

size_t SegmentCache::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return segments_.size();
}

absl::StatusOr<ShardIndex> LiveShard(const std::string& dir, const Generation& g, int shard,
                                     const PatternLibrary& library, SegmentCache* cache) {
  SegmentCache local;
  SegmentCache* segments = cache != nullptr ? cache : &local;
  ShardIndex out;
  out.library_id = library.id();
  out.shard = shard;
  out.num_shards = g.num_shards();
  for (const SegmentRef& ref : g.shards[shard]) {
    absl::StatusOr<std::shared_ptr<const ShardIndex>> segment = segments->Get(dir, ref, shard, g.num_shards(), library);
    if (!segment.ok()) return segment.status();
    for (const EncodedMotion& m : (*segment)->motions) {
      if (!std::binary_search(ref.deleted.begin(), ref.deleted.end(), m.info.id)) out.motions.push_back(m);
    }
  }
  std::sort(out.motions.begin(), out.motions.end(),
            [](const EncodedMotion& a, const EncodedMotion& b) { return a.info.id < b.info.id; });
  for (size_t i = 1; i < out.motions.size(); ++i) {
    if (out.motions[i].info.id == out.motions[i - 1].info.id) {
      return absl::DataLossError(absl::StrCat(dir, ": generation ", g.number, " has take '", out.motions[i].info.id,
                                              "' live in two segments of shard ", shard));
    }
  }
  return out;
}

namespace {

absl::StatusOr<LoadedGeneration> LoadGeneration(const std::string& dir, int64_t number, const LoadOptions& options) {
  LoadedGeneration out;
  absl::StatusOr<Generation> g = ReadGeneration((fs::path(dir) / GenerationFileName(number)).string());
  if (!g.ok()) return g.status();
  out.manifest = *std::move(g);
  if (options.only_shard && (*options.only_shard < 0 || *options.only_shard >= out.manifest.num_shards())) {
    return absl::InvalidArgumentError(absl::StrCat("shard ", *options.only_shard, ": the index in ", dir,
                                                   " has shards 0 to ", out.manifest.num_shards() - 1));
  }
  if (options.library != nullptr && options.library->id() == out.manifest.library_id) {
    out.library = options.library;
  } else {
    const std::string path = (fs::path(dir) / out.manifest.library_file).string();
    absl::StatusOr<PatternLibrary> library = PatternLibrary::Load(path);
    if (!library.ok()) return library.status();
    if (library->id() != out.manifest.library_id) {
      return absl::DataLossError(absl::StrCat(dir, ": generation ", number, " names library ",
                                              out.manifest.library_id, " but ", path, " is ", library->id()));
    }
    out.library = std::make_shared<const PatternLibrary>(*std::move(library));
  }
  for (int s = 0; s < out.manifest.num_shards(); ++s) {
    if (options.only_shard && s != *options.only_shard) continue;
    absl::StatusOr<ShardIndex> shard = LiveShard(dir, out.manifest, s, *out.library, options.cache);
    if (!shard.ok()) return shard.status();
    out.shards.push_back(*std::move(shard));
  }
  return out;
}

}  // namespace

absl::StatusOr<LoadedGeneration> LoadNewestGeneration(const std::string& dir, const LoadOptions& options) {
  absl::StatusOr<std::vector<int64_t>> numbers = ListGenerations(dir);
  if (!numbers.ok()) return numbers.status();
  std::vector<std::string> failures;
  for (int64_t n : *numbers) {
    if (n <= options.newer_than) break;
    absl::StatusOr<LoadedGeneration> loaded = LoadGeneration(dir, n, options);
    // A shard number out of range is the caller's mistake, not a damaged commit.
    if (loaded.status().code() == absl::StatusCode::kInvalidArgument) return loaded.status();
    if (loaded.ok()) {
      loaded->passed_over = std::move(failures);
      return loaded;
    }
    failures.push_back(absl::StrCat("generation ", n, ": ", loaded.status().message()));
  }
  if (failures.empty()) {
    return absl::NotFoundError(absl::StrCat(dir, ": no generation newer than ", options.newer_than));
  }
  return absl::DataLossError(absl::StrCat(dir, ": no generation loads:\n  ", absl::StrJoin(failures, "\n  ")));
}

std::string SourcesFolder(const std::string& dir) {
  return (fs::absolute(dir) / kSourcesFolder).lexically_normal().string();
}

absl::Status RemoveUnreferencedFiles(const std::string& dir, const std::vector<Generation>& kept,
                                     const std::set<std::string>& live_sources) {
  std::set<std::string> named;
  for (const Generation& g : kept) {
    named.insert(GenerationFileName(g.number));
    named.insert(g.library_file);
    for (const std::vector<SegmentRef>& shard : g.shards) {
      for (const SegmentRef& s : shard) named.insert(s.file);
    }
  }
  const auto ours = [](const std::string& name) {
    const auto ends = [&](absl::string_view suffix) { return absl::EndsWith(name, suffix); };
    return GenerationNumberOf(name).has_value() || (name.rfind("seg-", 0) == 0 && ends(".mss")) ||
           (name.rfind("library", 0) == 0 && ends(".msl")) || name.find(".tmp.") != std::string::npos;
  };
  std::error_code ec;
  std::vector<fs::path> doomed;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && ours(name) && !named.count(name)) doomed.push_back(e.path());
  }
  if (ec) return absl::InternalError(absl::StrCat(dir, ": cannot list the folder: ", ec.message()));
  // A take's sources are a folder of their own under sources/.
  const fs::path sources = SourcesFolder(dir);
  for (const fs::directory_entry& take : fs::directory_iterator(sources, ec)) {
    bool live = false;
    for (const fs::directory_entry& f : fs::directory_iterator(take.path(), ec)) {
      live = live || live_sources.count(f.path().string()) > 0;
    }
    if (!live) doomed.push_back(take.path());
  }
  for (const fs::path& p : doomed) {
    fs::remove_all(p, ec);
    if (ec) return absl::InternalError(absl::StrCat(p.string(), ": cannot remove: ", ec.message()));
  }
  return absl::OkStatus();
}

}  // namespace motionsearch
