#include "common/index/manifest.h"

#include <filesystem>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/index/generations.h"

namespace motionsearch {

absl::StatusOr<IndexManifest> ReadIndexManifest(const std::string& dir) {
  namespace fs = std::filesystem;
  absl::StatusOr<std::vector<int64_t>> numbers = ListGenerations(dir);
  if (!numbers.ok()) return numbers.status();
  std::vector<std::string> failures;
  for (int64_t n : *numbers) {
    absl::StatusOr<Generation> g = ReadGeneration((fs::path(dir) / GenerationFileName(n)).string());
    if (!g.ok()) {
      failures.push_back(std::string(g.status().message()));
      continue;
    }
    IndexManifest out;
    out.library_path = (fs::path(dir) / g->library_file).string();
    out.library_id = g->library_id;
    out.shard_count = g->num_shards();
    out.generation = g->number;
    out.live_motions = g->live_motions();
    return out;
  }
  return absl::DataLossError(absl::StrCat(dir, ": no generation file reads:\n  ", absl::StrJoin(failures, "\n  ")));
}

}  // namespace motionsearch
