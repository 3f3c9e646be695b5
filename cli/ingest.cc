// motionsearch add | remove: takes added to, replaced in or deleted from a
// living index (docs/repository.md). Embedded (--index DIR) this process is
// the index's one writer for the duration of the command (it fails while a
// server writes the folder); each command is one commit, acknowledged once
// it is durable.
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cli/verbs.h"
#include "common/body/rig_map.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "common/index/index_writer.h"
#include "common/index/motion_metadata.h"
#include "common/util/files.h"
#include "common/util/flags.h"

namespace motionsearch::cli {
namespace {

constexpr flags::Failure FailAdd{"motionsearch add"};
constexpr flags::Failure FailRemove{"motionsearch remove"};

const flags::VerbSpec kAddSpec = {
    "add",
    "--index DIR [--id ID] [--metadata FILE] [--rig-map MAP]... [--json] FILE|FOLDER...",
    "Adds takes to the index in DIR, or replaces the takes of the same ids, in one commit: encoded\n"
    "against the index's pattern library (no rebuild), each to the shard its id hashes to. Ids are\n"
    "the file stems, as `motionsearch index` gives them, or --id for a single file. The batch is\n"
    "atomic: when any file fails to import, nothing is added and every failure is listed. A copy of\n"
    "each file is kept in the index (DIR/sources/), so the take can be exported and re-indexed.\n"
    "The command returns once the commit is durable; a server serving DIR picks it up within its\n"
    "refresh interval. Per take it prints how well the library fits it (docs/repository.md).",
    {{"index", "DIR", "the index folder (motionsearch index --out DIR)"},
     {"id", "ID", "the take id, for a single file (default: the file's stem)"},
     {"metadata", "FILE", "a TSV or JSON sidecar of the takes' metadata, as `index --metadata` reads it "
                          "(docs/metadata.md); rows are matched by id or file name"},
     {"rig-map", "MAP", "a rig map file for takes on rigs inference cannot place (docs/rig-map.md); repeatable"},
     {"json", "", "print the commit as JSON"}}};

const flags::VerbSpec kRemoveSpec = {
    "remove",
    "--index DIR [--json] ID...",
    "Deletes takes from the index in DIR in one commit. When any id is not in the index, nothing is\n"
    "deleted and the missing ids are named. Returns once the commit is durable.",
    {{"index", "DIR", "the index folder"}, {"json", "", "print the commit as JSON"}}};

void PrintCommit(const CommitResult& result, bool json) {
  if (json) {
    nlohmann::json added = nlohmann::json::array();
    for (const TakeAdded& t : result.added) {
      added.push_back({{"id", t.id},
                       {"shard", t.shard},
                       {"replaced", t.replaced},
                       {"frames", t.frames},
                       {"seconds", t.seconds},
                       {"fit", {{"mean", t.fit.mean_fit()}, {"outliers", t.fit.outlier_share()}, {"segments", t.fit.segments}}}});
    }
    const nlohmann::json out = {{"generation", result.generation}, {"added", added}, {"removed", result.removed}};
    std::printf("%s\n", out.dump(2).c_str());
    return;
  }
  for (const TakeAdded& t : result.added) {
    std::printf("%s %s: shard %d, %lld frames (%.1f s), library fit %.2f (%.0f%% of %lld segments beyond the radius)\n",
                t.replaced ? "replaced" : "added", t.id.c_str(), t.shard, static_cast<long long>(t.frames), t.seconds,
                t.fit.mean_fit(), 100 * t.fit.outlier_share(), static_cast<long long>(t.fit.segments));
  }
  for (const std::string& id : result.removed) std::printf("removed %s\n", id.c_str());
  std::printf("committed generation %lld\n", static_cast<long long>(result.generation));
}

// The takes of `files` with their bytes (an .amc with its ASF).
absl::StatusOr<std::vector<NewTake>> ReadTakes(const std::vector<std::string>& files,
                                               const std::optional<std::string>& id, const MetadataTable& metadata) {
  const std::vector<std::string> ids = MotionIds(files);
  std::vector<NewTake> takes;
  for (size_t i = 0; i < files.size(); ++i) {
    NewTake take;
    take.id = id ? *id : ids[i];
    take.file_name = files[i];
    if (const MetadataTable::Row* row = metadata.Find(take.id, files[i])) take.metadata = row->metadata;
    absl::StatusOr<std::string> content = ReadFileToString(files[i], int64_t{1} << 30, "");
    if (!content.ok()) return content.status();
    take.content = *std::move(content);
    if (std::filesystem::path(files[i]).extension() == ".amc") {
      absl::StatusOr<std::string> asf_path = FindAsfForAmc(files[i]);
      if (!asf_path.ok()) return asf_path.status();
      absl::StatusOr<std::string> asf = ReadFileToString(*asf_path, int64_t{1} << 26, "");
      if (!asf.ok()) return asf.status();
      take.asf_content = *std::move(asf);
    }
    takes.push_back(std::move(take));
  }
  return takes;
}

}  // namespace

int RunAdd(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(kAddSpec, argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  const std::optional<std::string> dir = args->Get("index");
  if (!dir || dir->empty()) return FailAdd("--index DIR is required", 2);
  if (args->positional().empty()) return FailAdd("give the files or folders of the takes to add", 2);
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles(args->positional());
  if (!files.ok()) return FailAdd(files.status().message(), 2);
  if (files->empty()) return FailAdd(absl::StrCat("no ", kMotionFileExtensions, " files found"), 2);
  const std::optional<std::string> id = args->Get("id");
  if (id && files->size() != 1) return FailAdd("--id names one take: give one file with it", 2);
  absl::StatusOr<std::vector<RigMap>> maps = ReadRigMapFiles(args->GetAll("rig-map"));
  if (!maps.ok()) return FailAdd(maps.status().message(), 2);
  MetadataTable metadata;
  if (std::optional<std::string> sidecar = args->Get("metadata")) {
    absl::StatusOr<MetadataTable> read = ReadMetadataSidecar(*sidecar);
    if (!read.ok()) return FailAdd(read.status().message(), 2);
    metadata = *std::move(read);
  }
  absl::StatusOr<std::vector<NewTake>> takes = ReadTakes(*files, id, metadata);
  if (!takes.ok()) return FailAdd(takes.status().message());
  WriterOptions options;
  options.rig_maps = *std::move(maps);
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(*dir, options);
  if (!writer.ok()) return FailAdd(writer.status().message());
  absl::StatusOr<CommitResult> result = (*writer)->Add(*std::move(takes));
  if (!result.ok()) return FailAdd(result.status().message());
  PrintCommit(*result, args->Has("json"));
  // Small segments are merged before the writer lets go of the folder.
  if (absl::StatusOr<int> merged = (*writer)->MergeIfNeeded(); !merged.ok()) {
    return FailAdd(absl::StrCat("the takes were added, but merging segments failed: ", merged.status().message()));
  }
  return 0;
}

int RunRemove(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(kRemoveSpec, argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  const std::optional<std::string> dir = args->Get("index");
  if (!dir || dir->empty()) return FailRemove("--index DIR is required", 2);
  if (args->positional().empty()) return FailRemove("give the ids of the takes to remove", 2);
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(*dir);
  if (!writer.ok()) return FailRemove(writer.status().message());
  absl::StatusOr<CommitResult> result = (*writer)->Remove(args->positional());
  if (!result.ok()) return FailRemove(result.status().message());
  PrintCommit(*result, args->Has("json"));
  if (absl::StatusOr<int> merged = (*writer)->MergeIfNeeded(); !merged.ok()) {
    return FailRemove(absl::StrCat("the takes were removed, but merging segments failed: ", merged.status().message()));
  }
  return 0;
}

}  // namespace motionsearch::cli
