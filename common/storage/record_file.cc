#include "common/storage/record_file.h"

#include <xxhash.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <set>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace motionsearch {
namespace {

// "MSEARCH" and a NUL: eight bytes, so that the format version that follows
// is itself 4-byte aligned.
constexpr absl::string_view kMagic("MSEARCH\0", 8);
// Payloads start at multiples of 8 so that a reader that maps the file can
// view arrays of 8-byte values in place.
constexpr uint64_t kAlignment = 8;
constexpr int kMaxVarintBytes = 10;  // ceil(64 / 7)

uint64_t AlignUp(uint64_t n) { return (n + kAlignment - 1) / kAlignment * kAlignment; }

uint64_t Checksum64(absl::string_view bytes) { return XXH3_64bits(bytes.data(), bytes.size()); }

std::string Hex64(uint64_t v) { return absl::StrCat("0x", absl::Hex(v, absl::kZeroPad16)); }

// Names and kinds come from the file and may hold any byte.
std::string Quoted(absl::string_view text) { return absl::StrCat("'", absl::CHexEscape(text), "'"); }

void AppendLittleEndian(uint64_t v, int num_bytes, std::string* out) {
  for (int i = 0; i < num_bytes; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

uint64_t LoadLittleEndian(const char* p, int num_bytes) {
  uint64_t v = 0;
  for (int i = 0; i < num_bytes; ++i) v |= uint64_t{static_cast<uint8_t>(p[i])} << (8 * i);
  return v;
}

// One row of the section table.
struct TableEntry {
  std::string name;
  uint64_t offset = 0;
  uint64_t size = 0;
  uint64_t checksum = 0;
};

// ---------------------------------------------------------------- writing

// The header up to, not including, its checksum. Offsets and sizes are
// fixed-width, so its size does not depend on their values.
std::string EncodeHeader(const RecordFile& file, const std::vector<TableEntry>& table) {
  ByteWriter w;
  w.U32(file.version);
  w.String(file.kind);
  w.U32(static_cast<uint32_t>(table.size()));
  for (const TableEntry& entry : table) {
    w.String(entry.name);
    w.U64(entry.offset);
    w.U64(entry.size);
    w.U64(entry.checksum);
  }
  return absl::StrCat(kMagic, w.bytes());
}

// The table with offsets still zero: each payload is hashed once.
std::vector<TableEntry> TableWithoutOffsets(const RecordFile& file) {
  std::vector<TableEntry> table;
  table.reserve(file.sections.size());
  for (const RecordSection& section : file.sections) {
    table.push_back({section.name, 0, section.bytes.size(), Checksum64(section.bytes)});
  }
  return table;
}

// Lays the payloads out one after another from `header_size`, each aligned.
void AssignOffsets(uint64_t header_size, std::vector<TableEntry>* table) {
  uint64_t end = header_size;
  for (TableEntry& entry : *table) {
    entry.offset = AlignUp(end);
    end = entry.offset + entry.size;
  }
}

absl::Status ValidateForWriting(const std::string& path, const RecordFile& file) {
  const auto error = [&](auto&&... parts) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": cannot write: ", parts...));
  };
  if (file.kind.size() > kMaxRecordNameBytes) {
    return error("the kind is ", file.kind.size(), " bytes, more than the limit of ", kMaxRecordNameBytes);
  }
  if (file.sections.size() > kMaxRecordSections) {
    return error(file.sections.size(), " sections, more than the limit of ", kMaxRecordSections);
  }
  std::set<absl::string_view> names;
  for (const RecordSection& section : file.sections) {
    if (section.name.empty() || section.name.size() > kMaxRecordNameBytes) {
      return error("section name ", Quoted(section.name), " is ", section.name.size(),
                   " bytes; expected 1 to ", kMaxRecordNameBytes);
    }
    if (!names.insert(section.name).second) return error("two sections are named ", Quoted(section.name));
  }
  return absl::OkStatus();
}

