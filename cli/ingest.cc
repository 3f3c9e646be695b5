// motionsearch add | remove | reindex: takes added to, replaced in or deleted
// from a living index, and its library rebuilt (docs/repository.md). Embedded (--index DIR) this process is
// the index's one writer for the duration of the command (it fails while a
// server writes the folder); with --server ADDR the cluster's writer
// coordinator (started with --writer) commits them. Each command is one
// commit, acknowledged once it is durable.
#include <cstdio>
#include <filesystem>
#include <optional>
#include <thread>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/numbers.h"
#include "cli/remote.h"
#include "cli/verbs.h"
#include "common/body/rig_map.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "common/index/index_writer.h"
#include "common/index/motion_metadata.h"
#include "common/util/files.h"
#include "common/util/flags.h"
#include "proto/wire.h"

namespace motionsearch::cli {
namespace {

constexpr flags::Failure FailAdd{"motionsearch add"};
constexpr flags::Failure FailRemove{"motionsearch remove"};

const flags::VerbSpec kAddSpec = {
    "add",
    "(--index DIR [--rig-map MAP]... | --server HOST:PORT [client flags] [--deadline-ms N]) [--id ID]\n"
    "    [--metadata FILE] [--json] FILE|FOLDER...",
    "Adds takes to the index in DIR, or replaces the takes of the same ids, in one commit: encoded\n"
    "against the index's pattern library (no rebuild), each to the shard its id hashes to. Ids are\n"
    "the file stems, as `motionsearch index` gives them, or --id for a single file. The batch is\n"
    "atomic: when any file fails to import, nothing is added and every failure is listed. A copy of\n"
    "each file is kept in the index (DIR/sources/), so the take can be exported and re-indexed.\n"
    "The command returns once the commit is durable; a server serving DIR picks it up within its\n"
    "refresh interval. Per take it prints how well the library fits it (docs/repository.md).\n"
    "With --server, the files are sent to the cluster's writer coordinator (started with --writer),\n"
    "which commits them the same way (its --rig-map flags apply); exit 1 with its message on error.",
    {{"index", "DIR", "the index folder (motionsearch index --out DIR)"},
     {"server", "HOST:PORT", "the cluster's writer coordinator, instead of --index"},
     {"deadline-ms", "N", "with --server: the call's deadline (default 10000); a commit once started is not "
                          "cancelled"},
     {"id", "ID", "the take id, for a single file (default: the file's stem)"},
     {"metadata", "FILE", "a TSV or JSON sidecar of the takes' metadata, as `index --metadata` reads it "
                          "(docs/metadata.md); rows are matched by id or file name"},
     {"rig-map", "MAP", "a rig map file for takes on rigs inference cannot place (docs/rig-map.md); repeatable"},
     {"json", "", "print the commit as JSON"}}};

const flags::VerbSpec kRemoveSpec = {
    "remove",
    "(--index DIR | --server HOST:PORT [client flags] [--deadline-ms N]) [--json] ID...",
    "Deletes takes from the index in DIR (or, with --server, through the cluster's writer coordinator)\n"
    "in one commit. When any id is not in the index, nothing is deleted and the missing ids are named.\n"
    "Returns once the commit is durable.",
    {{"index", "DIR", "the index folder"},
     {"server", "HOST:PORT", "the cluster's writer coordinator, instead of --index"},
     {"deadline-ms", "N", "with --server: the call's deadline (default 10000)"},
     {"json", "", "print the commit as JSON"}}};

const flags::VerbSpec kReindexSpec = {
    "reindex",
    "(--index DIR [--rig-map MAP]... | --server HOST:PORT [client flags] [--deadline-ms N]) [--threads N] [--json]",
    "Builds a new pattern library from every live take of the index in DIR, with the parameters of\n"
    "the current one, and commits one generation in which every shard holds all its takes encoded\n"
    "against it (docs/repository.md, \"Reindex\"). Run it when `motionsearch status` shows the takes\n"
    "added since the last build fitting the library much worse than the ones it was built from.\n"
    "Each take is read again from its source file (added takes from DIR/sources/, indexed ones from\n"
    "where `motionsearch index` read them); when any no longer reads, nothing changes and each is\n"
    "named. Servers keep answering from the generation before until they load the new one, and\n"
    "calls encoded against the old library are still answered after. With --server, the cluster's\n"
    "writer coordinator reindexes (adds and removes go on meanwhile) and then encodes queries\n"
    "against the new library.",
    {{"index", "DIR", "the index folder"},
     {"server", "HOST:PORT", "the cluster's writer coordinator, instead of --index"},
     {"deadline-ms", "N", "with --server: the call's deadline (default 3600000); a reindex once started runs "
                          "to its end"},
     {"rig-map", "MAP", "rig map files the takes were indexed with (docs/rig-map.md); repeatable"},
     {"threads", "N", "with --index: threads for the build (default: the machine's cores)"},
     {"json", "", "print the result as JSON"}}};

// The spec with the client's security flags (rpc/client.h) for --server.
flags::VerbSpec WithClientFlags(flags::VerbSpec spec) {
  for (flags::FlagSpec& f : RemoteSecurityFlags()) spec.flags.push_back(std::move(f));
  return spec;
}

// Exactly one of --index and --server; for --server, the client options.
absl::StatusOr<std::optional<RemoteOptions>> RemoteIfServer(const flags::Args& args) {
  if (args.Has("index") == args.Has("server")) {
    return absl::InvalidArgumentError("give exactly one of --index DIR and --server HOST:PORT");
  }
  if (!args.Has("server")) return std::optional<RemoteOptions>();
  RemoteOptions remote;
  if (absl::Status st = RemoteSecurityFromArgs(args, &remote); !st.ok()) return st;
  remote.server = *args.Get("server");
  if (remote.server.empty()) return absl::InvalidArgumentError("--server takes HOST:PORT");
  if (std::optional<std::string> v = args.Get("deadline-ms");
      v && (!absl::SimpleAtoi(*v, &remote.deadline_ms) || remote.deadline_ms < 1)) {
    return absl::InvalidArgumentError("--deadline-ms takes a whole number of milliseconds, at least 1");
  }
  return std::optional<RemoteOptions>(std::move(remote));
}

// A writer coordinator's answer as the embedded writer's.
CommitResult CommitFromWire(const v1::AddMotionsResponse& response) {
  CommitResult result;
  result.generation = response.generation();
  for (const v1::AddedTakeResult& t : response.takes()) {
    TakeAdded added;
    added.id = t.id();
    added.shard = t.shard();
    added.replaced = t.replaced();
    added.frames = t.frames();
    added.seconds = t.seconds();
    added.fit = wire::DriftFromWire(t.fit());
    added.fit.takes = 1;
    result.added.push_back(std::move(added));
  }
  return result;
}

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
  std::optional<flags::Args> args =
      flags::ParseOrExit(WithClientFlags(kAddSpec), argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  absl::StatusOr<std::optional<RemoteOptions>> remote = RemoteIfServer(*args);
  if (!remote.ok()) return FailAdd(remote.status().message(), 2);
  const std::optional<std::string> dir = args->Get("index");
  if (!*remote && dir->empty()) return FailAdd("--index takes the index folder", 2);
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
  if (*remote) {
    if (!maps->empty()) return FailAdd("--rig-map is the writer coordinator's flag with --server", 2);
    v1::AddMotionsRequest request;
    for (NewTake& t : *takes) {
      v1::AddedTake* take = request.add_takes();
      take->set_id(t.id);
      take->mutable_file()->set_name(t.file_name);
      take->mutable_file()->set_content(std::move(t.content));
      take->mutable_file()->set_asf_content(std::move(t.asf_content));
      wire::ToWire(t.metadata, take->mutable_metadata());
    }
    absl::StatusOr<v1::AddMotionsResponse> response = AddRemote(**remote, request);
    if (!response.ok()) return FailAdd(response.status().message());
    PrintCommit(CommitFromWire(*response), args->Has("json"));
    return 0;
  }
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
  std::optional<flags::Args> args =
      flags::ParseOrExit(WithClientFlags(kRemoveSpec), argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  absl::StatusOr<std::optional<RemoteOptions>> remote = RemoteIfServer(*args);
  if (!remote.ok()) return FailRemove(remote.status().message(), 2);
  if (args->positional().empty()) return FailRemove("give the ids of the takes to remove", 2);
  if (*remote) {
    v1::RemoveMotionsRequest request;
    for (const std::string& id : args->positional()) request.add_ids(id);
    absl::StatusOr<v1::RemoveMotionsResponse> response = RemoveRemote(**remote, request);
    if (!response.ok()) return FailRemove(response.status().message());
    CommitResult result;
    result.generation = response->generation();
    result.removed.assign(response->removed().begin(), response->removed().end());
    PrintCommit(result, args->Has("json"));
    return 0;
  }
  const std::optional<std::string> dir = args->Get("index");
  if (dir->empty()) return FailRemove("--index takes the index folder", 2);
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

namespace {

constexpr flags::Failure FailReindex{"motionsearch reindex"};

ReindexResult ReindexFromWire(const v1::ReindexResponse& r) {
  ReindexResult result;
  result.generation = r.generation();
  result.old_library_id = r.old_library_id();
  result.library_id = r.library_id();
  result.takes = r.takes();
  result.caught_up = r.caught_up();
  result.fit_before = wire::DriftFromWire(r.fit_before());
  result.fit = wire::DriftFromWire(r.fit());
  result.seconds = r.seconds();
  return result;
}

void PrintReindex(const ReindexResult& r, bool json) {
  const auto fit_json = [](const DriftStats& d) {
    return nlohmann::json{{"mean", d.mean_fit()}, {"outliers", d.outlier_share()}, {"segments", d.segments},
                          {"takes", d.takes}};
  };
  if (json) {
    const nlohmann::json out = {{"generation", r.generation}, {"old_library_id", r.old_library_id},
                                {"library_id", r.library_id}, {"takes", r.takes},
                                {"caught_up", r.caught_up},   {"fit_before", fit_json(r.fit_before)},
                                {"fit", fit_json(r.fit)},     {"seconds", r.seconds}};
    std::printf("%s\n", out.dump(2).c_str());
    return;
  }
  std::printf("reindexed %lld takes (%lld added or replaced meanwhile) in %.1f s\n", static_cast<long long>(r.takes),
              static_cast<long long>(r.caught_up), r.seconds);
  std::printf("library %s -> %s\n", r.old_library_id.c_str(), r.library_id.c_str());
  std::printf("library fit %.2f (%.0f%% of segments beyond the radius) -> %.2f (%.0f%%)\n", r.fit_before.mean_fit(),
              100 * r.fit_before.outlier_share(), r.fit.mean_fit(), 100 * r.fit.outlier_share());
  std::printf("committed generation %lld\n", static_cast<long long>(r.generation));
}

}  // namespace

int RunReindex(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(WithClientFlags(kReindexSpec), argv, &exit_code);
  if (!args) return exit_code;
  absl::StatusOr<std::optional<RemoteOptions>> remote = RemoteIfServer(*args);
  if (!remote.ok()) return FailReindex(remote.status().message(), 2);
  // A reindex of a large repository takes minutes: an hour unless told.
  if (*remote && !args->Has("deadline-ms")) (*remote)->deadline_ms = 3'600'000;
  absl::StatusOr<std::vector<RigMap>> maps = ReadRigMapFiles(args->GetAll("rig-map"));
  if (!maps.ok()) return FailReindex(maps.status().message(), 2);
  if (*remote) {
    if (!maps->empty()) return FailReindex("--rig-map is the writer coordinator's flag with --server", 2);
    absl::StatusOr<v1::ReindexResponse> response = ReindexRemote(**remote);
    if (!response.ok()) return FailReindex(response.status().message());
    PrintReindex(ReindexFromWire(*response), args->Has("json"));
    return 0;
  }
  const std::optional<std::string> dir = args->Get("index");
  if (dir->empty()) return FailReindex("--index takes the index folder", 2);
  WriterOptions options;
  options.rig_maps = *std::move(maps);
  options.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  if (std::optional<std::string> v = args->Get("threads");
      v && (!absl::SimpleAtoi(*v, &options.threads) || options.threads < 1 || options.threads > 256)) {
    return FailReindex("--threads takes a whole number from 1 to 256", 2);
  }
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(*dir, options);
  if (!writer.ok()) return FailReindex(writer.status().message());
  absl::StatusOr<ReindexResult> result = (*writer)->Reindex();
  if (!result.ok()) return FailReindex(result.status().message());
  PrintReindex(*result, args->Has("json"));
  return 0;
}

}  // namespace motionsearch::cli
