#include "common/index/motion_metadata.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include <nlohmann/json.hpp>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "common/util/files.h"

namespace motionsearch {
namespace {

// A sidecar larger than this is surely not one (CMU's 305 takes: 30 KB).
constexpr int64_t kMaxSidecarBytes = int64_t{256} << 20;

absl::Status CheckString(absl::string_view field, absl::string_view value) {
  if (value.size() <= kMaxMetadataString) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat(field, " is ", value.size(), " bytes, more than the limit of ", kMaxMetadataString));
}

}  // namespace

bool IsValidMetadataKey(absl::string_view key) {
  if (key.empty() || key.size() > kMaxMetadataKey) return false;
  return std::all_of(key.begin(), key.end(), [](char c) {
    return absl::ascii_isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '-';
  });
}

absl::Status ValidateMetadata(const MotionMetadata& m) {
  for (const auto& [field, value] : {std::pair<absl::string_view, const std::string*>{"description", &m.description},
                                     {"category", &m.category},
                                     {"performer", &m.performer}}) {
    if (absl::Status st = CheckString(field, *value); !st.ok()) return st;
  }
  if (m.tags.size() > kMaxMetadataTags) {
    return absl::InvalidArgumentError(
        absl::StrCat(m.tags.size(), " tags, more than the limit of ", kMaxMetadataTags));
  }
  for (const std::string& tag : m.tags) {
    if (tag.empty()) return absl::InvalidArgumentError("an empty tag: expected every tag to have text");
    if (absl::Status st = CheckString(absl::StrCat("tag '", tag.substr(0, 32), "...'"), tag); !st.ok()) return st;
  }
  if (m.attributes.size() > kMaxMetadataAttributes) {
    return absl::InvalidArgumentError(
        absl::StrCat(m.attributes.size(), " attributes, more than the limit of ", kMaxMetadataAttributes));
  }
  for (const auto& [key, value] : m.attributes) {
    if (!IsValidMetadataKey(key)) {
      return absl::InvalidArgumentError(absl::StrCat("attribute key '", key.substr(0, 80),
                                                     "': expected 1 to 64 characters of A-Z a-z 0-9 _ . -"));
    }
    if (absl::Status st = CheckString(absl::StrCat("attribute '", key, "'"), value); !st.ok()) return st;
  }
  return absl::OkStatus();
}

const MetadataTable::Row* MetadataTable::Find(absl::string_view id, absl::string_view source_path) const {
  const std::string file = std::filesystem::path(std::string(source_path)).filename().string();
  const Row* by_file = nullptr;
  for (const Row& row : rows) {
    if (!row.id.empty() && row.id == id) return &row;
    if (by_file == nullptr && !row.file.empty() && row.file == file) by_file = &row;
  }
  return by_file;
}

namespace {

// One cell of a row, by its column's name, into the row.
absl::Status SetCell(absl::string_view column, absl::string_view value, MetadataTable::Row* row) {
  if (column == "id") {
    row->id = std::string(value);
  } else if (column == "file") {
    row->file = std::string(value);
  } else if (column == "description") {
    row->metadata.description = std::string(value);
  } else if (column == "category") {
    row->metadata.category = std::string(value);
  } else if (column == "performer" || column == "subject") {
    row->metadata.performer = std::string(value);
  } else if (column == "tags") {
    for (absl::string_view tag : absl::StrSplit(value, ',', absl::SkipWhitespace())) {
      row->metadata.tags.push_back(std::string(absl::StripAsciiWhitespace(tag)));
    }
  } else if (column == "frames") {
    int64_t frames = 0;
    if (!value.empty() && !absl::SimpleAtoi(value, &frames)) {
      return absl::InvalidArgumentError(absl::StrCat("column 'frames': expected a whole number, found '", value, "'"));
    }
    if (!value.empty()) row->frames = frames;
  } else if (column == "fps") {
    double fps = 0;
    if (!value.empty() && !(absl::SimpleAtod(value, &fps) && std::isfinite(fps) && fps > 0)) {
      return absl::InvalidArgumentError(absl::StrCat("column 'fps': expected a positive rate, found '", value, "'"));
    }
    if (!value.empty()) row->fps = fps;
  } else if (!value.empty()) {
    row->metadata.attributes[std::string(column)] = std::string(value);
  }
  return absl::OkStatus();
}

// What every row must satisfy once read: it names a take, once, and its
// metadata is in bounds. `where` is "file:line" (TSV) or "file: entry N" (JSON).
absl::Status FinishRow(const std::string& where, MetadataTable::Row row, std::set<std::string>* seen,
                       MetadataTable* table) {
  if (row.id.empty() && row.file.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": the row names no take: expected an 'id' or 'file' value"));
  }
  if (absl::Status st = ValidateMetadata(row.metadata); !st.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", st.message()));
  }
  const std::string key = row.id.empty() ? "file " + row.file : "id " + row.id;
  if (!seen->insert(key).second) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": a second row for ", key));
  }
  table->rows.push_back(std::move(row));
  return absl::OkStatus();
}