// ---------------------------------------------------------------- reading

absl::Status CheckMagic(absl::string_view bytes, absl::string_view file_name) {
  if (bytes.empty()) {
    return absl::DataLossError(absl::StrCat(file_name, ": the file is empty; expected a motion-search index file"));
  }
  const absl::string_view found = bytes.substr(0, kMagic.size());
  if (found.size() < kMagic.size() && absl::StartsWith(kMagic, found)) {
    return absl::DataLossError(absl::StrCat(file_name, ": header: expected the magic bytes, but the data ends (",
                                            found.size(), " bytes left)"));
  }
  if (found != kMagic) {
    return absl::DataLossError(absl::StrCat(file_name, ": not a motion-search index file (expected the magic bytes \"",
                                            absl::CHexEscape(kMagic), "\", found \"", absl::CHexEscape(found),
                                            "\")"));
  }
  return absl::OkStatus();
}

struct Header {
  uint32_t version = 0;
  std::string kind;
  std::vector<TableEntry> table;
  uint64_t end = 0;  // offset just past the header checksum
};

absl::Status CheckVersion(uint32_t version, absl::string_view file_name) {
  if (version == 0) {
    return absl::DataLossError(absl::StrCat(file_name, ": header: expected a format version from 1, found 0"));
  }
  if (version > kIndexFormatVersion) {
    return absl::FailedPreconditionError(
        absl::StrCat(file_name, ": expected format version 1 to ", kIndexFormatVersion, ", found version ", version,
                     ": the file was written by a newer motion-search"));
  }
  return absl::OkStatus();
}

bool ReadTable(ByteReader* reader, std::vector<TableEntry>* table) {
  uint32_t count = 0;
  if (!reader->U32(&count, "the section count (u32)")) return false;
  // Checked before the table is allocated.
  if (count > kMaxRecordSections) {
    return reader->Fail(absl::StrCat("expected at most ", kMaxRecordSections, " sections, found a count of ", count));
  }
  table->resize(count);
  std::set<absl::string_view> names;
  for (uint32_t i = 0; i < count; ++i) {
    TableEntry& entry = (*table)[i];
    if (!reader->String(&entry.name, absl::StrCat("the name of section ", i), kMaxRecordNameBytes)) return false;
    if (entry.name.empty()) return reader->Fail(absl::StrCat("expected a name for section ", i, ", found none"));
    const std::string quoted = Quoted(entry.name);
    if (!reader->U64(&entry.offset, absl::StrCat("the offset of section ", quoted)) ||
        !reader->U64(&entry.size, absl::StrCat("the size of section ", quoted)) ||
        !reader->U64(&entry.checksum, absl::StrCat("the checksum of section ", quoted))) {
      return false;
    }
    // The views stay valid: `table` was sized up front and is not resized.
    if (!names.insert(entry.name).second) {
      return reader->Fail(absl::StrCat("expected unique section names, found ", quoted, " twice"));
    }
  }
  return true;
}

absl::StatusOr<Header> ParseHeader(absl::string_view bytes, absl::string_view file_name) {
  ByteReader reader(bytes.substr(kMagic.size()), absl::StrCat(file_name, ": header"));
  Header header;
  if (!reader.U32(&header.version, "the format version (u32)")) return reader.status();
  // Checked before anything else: a newer version may lay out the rest of
  // the header differently.
  if (absl::Status version = CheckVersion(header.version, file_name); !version.ok()) return version;
  if (!reader.String(&header.kind, "the kind", kMaxRecordNameBytes) || !ReadTable(&reader, &header.table)) {
    return reader.status();
  }
  const uint64_t checksummed = bytes.size() - reader.remaining();
  uint64_t stored = 0;
  if (!reader.U64(&stored, "the header checksum")) return reader.status();
  const uint64_t computed = Checksum64(bytes.substr(0, checksummed));
  if (stored != computed) {
    return absl::DataLossError(absl::StrCat(file_name, ": header checksum mismatch (expected ", Hex64(stored),
                                            " as stored, found ", Hex64(computed),
                                            "): the header or section table is corrupted"));
  }
  header.end = checksummed + sizeof(uint64_t);
  return header;
}

