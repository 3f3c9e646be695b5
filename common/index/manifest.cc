#include "common/index/manifest.h"

#include <filesystem>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/util/files.h"

namespace motionsearch {

absl::StatusOr<IndexManifest> ReadIndexManifest(const std::string& dir) {
  namespace fs = std::filesystem;
  const std::string path = (fs::path(dir) / kManifestFileName).string();
  absl::StatusOr<std::string> text = ReadFileToString(path, int64_t{1} << 24, "");
  if (!text.ok()) return absl::NotFoundError(absl::StrCat(dir, " is not a complete index (", text.status().message(), ")"));
  const nlohmann::json m = nlohmann::json::parse(*text, nullptr, /*allow_exceptions=*/false);
  const auto is_string_at = [](const nlohmann::json& j, const char* key) {
    return j.is_object() && j.contains(key) && j[key].is_string();
  };
  if (m.is_discarded() || !m.is_object() || !m.contains("library") || !is_string_at(m["library"], "id") ||
      !m.contains("shards") || !m["shards"].is_array() || m["shards"].empty()) {
    return absl::DataLossError(absl::StrCat(path, ": not a motion-search index manifest"));
  }
  IndexManifest out;
  const nlohmann::json& library = m["library"];
  out.library_path = (fs::path(dir) / (is_string_at(library, "file") ? library["file"].get<std::string>()
                                                                      : std::string(kLibraryFileName)))
                         .string();
  out.library_id = library["id"].get<std::string>();
  for (const nlohmann::json& s : m["shards"]) {
    if (!is_string_at(s, "file")) return absl::DataLossError(absl::StrCat(path, ": a shard entry without a file"));
    out.shard_paths.push_back((fs::path(dir) / s["file"].get<std::string>()).string());
  }
  return out;
}

}  // namespace motionsearch
