// motionsearch status: a cluster's state as its coordinator sees it; exits 0
// only when every shard has a serving replica, so a launcher can poll it.
#include <iostream>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "common/util/flags.h"
#include "cli/remote.h"
#include "cli/verbs.h"

namespace motionsearch::cli {
namespace {

const flags::VerbSpec kSpec = {
    "status",
    "--server HOST:PORT [--tls-ca FILE] [--tls-cert FILE --tls-key FILE] [--token-file FILE] [--insecure]\n"
    "    [--deadline-ms N] [--json]",
    "Prints the cluster's status from its coordinator: the library id, every shard's replicas and\n"
    "whether each serves (and if not, why), and the motion count. Exits 0 when every shard has a\n"
    "serving replica, 1 otherwise or when the coordinator cannot be reached.",
    {{"server", "HOST:PORT", "the cluster's coordinator"},
     {"deadline-ms", "N", "the call's deadline (default 10000)"},
     {"json", "", "print the status as JSON"}}};

flags::VerbSpec Spec() {
  flags::VerbSpec spec = kSpec;
  for (flags::FlagSpec& f : RemoteSecurityFlags()) spec.flags.push_back(std::move(f));
  return spec;
}

constexpr flags::Failure Fail{"motionsearch status"};

nlohmann::json StatusJson(const v1::ClusterStatus& status) {
  nlohmann::json shards = nlohmann::json::array();
  for (const v1::ShardStatus& s : status.shards()) {
    nlohmann::json replicas = nlohmann::json::array();
    for (const v1::ReplicaStatus& r : s.replicas()) {
      replicas.push_back({{"address", r.address()}, {"serving", r.serving()}, {"error", r.error()},
                          {"num_motions", r.num_motions()}, {"generation", r.generation()}});
    }
    shards.push_back({{"shard", s.shard()}, {"replicas", replicas}});
  }
  return {{"library_id", status.library_id()}, {"num_shards", status.num_shards()},
          {"num_motions", status.num_motions()}, {"healthy", status.healthy()}, {"shards", shards}};
}

void PrintStatus(const v1::ClusterStatus& status) {
  absl::PrintF("library %s: %d shards, %d motions, %s\n", status.library_id(), status.num_shards(),
               status.num_motions(), status.healthy() ? "healthy" : "NOT HEALTHY");
  for (const v1::ShardStatus& s : status.shards()) {
    for (const v1::ReplicaStatus& r : s.replicas()) {
      if (r.serving()) {
        absl::PrintF("shard %d  %-24s serving, %d motions, generation %d\n", s.shard(), r.address(),
                     r.num_motions(), r.generation());
      } else {
        absl::PrintF("shard %d  %-24s NOT SERVING: %s\n", s.shard(), r.address(), r.error());
      }
    }
  }
}

}  // namespace

int RunStatus(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(Spec(), argv, &exit_code);
  if (!args) return exit_code;
  RemoteOptions remote;
  if (absl::Status st = RemoteSecurityFromArgs(*args, &remote); !st.ok()) return Fail(st.message(), 2);
  if (std::optional<std::string> v = args->Get("server")) remote.server = *v;
  if (remote.server.empty()) return Fail("--server HOST:PORT is required (see --help)", 2);
  if (std::optional<std::string> v = args->Get("deadline-ms");
      v && (!absl::SimpleAtoi(*v, &remote.deadline_ms) || remote.deadline_ms < 1)) {
    return Fail("--deadline-ms takes a whole number of milliseconds, at least 1", 2);
  }
  absl::StatusOr<v1::ClusterStatus> status = ClusterStatusRemote(remote);
  if (!status.ok()) return Fail(status.status().message());
  if (args->Has("json")) {
    std::cout << StatusJson(*status).dump(2) << "\n";
  } else {
    PrintStatus(*status);
  }
  return status->healthy() ? 0 : 1;
}

}  // namespace motionsearch::cli