absl::StatusOr<MetadataTable> ParseTsv(absl::string_view text, const std::string& path) {
  MetadataTable table;
  table.path = path;
  std::vector<absl::string_view> lines = absl::StrSplit(text, '\n');
  std::vector<std::string> columns;
  std::set<std::string> seen;
  int header_line = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    absl::string_view line = absl::StripSuffix(lines[i], "\r");
    const int number = static_cast<int>(i) + 1;
    const std::string where = absl::StrCat(path, ":", number);
    if (absl::StripAsciiWhitespace(line).empty() || absl::StartsWith(line, "#")) continue;
    std::vector<absl::string_view> cells = absl::StrSplit(line, '\t');
    if (columns.empty()) {
      header_line = number;
      for (absl::string_view c : cells) {
        const std::string name = absl::AsciiStrToLower(absl::StripAsciiWhitespace(c));
        if (!IsValidMetadataKey(name)) {
          return absl::InvalidArgumentError(absl::StrCat(where, ": header column '", c,
                                                         "': expected a name of 1 to 64 characters of A-Z a-z 0-9 _ . -"));
        }
        if (std::find(columns.begin(), columns.end(), name) != columns.end()) {
          return absl::InvalidArgumentError(absl::StrCat(where, ": column '", name, "' appears twice in the header"));
        }
        columns.push_back(name);
      }
      if (std::find(columns.begin(), columns.end(), "id") == columns.end() &&
          std::find(columns.begin(), columns.end(), "file") == columns.end()) {
        return absl::InvalidArgumentError(absl::StrCat(
            where, ": the header has no 'id' or 'file' column, so no row could name its take (found: ", line, ")"));
      }
      continue;
    }
    if (cells.size() != columns.size()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": expected ", columns.size(),
                                                     " tab-separated cells as the header on line ", header_line,
                                                     " has, found ", cells.size()));
    }
    MetadataTable::Row row;
    row.line = number;
    for (size_t c = 0; c < cells.size(); ++c) {
      if (absl::Status st = SetCell(columns[c], absl::StripAsciiWhitespace(cells[c]), &row); !st.ok()) {
        return absl::InvalidArgumentError(absl::StrCat(where, ": ", st.message()));
      }
    }
    if (absl::Status st = FinishRow(where, std::move(row), &seen, &table); !st.ok()) return st;
  }
  if (columns.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": empty: expected a header row"));
  return table;
}

// A JSON value as a cell's text: strings as they are, numbers and booleans
// as JSON writes them; arrays only for tags.
absl::StatusOr<std::string> JsonCell(const std::string& key, const nlohmann::json& value) {
  if (value.is_string()) return value.get<std::string>();
  if (value.is_number() || value.is_boolean()) return value.dump();
  if (value.is_null()) return std::string();
  if (key == "tags" && value.is_array()) {
    std::string joined;
    for (const nlohmann::json& tag : value) {
      if (!tag.is_string()) return absl::InvalidArgumentError("'tags': expected an array of strings");
      const std::string text = tag.get<std::string>();
      if (text.find(',') != std::string::npos || absl::StripAsciiWhitespace(text).empty()) {
        return absl::InvalidArgumentError(absl::StrCat("tag '", text, "': expected text without commas"));
      }
      absl::StrAppend(&joined, joined.empty() ? "" : ",", text);
    }
    return joined;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("'", key, "': expected a string or a number, found ", value.type_name()));
}

int LineOf(absl::string_view text, size_t byte) {
  byte = std::min(byte, text.size());
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<ptrdiff_t>(byte), '\n'));
}

// An array of objects, each naming its take with "id" or "file"; or an
// object whose keys are take ids and whose values are such objects.
absl::StatusOr<MetadataTable> ParseJson(absl::string_view text, const std::string& path) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::parse_error& e) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ":", LineOf(text, e.byte == 0 ? 0 : e.byte - 1), ": not valid JSON: ", e.what()));
  }
  if (!doc.is_array() && !doc.is_object()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": expected a JSON array of objects or an object of objects, found ", doc.type_name()));
  }
  MetadataTable table;
  table.path = path;
  std::set<std::string> seen;
  std::vector<std::pair<std::string, const nlohmann::json*>> entries;  // (id from the key, object)
  if (doc.is_array()) {
    for (const nlohmann::json& e : doc) entries.push_back({"", &e});
  } else {
    for (auto it = doc.begin(); it != doc.end(); ++it) entries.push_back({it.key(), &it.value()});
  }
  for (size_t i = 0; i < entries.size(); ++i) {
    const auto& [id, object] = entries[i];
    const std::string where =
        id.empty() ? absl::StrCat(path, ": entry ", i + 1) : absl::StrCat(path, ": entry '", id, "'");
    if (!object->is_object()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": expected an object, found ", object->type_name()));
    }
    MetadataTable::Row row;
    row.line = static_cast<int>(i) + 1;
    row.id = id;
    for (auto it = object->begin(); it != object->end(); ++it) {
      const std::string key = absl::AsciiStrToLower(it.key());
      if (!IsValidMetadataKey(key)) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": key '", it.key(), "': expected 1 to 64 characters of A-Z a-z 0-9 _ . -"));
      }
      absl::StatusOr<std::string> cell = JsonCell(key, it.value());
      if (!cell.ok()) return absl::InvalidArgumentError(absl::StrCat(where, ": ", cell.status().message()));
      if (absl::Status st = SetCell(key, *cell, &row); !st.ok()) {
        return absl::InvalidArgumentError(absl::StrCat(where, ": ", st.message()));
      }
    }
    if (absl::Status st = FinishRow(where, std::move(row), &seen, &table); !st.ok()) return st;
  }
  return table;
}

}  // namespace

absl::StatusOr<MetadataTable> ParseMetadataSidecar(absl::string_view text, const std::string& path) {
  const absl::string_view start = absl::StripLeadingAsciiWhitespace(text);
  if (absl::StartsWith(start, "[") || absl::StartsWith(start, "{")) return ParseJson(text, path);
  return ParseTsv(text, path);
}

absl::StatusOr<MetadataTable> ReadMetadataSidecar(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path, kMaxSidecarBytes, "metadata sidecar");
  if (!text.ok()) return text.status();
  return ParseMetadataSidecar(*text, path);
}

}  // namespace motionsearch
