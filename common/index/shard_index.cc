#include "common/index/shard_index.h"

#include <xxhash.h>

#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/storage/deflate.h"
#include "common/storage/record_file.h"

namespace motionsearch {
namespace {

constexpr char kShardKind[] = "shard";
constexpr uint64_t kMaxMotions = 100'000'000;
constexpr uint64_t kMaxEntries = 1'000'000'000;
constexpr size_t kMaxString = 4096;
// The first version whose motions carry per-frame features, the first whose
// motions carry metadata, and the first whose motions section is deflated
// with each feature code written as its difference from the frame before's.
constexpr uint32_t kFirstVersionWithFeatures = 2;
constexpr uint32_t kFirstVersionWithMetadata = 3;
constexpr uint32_t kFirstVersionDeflated = 4;

// Codes as differences from the row before (mod 256), row 0 as it is: a
// take's features change slowly, so most differences are near zero and
// deflate to about half the bytes of the codes themselves.
std::string DeltaCodes(const FrameFeatures& f) {
  std::string out(f.codes.size(), '\0');
  for (size_t i = 0; i < f.codes.size(); ++i) {
    const uint8_t previous = i >= static_cast<size_t>(f.dims) ? static_cast<uint8_t>(f.codes[i - f.dims]) : 0;
    out[i] = static_cast<char>(static_cast<uint8_t>(static_cast<uint8_t>(f.codes[i]) - previous));
  }
  return out;
}

void UndoDeltaCodes(FrameFeatures* f) {
  for (size_t i = f->dims; i < f->codes.size(); ++i) {
    f->codes[i] = static_cast<int8_t>(static_cast<uint8_t>(f->codes[i]) + static_cast<uint8_t>(f->codes[i - f->dims]));
  }
}

// After the frame count: description, category, performer, the tags as a
// count and strings, the attributes as a count and key/value pairs, by key.
void WriteMetadata(const MotionMetadata& m, ByteWriter* w) {
  w->String(m.description);
  w->String(m.category);
  w->String(m.performer);
  w->Varint(m.tags.size());
  for (const std::string& tag : m.tags) w->String(tag);
  w->Varint(m.attributes.size());
  for (const auto& [key, value] : m.attributes) {  // std::map: sorted by key
    w->String(key);
    w->String(value);
  }
}

bool ReadMetadata(ByteReader* r, MotionMetadata* m) {
  uint64_t tags = 0, attributes = 0;
  if (!r->String(&m->description, "description", kMaxMetadataString) ||
      !r->String(&m->category, "category", kMaxMetadataString) ||
      !r->String(&m->performer, "performer", kMaxMetadataString) || !r->Varint(&tags, "tag count")) {
    return false;
  }
  if (tags > kMaxMetadataTags) return r->Fail(absl::StrCat(tags, " tags, above the limit of ", kMaxMetadataTags));
  m->tags.resize(tags);
  for (std::string& tag : m->tags) {
    if (!r->String(&tag, "tag", kMaxMetadataString)) return false;
  }
  if (!r->Varint(&attributes, "attribute count")) return false;
  if (attributes > kMaxMetadataAttributes) {
    return r->Fail(absl::StrCat(attributes, " attributes, above the limit of ", kMaxMetadataAttributes));
  }
  std::string previous;
  for (uint64_t i = 0; i < attributes; ++i) {
    std::string key, value;
    if (!r->String(&key, "attribute key", kMaxMetadataKey) || !r->String(&value, "attribute value", kMaxMetadataString)) {
      return false;
    }
    // Sorted and unique, as WriteMetadata writes them: one encoding per take.
    if (i > 0 && key <= previous) return r->Fail(absl::StrCat("attribute '", key, "' out of order or repeated"));
    previous = key;
    m->attributes.emplace(std::move(key), std::move(value));
  }
  if (absl::Status st = ValidateMetadata(*m); !st.ok()) return r->Fail(st.message());
  return true;
}

// Where a motion's fields go. Versions 2 and 3 write them one after another
// into one stream (all four point at it); since version 4 the pattern ids,
// the segment spans and the feature codes each go to a stream of their own,
// deflated apart: alike values side by side deflate far better (on the CMU
// data the lists' three streams take 29% less than the lists interleaved).
struct MotionWriters {
  ByteWriter* head;  // id, source, rate, frames, metadata, list lengths, the features' shape
  ByteWriter* patterns;
  ByteWriter* spans;  // per entry: start minus the previous end, length
  ByteWriter* codes;
};
struct MotionReaders {
  ByteReader* head;
  ByteReader* patterns;
  ByteReader* spans;
  ByteReader* codes;
};

void WriteMotion(const EncodedMotion& m, bool delta_codes, const MotionWriters& w) {
  w.head->String(m.info.id);
  w.head->String(m.info.source_path);
  w.head->F64(m.info.fps);
  w.head->U32(static_cast<uint32_t>(m.info.num_frames));
  WriteMetadata(m.info.metadata, w.head);
  for (const std::vector<PatternEntry>& list : m.lists) {
    w.head->Varint(list.size());
    int32_t previous_end = 0;
    // Segments follow each other, so begin is almost always the previous end:
    // a delta and a length take a byte or two each.
    for (const PatternEntry& e : list) {
      w.patterns->Varint(static_cast<uint64_t>(e.pattern));
      w.spans->Varint(static_cast<uint64_t>(e.begin - previous_end));
      w.spans->Varint(static_cast<uint64_t>(e.end - e.begin));
      previous_end = e.end;
    }
  }
  w.head->F64(m.features.fps);
  w.head->Varint(static_cast<uint64_t>(m.features.dims));
  w.head->Varint(static_cast<uint64_t>(m.features.num_frames()));
  if (delta_codes) {
    const std::string deltas = DeltaCodes(m.features);
    w.codes->Bytes(deltas.data(), deltas.size());
  } else {
    w.codes->Bytes(m.features.codes.data(), m.features.codes.size());
  }
}

// The features after the lists: their rate, values per frame, frame count,
// then the codes. Sizes are checked here; the library's layout, rate and the
// row count the take's frames make at that rate are checked when the shard
// meets its library (CheckMotionPatterns).
bool ReadFeatures(const MotionReaders& r, uint32_t version, EncodedMotion* m) {
  uint64_t dims = 0, frames = 0;
  if (!r.head->F64(&m->features.fps, "feature rate") || !r.head->Varint(&dims, "feature dims") ||
      !r.head->Varint(&frames, "feature frame count")) {
    return false;
  }
  if (dims > kMaxFeatureDims) {
    return r.head->Fail(absl::StrCat("feature dims ", dims, " above the limit of ", kMaxFeatureDims));
  }
  if ((dims == 0) != (frames == 0)) {
    return r.head->Fail(absl::StrCat("features of ", frames, " frames with ", dims, " values each"));
  }
  if (frames > kMaxEntries || frames * dims > r.codes->remaining()) {
    return r.codes->Fail(absl::StrCat("features of ", frames, " frames x ", dims, " values beyond the data"));
  }
  m->features.dims = static_cast<int>(dims);
  m->features.codes.resize(frames * dims);
  if (!r.codes->Bytes(m->features.codes.data(), m->features.codes.size(), "feature codes")) return false;
  if (version >= kFirstVersionDeflated) UndoDeltaCodes(&m->features);
  return true;
}

// Whether `n` entries can follow: each takes at least a byte of pattern and
// two of span (three bytes of the one stream before version 4).
bool RoomForEntries(const MotionReaders& r, uint64_t n) {
  if (r.patterns == r.spans) return n * 3 <= r.patterns->remaining();
  return n <= r.patterns->remaining() && n * 2 <= r.spans->remaining();
}

bool ReadMotion(const MotionReaders& r, uint32_t version, EncodedMotion* m) {
  uint32_t frames = 0;
  ByteReader* head = r.head;
  if (!head->String(&m->info.id, "motion id", kMaxString) ||
      !head->String(&m->info.source_path, "source path", kMaxString) || !head->F64(&m->info.fps, "fps") ||
      !head->U32(&frames, "frame count")) {
    return false;
  }
  // A version-2 motion has no metadata: it reads as empty.
  if (version >= kFirstVersionWithMetadata && !ReadMetadata(head, &m->info.metadata)) return false;
  m->info.num_frames = static_cast<int32_t>(frames);
  for (std::vector<PatternEntry>& list : m->lists) {
    uint64_t n = 0;
    if (!head->Varint(&n, "list length")) return false;
    if (n > kMaxEntries || !RoomForEntries(r, n)) return head->Fail(absl::StrCat("list length ", n, " beyond the data"));
    list.resize(n);
    int64_t previous_end = 0;
    for (PatternEntry& e : list) {
      uint64_t pattern = 0, gap = 0, length = 0;
      if (!r.patterns->Varint(&pattern, "pattern") || !r.spans->Varint(&gap, "segment start") ||
          !r.spans->Varint(&length, "segment length")) {
        return false;
      }
      const int64_t begin = previous_end + static_cast<int64_t>(gap), end = begin + static_cast<int64_t>(length);
      if (pattern > 65535 || end > frames) {
        return r.spans->Fail(absl::StrCat("entry (pattern ", pattern, ", frames ", begin, "-", end, ") out of range"));
      }
      e = {static_cast<int32_t>(pattern), static_cast<int32_t>(begin), static_cast<int32_t>(end)};
      previous_end = end;
    }
  }
  return ReadFeatures(r, version, m);
}

// Since version 4, the sections after "meta", in this order, each its size
// (varint) then its zlib stream; the size bounds what inflating may allocate.
constexpr const char* kDeflatedSections[] = {"motions", "patterns", "spans", "codes"};

std::string DeflatedSection(std::string plain) {
  ByteWriter size;
  size.Varint(plain.size());
  return size.Take() + DeflateBytes(plain);
}

absl::StatusOr<std::string> InflateSection(const RecordSection& section, const std::string& where) {
  ByteReader r(section.bytes, where);
  uint64_t size = 0;
  if (!r.Varint(&size, "size before compression")) return r.status();
  return InflateBytes(absl::string_view(section.bytes).substr(section.bytes.size() - r.remaining()), size, where);
}

}  // namespace

int ShardOf(absl::string_view motion_id, int num_shards) {
  return static_cast<int>(XXH64(motion_id.data(), motion_id.size(), 0) % static_cast<uint64_t>(num_shards));
}

std::string SerializeShard(const ShardIndex& shard) { return SerializeShardAsVersion(shard, kIndexFormatVersion); }

std::string SerializeShardAsVersion(const ShardIndex& shard, uint32_t version) {
  ByteWriter meta;
  meta.String(shard.library_id);
  meta.U32(static_cast<uint32_t>(shard.shard));
  meta.U32(static_cast<uint32_t>(shard.num_shards));
  meta.Varint(shard.motions.size());
  RecordFile file;
  file.kind = kShardKind;
  file.version = version;
  file.sections.push_back({"meta", meta.Take()});
  if (version < kFirstVersionDeflated) {
    ByteWriter motions;
    for (const EncodedMotion& m : shard.motions) WriteMotion(m, false, {&motions, &motions, &motions, &motions});
    file.sections.push_back({"motions", motions.Take()});
    return SerializeRecordFile(file);
  }
  ByteWriter streams[4];
  for (const EncodedMotion& m : shard.motions) WriteMotion(m, true, {&streams[0], &streams[1], &streams[2], &streams[3]});
  for (int i = 0; i < 4; ++i) file.sections.push_back({kDeflatedSections[i], DeflatedSection(streams[i].Take())});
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
  if (record.version < kFirstVersionWithFeatures) {
    return absl::FailedPreconditionError(absl::StrCat(file, ": format version ", record.version,
                                                      " has no per-frame features (version ", kFirstVersionWithFeatures,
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
  const auto where = [&](absl::string_view section) { return absl::StrCat(file, " section '", section, "'"); };
  // The motions' bytes: one stream before version 4, four inflated ones since.
  std::vector<std::string> inflated;
  std::vector<ByteReader> readers;
  readers.reserve(std::size(kDeflatedSections));
  if (record.version < kFirstVersionDeflated) {
    readers.emplace_back(motions->bytes, where("motions"));
  } else {
    for (const char* name : kDeflatedSections) {
      const RecordSection* section = record.Find(name);
      if (section == nullptr) return absl::DataLossError(absl::StrCat(file, ": missing section '", name, "'"));
      absl::StatusOr<std::string> plain = InflateSection(*section, where(name));
      if (!plain.ok()) return plain.status();
      inflated.push_back(*std::move(plain));
    }
    for (size_t i = 0; i < inflated.size(); ++i) readers.emplace_back(inflated[i], where(kDeflatedSections[i]));
  }
  const MotionReaders streams = readers.size() == 1
                              ? MotionReaders{&readers[0], &readers[0], &readers[0], &readers[0]}
                              : MotionReaders{&readers[0], &readers[1], &readers[2], &readers[3]};
  const auto first_error = [&] {
    for (const ByteReader& reader : readers) {
      if (!reader.status().ok()) return reader.status();
    }
    return absl::DataLossError(absl::StrCat(file, ": unreadable motions"));
  };
  shard.motions.reserve(std::min<uint64_t>(num_motions, readers[0].remaining() / 16 + 1));
  for (uint64_t i = 0; i < num_motions; ++i) {
    EncodedMotion m;
    if (!ReadMotion(streams, record.version, &m)) return first_error();
    shard.motions.push_back(std::move(m));
  }
  for (ByteReader& reader : readers) {
    if (!reader.AtEnd()) {
      reader.Fail("bytes after the last motion");
      return reader.status();
    }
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