// The payload of `entry`, which must start at the first aligned offset after
// `previous_end`, with only zero bytes in between.
absl::StatusOr<absl::string_view> CheckedPayload(absl::string_view bytes, absl::string_view file_name,
                                                 const TableEntry& entry, uint64_t previous_end) {
  const std::string where = absl::StrCat(file_name, ": section ", Quoted(entry.name));
  const uint64_t expected_offset = AlignUp(previous_end);
  if (entry.offset != expected_offset) {
    return absl::DataLossError(absl::StrCat(where, ": expected offset ", expected_offset,
                                            " (the previous region's end, rounded up to 8), found ", entry.offset));
  }
  if (entry.offset > bytes.size() || entry.size > bytes.size() - entry.offset) {
    const uint64_t available = entry.offset > bytes.size() ? 0 : bytes.size() - entry.offset;
    return absl::DataLossError(absl::StrCat(where, ": size says ", entry.size, " bytes at offset ", entry.offset,
                                            ", but the file has ", available,
                                            " bytes from there: the file is truncated"));
  }
  for (uint64_t i = previous_end; i < entry.offset; ++i) {
    if (bytes[i] != '\0') {
      return absl::DataLossError(absl::StrCat(file_name, ": expected zero padding before section ", Quoted(entry.name),
                                              ", found byte 0x",
                                              absl::Hex(static_cast<uint8_t>(bytes[i]), absl::kZeroPad2),
                                              " at offset ", i));
    }
  }
  const absl::string_view payload = bytes.substr(entry.offset, entry.size);
  const uint64_t computed = Checksum64(payload);
  if (computed != entry.checksum) {
    return absl::DataLossError(absl::StrCat(where, ": checksum mismatch (expected ", Hex64(entry.checksum),
                                            " from the section table, found ", Hex64(computed),
                                            "): the payload is corrupted"));
  }
  return payload;
}

}  // namespace

std::string ContentHash(absl::string_view bytes) {
  const XXH128_hash_t hash = XXH3_128bits(bytes.data(), bytes.size());
  return absl::StrCat(absl::Hex(hash.high64, absl::kZeroPad16), absl::Hex(hash.low64, absl::kZeroPad16));
}

const RecordSection* RecordFile::Find(absl::string_view name) const {
  const auto it = std::find_if(sections.begin(), sections.end(),
                               [&](const RecordSection& section) { return section.name == name; });
  return it == sections.end() ? nullptr : &*it;
}

std::string SerializeRecordFile(const RecordFile& file) {
  std::vector<TableEntry> table = TableWithoutOffsets(file);
  AssignOffsets(EncodeHeader(file, table).size() + sizeof(uint64_t), &table);
  std::string out = EncodeHeader(file, table);
  AppendLittleEndian(Checksum64(out), sizeof(uint64_t), &out);
  for (size_t i = 0; i < table.size(); ++i) {
    out.resize(table[i].offset, '\0');
    out += file.sections[i].bytes;
  }
  return out;
}

