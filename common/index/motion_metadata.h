// What a take carries besides its motion: a description, a category, the
// performer, tags and free key-value attributes (docs/metadata.md). Set at
// index time from a sidecar file (ReadMetadataSidecar: TSV with a header row,
// or JSON) and stored with the take in its shard (docs/index-format.md).
// Thread-safety: plain values; the parser has no shared state.
#ifndef MOTIONSEARCH_COMMON_INDEX_MOTION_METADATA_H_
#define MOTIONSEARCH_COMMON_INDEX_MOTION_METADATA_H_

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace motionsearch {

struct MotionMetadata {
  std::string description;
  std::string category;
  std::string performer;
  std::vector<std::string> tags;
  std::map<std::string, std::string> attributes;  // sorted by key, as stored

  bool empty() const {
    return description.empty() && category.empty() && performer.empty() && tags.empty() && attributes.empty();
  }
  bool operator==(const MotionMetadata&) const = default;
};

// Bounds ValidateMetadata enforces, and the shard reader with it.
inline constexpr size_t kMaxMetadataString = 4096;  // each string, in bytes
inline constexpr size_t kMaxMetadataTags = 64;
inline constexpr size_t kMaxMetadataAttributes = 256;
inline constexpr size_t kMaxMetadataKey = 64;

// InvalidArgument naming the field and the bound for a string over
// kMaxMetadataString bytes, more than kMaxMetadataTags tags or
// kMaxMetadataAttributes attributes, an empty tag, or an attribute key not
// made of 1 to 64 of [A-Za-z0-9_.-].
absl::Status ValidateMetadata(const MotionMetadata& metadata);
// True for 1 to kMaxMetadataKey characters of [A-Za-z0-9_.-].
bool IsValidMetadataKey(absl::string_view key);

// A sidecar's rows, by the take each names: its id (an `id` column) or its
// file name (a `file` column, e.g. "01_01.bvh", as CMU's manifest.tsv has it).
struct MetadataTable {
  struct Row {
    std::string id;    // empty when the row names its take by file
    std::string file;  // empty when it names it by id
    int line = 0;      // where it is in the sidecar, for warnings
    MotionMetadata metadata;
    // `frames` and `fps` columns are not metadata (the take's own values
    // are what filters see): the index builder checks them against the
    // take and reports a mismatch.
    std::optional<int64_t> frames;
    std::optional<double> fps;
  };
  std::string path;  // the sidecar, for messages
  std::vector<Row> rows;

  // The row for a take: by id first, then by its source file's name (the
  // last path component of `source_path`). nullptr when none names it.
  const Row* Find(absl::string_view id, absl::string_view source_path) const;
};

// Reads a sidecar: JSON when the file's first non-blank character is '[' or
// '{', else TSV with a header row. Known columns map to fields (description,
// category, performer — `subject` is the performer too — and tags, split at
// commas); `id` and `file` name the take; every other column is an
// attribute. Errors (InvalidArgument) name the file and line and say what
// was expected: a row with the wrong number of cells, a row naming no take,
// two rows for one take, metadata ValidateMetadata refuses.
absl::StatusOr<MetadataTable> ReadMetadataSidecar(const std::string& path);
// The same from text already read (`path` names it in errors).
absl::StatusOr<MetadataTable> ParseMetadataSidecar(absl::string_view text, const std::string& path);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_INDEX_MOTION_METADATA_H_
