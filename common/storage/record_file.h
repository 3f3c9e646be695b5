// The container every index file uses: a versioned header, named sections,
// and a checksum per section and for the header, written atomically
// (temporary file, fsync, rename, fsync of the folder) so that a crash never
// leaves a half-written file under the final name. Layout: docs/index-format.md.
//
// Reading checks the magic, the kind, the format version, the header
// checksum, every section's bounds and checksum, and that nothing follows the
// last section: a truncated, corrupted or foreign file is an error that names
// the file and what is wrong. Thread-safe: values, no shared state.
#ifndef MOTIONSEARCH_COMMON_STORAGE_RECORD_FILE_H_
#define MOTIONSEARCH_COMMON_STORAGE_RECORD_FILE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
// WriteFileAtomically, which index writers use for their files too.
#include "common/util/files.h"  // IWYU pragma: export

namespace motionsearch {

// Bumped whenever any byte layout changes, of the container or of a kind's
// sections. Readers accept 1 up to this; a newer file is FailedPrecondition.
// Version 2: the library stores each pattern's count, and shard motions
// carry per-frame features (docs/index-format.md). Version 3: shard motions
// carry their metadata (common/index/motion_metadata.h). Version 4: a shard's
// motions section is deflated, its feature codes written as differences from
// the frame before (common/storage/deflate.h).
inline constexpr uint32_t kIndexFormatVersion = 4;

// Limits a reader enforces before allocating anything, so that a corrupted
// count fails cleanly; WriteRecordFile refuses a RecordFile beyond them.
inline constexpr uint32_t kMaxRecordSections = 1000;
inline constexpr size_t kMaxRecordNameBytes = 256;  // the kind and each section name
inline constexpr uint64_t kMaxRecordFileBytes = uint64_t{4} << 30;

// 128-bit content hash (XXH3-128, seed 0) as 32 lowercase hex digits, high
// half first: the same text `xxh128sum` prints.
std::string ContentHash(absl::string_view bytes);

struct RecordSection {
  std::string name;  // 1 to kMaxRecordNameBytes bytes, unique within the file
  std::string bytes;
};

struct RecordFile {
  std::string kind;        // e.g. "library", "shard"
  uint32_t version = kIndexFormatVersion;
  std::vector<RecordSection> sections;

  // nullptr when absent.
  const RecordSection* Find(absl::string_view name) const;
};

// The file's bytes (deterministic: same RecordFile, same bytes). Does not
// check the limits above; ParseRecordFile rejects what breaks them.
std::string SerializeRecordFile(const RecordFile& file);
// Errors start with `file_name`: DataLoss for a corrupted, truncated or
// foreign file; FailedPrecondition for another kind or a newer version.
absl::StatusOr<RecordFile> ParseRecordFile(absl::string_view bytes, absl::string_view file_name,
                                           absl::string_view expected_kind);

// Writes with WriteFileAtomically (common/util/files.h). InvalidArgument,
// before touching the disk, when `file` breaks the limits.
absl::Status WriteRecordFile(const std::string& path, const RecordFile& file);
// Reads with ReadFileToString (common/util/files.h), refusing files over
// kMaxRecordFileBytes before reading them: FailedPrecondition, as for a path
// that is not a regular file.
absl::StatusOr<RecordFile> ReadRecordFile(const std::string& path, absl::string_view expected_kind);

// Little-endian encoding helpers for section payloads. The reader never reads
// past its end: every read returns false once the data runs out, and status()
// then says what was being read, naming the file and section.
class ByteWriter {
 public:
  void U8(uint8_t v);
  void U32(uint32_t v);
  void U64(uint64_t v);
  void I32(int32_t v);               // two's complement, as U32
  void F32(float v);                 // IEEE 754 bits, as U32
  void F64(double v);                // IEEE 754 bits, as U64
  void Varint(uint64_t v);           // LEB128, shortest form, 1 to 10 bytes
  void String(absl::string_view s);  // varint length, then the bytes
  void Floats(const float* data, size_t n);  // n x F32, no length
  void Bytes(const void* data, size_t n);    // n raw bytes, no length
  const std::string& bytes() const { return bytes_; }
  std::string Take() { return std::move(bytes_); }

 private:
  std::string bytes_;
};

class ByteReader {
 public:
  // `where` names the data in errors, e.g. "lib.msl section 'patterns'".
  ByteReader(absl::string_view bytes, std::string where) : bytes_(bytes), where_(std::move(where)) {}
  bool U8(uint8_t* v, absl::string_view what);
  bool U32(uint32_t* v, absl::string_view what);
  bool U64(uint64_t* v, absl::string_view what);
  bool I32(int32_t* v, absl::string_view what);
  bool F32(float* v, absl::string_view what);
  bool F64(double* v, absl::string_view what);
  // Rejects encodings longer than 10 bytes, beyond 64 bits, or not in
  // shortest form, so that every value has exactly one encoding.
  bool Varint(uint64_t* v, absl::string_view what);
  // Rejects a length over `max_size` before allocating.
  bool String(std::string* s, absl::string_view what, size_t max_size);
  bool Floats(float* data, size_t n, absl::string_view what);
  bool Bytes(void* data, size_t n, absl::string_view what);
  // Records a semantic error (e.g. a count out of range) in the same form.
  // Returns false, so that `return reader.Fail(...)` reads naturally.
  bool Fail(absl::string_view message);
  bool AtEnd() const { return pos_ == bytes_.size(); }
  size_t remaining() const { return bytes_.size() - pos_; }
  // OK, or the first failure as DataLoss: "<where>: expected <what>, but the
  // data ends (N bytes left)", or "<where>: <message>" from Fail(). After a
  // failure every read returns false and the first failure is kept.
  absl::Status status() const { return status_; }

 private:
  bool Need(size_t n, absl::string_view what);
  absl::string_view bytes_;
  std::string where_;
  size_t pos_ = 0;
  absl::Status status_;
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_STORAGE_RECORD_FILE_H_
