#include "common/index/shard_index.h"

#include <xxhash.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/storage/record_file.h"

namespace motionsearch {
namespace {

constexpr char kShardKind[] = "shard";
constexpr uint64_t kMaxMotions = 100'000'000;
constexpr uint64_t kMaxEntries = 1'000'000'000;
constexpr size_t kMaxString = 4096;

void WriteMotion(const EncodedMotion& m, ByteWriter* w) {
  w->String(m.info.id);
  w->String(m.info.source_path);
  w->F64(m.info.fps);
  w->U32(static_cast<uint32_t>(m.info.num_frames));
  for (const std::vector<PatternEntry>& list : m.lists) {
    w->Varint(list.size());
    int32_t previous_end = 0;
    // Segments follow each other, so begin is almost always the previous end:
    // a delta and a length take a byte or two each.
    for (const PatternEntry& e : list) {
      w->Varint(static_cast<uint64_t>(e.pattern));
      w->Varint(static_cast<uint64_t>(e.begin - previous_end));
      w->Varint(static_cast<uint64_t>(e.end - e.begin));
      previous_end = e.end;
    }
  }
  w->F64(m.features.fps);
  w->Varint(static_cast<uint64_t>(m.features.dims));
  w->Varint(static_cast<uint64_t>(m.features.num_frames()));
  w->Bytes(m.features.codes.data(), m.features.codes.size());
}

// The features after the lists: their rate, values per frame, frame count,
// then the codes. Sizes are checked here; the library's layout, rate and the
// row count the take's frames make at that rate are checked when the shard
// meets its library (CheckMotionPatterns).
bool ReadFeatures(ByteReader* r, EncodedMotion* m) {
  uint64_t dims = 0, frames = 0;
  if (!r->F64(&m->features.fps, "feature rate") || !r->Varint(&dims, "feature dims") ||
      !r->Varint(&frames, "feature frame count")) {
    return false;
  }
  if (dims > kMaxFeatureDims) return r->Fail(absl::StrCat("feature dims ", dims, " above the limit of ", kMaxFeatureDims));
  if ((dims == 0) != (frames == 0)) {
    return r->Fail(absl::StrCat("features of ", frames, " frames with ", dims, " values each"));
  }
  if (frames > kMaxEntries || frames * dims > r->remaining()) {
    return r->Fail(absl::StrCat("features of ", frames, " frames x ", dims, " values beyond the data"));
  }
  m->features.dims = static_cast<int>(dims);
  m->features.codes.resize(frames * dims);
  return r->Bytes(m->features.codes.data(), m->features.codes.size(), "feature codes");
}

bool ReadMotion(ByteReader* r, EncodedMotion* m) {
  uint32_t frames = 0;
  if (!r->String(&m->info.id, "motion id", kMaxString) || !r->String(&m->info.source_path, "source path", kMaxString) ||
      !r->F64(&m->info.fps, "fps") || !r->U32(&frames, "frame count")) {
    return false;
  }
  m->info.num_frames = static_cast<int32_t>(frames);
  for (std::vector<PatternEntry>& list : m->lists) {
    uint64_t n = 0;
    if (!r->Varint(&n, "list length")) return false;
    // Every entry takes at least 3 bytes: a count beyond that is corruption.
    if (n > kMaxEntries || n * 3 > r->remaining()) return r->Fail(absl::StrCat("list length ", n, " beyond the data"));
    list.resize(n);
    int64_t previous_end = 0;
    for (PatternEntry& e : list) {
      uint64_t pattern = 0, gap = 0, length = 0;
      if (!r->Varint(&pattern, "pattern") || !r->Varint(&gap, "segment start") || !r->Varint(&length, "segment length")) {
        return false;
      }
      const int64_t begin = previous_end + static_cast<int64_t>(gap), end = begin + static_cast<int64_t>(length);
      if (pattern > 65535 || end > frames) {
        return r->Fail(absl::StrCat("entry (pattern ", pattern, ", frames ", begin, "-", end, ") out of range"));
      }
      e = {static_cast<int32_t>(pattern), static_cast<int32_t>(begin), static_cast<int32_t>(end)};
      previous_end = end;
    }
  }
  return ReadFeatures(r, m);
}

}  // namespace

int ShardOf(absl::string_view motion_id, int num_shards) {
  return static_cast<int>(XXH64(motion_id.data(), motion_id.size(), 0) % static_cast<uint64_t>(num_shards));
}

std::string SerializeShard(const ShardIndex& shard) {
  ByteWriter meta;
  meta.String(shard.library_id);
  meta.U32(static_cast<uint32_t>(shard.shard));
  meta.U32(static_cast<uint32_t>(shard.num_shards));
  meta.Varint(shard.motions.size());
  ByteWriter motions;
  for (const EncodedMotion& m : shard.motions) WriteMotion(m, &motions);
  RecordFile file;
  file.kind = kShardKind;
  file.sections.push_back({"meta", meta.Take()});
  file.sections.push_back({"motions", motions.Take()});
  return SerializeRecordFile(file);
}

absl::StatusOr<int64_t> SaveShard(const ShardIndex& shard, const std::string& path) {
  const std::string bytes = SerializeShard(shard);
  if (absl::Status st = WriteFileAtomically(path, bytes); !st.ok()) return st;
  return static_cast<int64_t>(bytes.size());
}

namespace {

absl::StatusOr<ShardIndex> ShardFromRecord(const RecordFile& record, const std::string& file,
                                           absl::string_view expected_library_id) {
  const RecordSection* meta = record.Find("meta");
  const RecordSection* motions = record.Find("motions");
  if (meta == nullptr || motions == nullptr) return absl::DataLossError(absl::StrCat(file, ": missing sections"));
  // Version 1 shards have no per-frame features, which searching needs.
  if (record.version < kIndexFormatVersion) {
    return absl::FailedPreconditionError(absl::StrCat(file, ": format version ", record.version,
                                                      " has no per-frame features (version ", kIndexFormatVersion,
                                                      " added them); rebuild the index with this motion-search"));
  }
  ShardIndex shard;
  ByteReader r(meta->bytes, absl::StrCat(file, " section 'meta'"));
  uint32_t index = 0, count = 0;
  uint64_t num_motions = 0;
  if (r.String(&shard.library_id, "library id", kMaxString) && r.U32(&index, "shard number") &&
      r.U32(&count, "shard count") && r.Varint(&num_motions, "motion count")) {
    if (count == 0 || index >= count || num_motions > kMaxMotions) r.Fail("shard numbering out of range");
  }
  if (!r.status().ok()) return r.status();
  if (!expected_library_id.empty() && shard.library_id != expected_library_id) {
    return absl::FailedPreconditionError(absl::StrCat(file, ": encoded with library ", shard.library_id,
                                                      ", but the library loaded is ", expected_library_id,
                                                      "; rebuild the index or load its own library"));
  }
  shard.shard = static_cast<int>(index);
  shard.num_shards = static_cast<int>(count);
  ByteReader mr(motions->bytes, absl::StrCat(file, " section 'motions'"));
  shard.motions.reserve(std::min<uint64_t>(num_motions, motions->bytes.size() / 16 + 1));
  for (uint64_t i = 0; i < num_motions; ++i) {
    EncodedMotion m;
    if (!ReadMotion(&mr, &m)) return mr.status();
    shard.motions.push_back(std::move(m));
  }
  if (!mr.AtEnd()) {
    mr.Fail("bytes after the last motion");
    return mr.status();
  }
  return shard;
}

}  // namespace

absl::StatusOr<ShardIndex> ParseShard(absl::string_view bytes, const std::string& file,
                                      absl::string_view expected_library_id) {
  absl::StatusOr<RecordFile> record = ParseRecordFile(bytes, file, kShardKind);
  if (!record.ok()) return record.status();
  return ShardFromRecord(*record, file, expected_library_id);
}

absl::StatusOr<ShardIndex> LoadShard(const std::string& path, absl::string_view expected_library_id) {
  absl::StatusOr<RecordFile> record = ReadRecordFile(path, kShardKind);
  if (!record.ok()) return record.status();
  return ShardFromRecord(*record, path, expected_library_id);
}

}  // namespace motionsearch