absl::StatusOr<RecordFile> ParseRecordFile(absl::string_view bytes, absl::string_view file_name,
                                           absl::string_view expected_kind) {
  if (absl::Status magic = CheckMagic(bytes, file_name); !magic.ok()) return magic;
  absl::StatusOr<Header> header = ParseHeader(bytes, file_name);
  if (!header.ok()) return header.status();
  // After the header checksum, so that a corrupted kind is reported as corruption.
  if (header->kind != expected_kind) {
    return absl::FailedPreconditionError(
        absl::StrCat(file_name, ": expected a ", Quoted(expected_kind), " file, found a ", Quoted(header->kind), " file"));
  }
  RecordFile file;
  file.kind = std::move(header->kind);
  file.version = header->version;
  file.sections.reserve(header->table.size());
  uint64_t end = header->end;
  for (TableEntry& entry : header->table) {
    absl::StatusOr<absl::string_view> payload = CheckedPayload(bytes, file_name, entry, end);
    if (!payload.ok()) return payload.status();
    file.sections.push_back({std::move(entry.name), std::string(*payload)});
    end = entry.offset + entry.size;
  }
  if (end != bytes.size()) {
    return absl::DataLossError(absl::StrCat(file_name, ": expected the file to end at offset ", end,
                                            " after the last section, found ", bytes.size() - end, " more bytes"));
  }
  return file;
}

absl::Status WriteRecordFile(const std::string& path, const RecordFile& file) {
  if (absl::Status valid = ValidateForWriting(path, file); !valid.ok()) return valid;
  const std::string bytes = SerializeRecordFile(file);
  // ReadRecordFile would refuse it.
  if (bytes.size() > kMaxRecordFileBytes) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": cannot write: the file would be ", bytes.size(),
                                                   " bytes, more than the limit of ", kMaxRecordFileBytes));
  }
  return WriteFileAtomically(path, bytes);
}

absl::StatusOr<RecordFile> ReadRecordFile(const std::string& path, absl::string_view expected_kind) {
  absl::StatusOr<std::string> bytes = ReadFileToString(path, static_cast<int64_t>(kMaxRecordFileBytes));
  if (!bytes.ok()) {
    // An index file that large is not one this build wrote: a precondition, not a bad argument.
    if (const std::optional<int64_t> size = OversizedFileBytes(bytes.status())) {
      return absl::FailedPreconditionError(absl::StrCat(path, ": expected an index file of at most ",
                                                        kMaxRecordFileBytes, " bytes, found ", *size, " bytes"));
    }
    return bytes.status();
  }
  return ParseRecordFile(*bytes, path, expected_kind);
}

// ---------------------------------------------------------------- ByteWriter

void ByteWriter::U8(uint8_t v) { bytes_.push_back(static_cast<char>(v)); }
void ByteWriter::U32(uint32_t v) { AppendLittleEndian(v, sizeof(v), &bytes_); }
void ByteWriter::U64(uint64_t v) { AppendLittleEndian(v, sizeof(v), &bytes_); }
void ByteWriter::I32(int32_t v) { U32(static_cast<uint32_t>(v)); }
void ByteWriter::F32(float v) { U32(std::bit_cast<uint32_t>(v)); }
void ByteWriter::F64(double v) { U64(std::bit_cast<uint64_t>(v)); }

void ByteWriter::Varint(uint64_t v) {
  while (v >= 0x80) {
    U8(static_cast<uint8_t>(v & 0x7f) | 0x80);
    v >>= 7;
  }
  U8(static_cast<uint8_t>(v));
}

void ByteWriter::String(absl::string_view s) {
  Varint(s.size());
  bytes_.append(s.data(), s.size());
}

void ByteWriter::Floats(const float* data, size_t n) {
  for (size_t i = 0; i < n; ++i) F32(data[i]);
}

void ByteWriter::Bytes(const void* data, size_t n) { bytes_.append(static_cast<const char*>(data), n); }

// ---------------------------------------------------------------- ByteReader

bool ByteReader::Need(size_t n, absl::string_view what) {
  if (!status_.ok()) return false;
  if (n <= remaining()) return true;
  status_ = absl::DataLossError(
      absl::StrCat(where_, ": expected ", what, ", but the data ends (", remaining(), " bytes left)"));
  return false;
}

bool ByteReader::Fail(absl::string_view message) {
  if (status_.ok()) status_ = absl::DataLossError(absl::StrCat(where_, ": ", message));
  return false;
}

