// motionsearch add | remove: takes into and out of a living index
// (docs/repository.md) through a cluster's writer coordinator (--server);
// each call is one commit, acknowledged once durable.
#include <filesystem>
#include <iostream>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "cli/remote.h"
#include "cli/verbs.h"
#include "common/util/flags.h"

namespace motionsearch::cli {
namespace {

constexpr char kServerUsage[] =
    "--server HOST:PORT [--tls-ca FILE] [--tls-cert FILE --tls-key FILE] [--token-file FILE] [--insecure]\n"
    "    [--deadline-ms N] [--json]";

flags::VerbSpec AddSpec() {
  flags::VerbSpec spec = {
      "add",
      absl::StrCat("FILE... [--id ID] ", kServerUsage),
      "Adds motion files (.bvh, or .amc beside its .asf) to a living index through the cluster's writer\n"
      "coordinator (started with --writer), in one commit: all of them or, when any file does not import\n"
      "or an id is invalid, none (the error lists each). A take's id is its file's stem unless --id names\n"
      "it (one file only); a live id is replaced. Prints per take its id, shard, whether it replaced one,\n"
      "its frames and seconds and how well the library fits it (docs/repository.md), then the generation\n"
      "that holds the commit; shards serve it within their refresh interval.",
      {{"server", "HOST:PORT", "the cluster's writer coordinator"},
       {"id", "ID", "the take's id (with one file); default: the file's stem"},
       {"deadline-ms", "N", "the call's deadline (default 10000); a commit once started is not cancelled"},
       {"json", "", "print the answer as JSON"}}};
  for (flags::FlagSpec& f : RemoteSecurityFlags()) spec.flags.push_back(std::move(f));
  return spec;
}

flags::VerbSpec RemoveSpec() {
  flags::VerbSpec spec = {
      "remove",
      absl::StrCat("ID... ", kServerUsage),
      "Deletes takes from a living index through the cluster's writer coordinator, in one commit: when any\n"
      "id is not live, nothing is removed (NOT_FOUND, naming them). Prints the ids removed and the\n"
      "generation that holds the commit.",
      {{"server", "HOST:PORT", "the cluster's writer coordinator"},
       {"deadline-ms", "N", "the call's deadline (default 10000)"},
       {"json", "", "print the answer as JSON"}}};
  for (flags::FlagSpec& f : RemoteSecurityFlags()) spec.flags.push_back(std::move(f));
  return spec;
}

// --server, the security flags and --deadline-ms; the exit code 2 on bad usage.
absl::Status RemoteFromArgs(const flags::Args& args, RemoteOptions* remote) {
  if (absl::Status st = RemoteSecurityFromArgs(args, remote); !st.ok()) return st;
  if (std::optional<std::string> v = args.Get("server")) remote->server = *v;
  if (remote->server.empty()) return absl::InvalidArgumentError("--server HOST:PORT is required (see --help)");
  if (std::optional<std::string> v = args.Get("deadline-ms");
      v && (!absl::SimpleAtoi(*v, &remote->deadline_ms) || remote->deadline_ms < 1)) {
    return absl::InvalidArgumentError("--deadline-ms takes a whole number of milliseconds, at least 1");
  }
  return absl::OkStatus();
}

nlohmann::json AddJson(const v1::AddMotionsResponse& response) {
  nlohmann::json takes = nlohmann::json::array();
  for (const v1::AddedTakeResult& t : response.takes()) {
    takes.push_back({{"id", t.id()},
                     {"shard", t.shard()},
                     {"replaced", t.replaced()},
                     {"frames", t.frames()},
                     {"seconds", t.seconds()},
                     {"fit",
                      {{"mean_fit", t.fit().mean_fit()},
                       {"outlier_share", t.fit().outlier_share()},
                       {"segments", t.fit().segments()}}}});
  }
  return {{"generation", response.generation()}, {"takes", takes}};
}

}  // namespace

int RunAdd(const std::vector<std::string>& argv) {
  constexpr flags::Failure Fail{"motionsearch add"};
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(AddSpec(), argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  RemoteOptions remote;
  if (absl::Status st = RemoteFromArgs(*args, &remote); !st.ok()) return Fail(st.message(), 2);
  const std::vector<std::string>& files = args->positional();
  if (files.empty()) return Fail("give at least one motion file to add (see --help)", 2);
  const std::optional<std::string> id = args->Get("id");
  if (id && files.size() != 1) return Fail("--id names one take: give exactly one file with it", 2);
  v1::AddMotionsRequest request;
  for (const std::string& file : files) {
    v1::AddedTake* take = request.add_takes();
    take->set_id(id ? *id : std::filesystem::path(file).stem().string());
    if (absl::Status st = MotionFileToWire(file, take->mutable_file()); !st.ok()) return Fail(st.message());
  }
  absl::StatusOr<v1::AddMotionsResponse> response = AddRemote(remote, request);
  if (!response.ok()) return Fail(response.status().message());
  if (args->Has("json")) {
    std::cout << AddJson(*response).dump(2) << "\n";
    return 0;
  }
  for (const v1::AddedTakeResult& t : response->takes()) {
    absl::PrintF("%s  shard %d  %s  %d frames, %.2f s  fit %.3f (%.1f%% of %d segments outside the library)\n",
                 t.id(), t.shard(), t.replaced() ? "replaced" : "added", t.frames(), t.seconds(), t.fit().mean_fit(),
                 100 * t.fit().outlier_share(), t.fit().segments());
  }
  absl::PrintF("generation %d\n", response->generation());
  return 0;
}

int RunRemove(const std::vector<std::string>& argv) {
  constexpr flags::Failure Fail{"motionsearch remove"};
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(RemoveSpec(), argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  RemoteOptions remote;
  if (absl::Status st = RemoteFromArgs(*args, &remote); !st.ok()) return Fail(st.message(), 2);
  if (args->positional().empty()) return Fail("give at least one take id to remove (see --help)", 2);
  v1::RemoveMotionsRequest request;
  for (const std::string& id : args->positional()) request.add_ids(id);
  absl::StatusOr<v1::RemoveMotionsResponse> response = RemoveRemote(remote, request);
  if (!response.ok()) return Fail(response.status().message());
  if (args->Has("json")) {
    nlohmann::json removed = nlohmann::json::array();
    for (const std::string& id : response->removed()) removed.push_back(id);
    std::cout << nlohmann::json{{"generation", response->generation()}, {"removed", removed}}.dump(2) << "\n";
    return 0;
  }
  for (const std::string& id : response->removed()) absl::PrintF("%s  removed\n", id);
  absl::PrintF("generation %d\n", response->generation());
  return 0;
}

}  // namespace motionsearch::cli