bool ByteReader::U8(uint8_t* v, absl::string_view what) {
  if (!Need(1, what)) return false;
  *v = static_cast<uint8_t>(bytes_[pos_++]);
  return true;
}

bool ByteReader::U32(uint32_t* v, absl::string_view what) {
  if (!Need(sizeof(*v), what)) return false;
  *v = static_cast<uint32_t>(LoadLittleEndian(bytes_.data() + pos_, sizeof(*v)));
  pos_ += sizeof(*v);
  return true;
}

bool ByteReader::U64(uint64_t* v, absl::string_view what) {
  if (!Need(sizeof(*v), what)) return false;
  *v = LoadLittleEndian(bytes_.data() + pos_, sizeof(*v));
  pos_ += sizeof(*v);
  return true;
}

bool ByteReader::I32(int32_t* v, absl::string_view what) {
  uint32_t bits = 0;
  if (!U32(&bits, what)) return false;
  *v = static_cast<int32_t>(bits);
  return true;
}

bool ByteReader::F32(float* v, absl::string_view what) {
  uint32_t bits = 0;
  if (!U32(&bits, what)) return false;
  *v = std::bit_cast<float>(bits);
  return true;
}

bool ByteReader::F64(double* v, absl::string_view what) {
  uint64_t bits = 0;
  if (!U64(&bits, what)) return false;
  *v = std::bit_cast<double>(bits);
  return true;
}

bool ByteReader::Varint(uint64_t* v, absl::string_view what) {
  if (!status_.ok()) return false;
  uint64_t value = 0;
  // Ends by the tenth byte: it either has no continuation bit or fails.
  for (int i = 0;; ++i) {
    // Reports the truncation, counting from the varint's first byte.
    if (pos_ + i == bytes_.size()) return Need(i + 1, what);
    const uint8_t byte = static_cast<uint8_t>(bytes_[pos_ + i]);
    // The tenth byte holds bit 63 only; anything more is an 11th byte or overflow.
    if (i == kMaxVarintBytes - 1 && byte > 1) {
      return Fail(absl::StrCat("expected ", what, " as a varint of at most 64 bits, found a longer one"));
    }
    value |= uint64_t{byte & 0x7fu} << (7 * i);
    if ((byte & 0x80) == 0) {
      if (byte == 0 && i > 0) {
        return Fail(absl::StrCat("expected ", what, " as a varint in shortest form, found a padded one"));
      }
      pos_ += i + 1;
      *v = value;
      return true;
    }
  }
}

bool ByteReader::String(std::string* s, absl::string_view what, size_t max_size) {
  uint64_t size = 0;
  if (!Varint(&size, absl::StrCat("the length of ", what))) return false;
  // Checked before allocating: the length may be corrupted.
  if (size > max_size) {
    return Fail(absl::StrCat("expected ", what, " of at most ", max_size, " bytes, found a length of ", size));
  }
  if (!Need(size, what)) return false;
  s->assign(bytes_.data() + pos_, size);
  pos_ += size;
  return true;
}

bool ByteReader::Floats(float* data, size_t n, absl::string_view what) {
  // Saturates instead of overflowing, so a huge n fails as too long.
  const size_t size = n <= std::numeric_limits<size_t>::max() / sizeof(float) ? n * sizeof(float)
                                                                               : std::numeric_limits<size_t>::max();
  if (!Need(size, what)) return false;
  for (size_t i = 0; i < n; ++i) {
    data[i] = std::bit_cast<float>(static_cast<uint32_t>(LoadLittleEndian(bytes_.data() + pos_, sizeof(float))));
    pos_ += sizeof(float);
  }
  return true;
}

bool ByteReader::Bytes(void* data, size_t n, absl::string_view what) {
  if (!Need(n, what)) return false;
  std::memcpy(data, bytes_.data() + pos_, n);
  pos_ += n;
  return true;
}

}  // namespace motionsearch
