// motionsearch-shard: serves one shard of an index over gRPC
// (motionsearch.v1.ShardService, plus health and reflection).
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/flags.h"
#include "common/index/generations.h"
#include "common/search/live_index.h"
#include "rpc/metrics.h"
#include "rpc/serve.h"
#include "rpc/server_main.h"
#include "shard/shard_service.h"

namespace motionsearch::shard {
namespace {

flags::VerbSpec Spec() {
  flags::VerbSpec spec{
      "motionsearch-shard",
      "--index DIR (--shard S | --shard-from-hostname) [--listen ADDR] [--port-file FILE] [--max-message-mb N]\n"
      "    [--metrics-listen ADDR [--metrics-port-file FILE]]\n"
      "    (--tls-cert FILE --tls-key FILE [--tls-client-ca FILE [--allowed-client-identity NAME]...] | --insecure)\n"
      "    [--reflection] [--max-inflight-mb N] [--refresh-ms N]",
      "Serves shard S of an index folder (motionsearch index --out): loads the pattern library and only\n"
      "that shard's file, and answers the coordinator's ShardService calls. With --shard-from-hostname,\n"
      "S is the trailing number of $HOSTNAME modulo the index's shard count, so the pods k, k+N, ... of\n"
      "a Kubernetes StatefulSet are the replicas of shard k. It serves TLS, mutual with --tls-client-ca\n"
      "(and only to the coordinator's identity with --allowed-client-identity), or plaintext with\n"
      "--insecure on a loopback address only (docs/security.md). A living index (docs/repository.md) is\n"
      "followed: every --refresh-ms the folder's newest generation is loaded if it is new (only the\n"
      "segments it adds are read), and each call is answered wholly from one generation, which the\n"
      "answer names. SIGTERM or SIGINT stops it gracefully.",
      {{"index", "DIR", "the index folder (its generation files, library and segments: docs/index-format.md)"},
       {"shard", "S", "the shard to serve, from 0"},
       {"shard-from-hostname", "", "S = trailing number of $HOSTNAME mod the shard count"},
       {"max-inflight-mb", "N", "the memory all Search calls in flight may reserve at once, MB (default 512; "
                                "docs/limits.md)"},
       {"refresh-ms", "N", "how often the index folder is checked for a new generation, ms (default 1000)"}},
  };
  for (flags::FlagSpec& f : rpc::ServeFlags()) spec.flags.push_back(std::move(f));
  return spec;
}

constexpr flags::Failure Fail{"motionsearch-shard"};

// The shard count of the folder's newest generation that reads.
absl::StatusOr<int> NumShardsOf(const std::string& dir) {
  absl::StatusOr<std::vector<int64_t>> numbers = ListGenerations(dir);
  if (!numbers.ok()) return numbers.status();
  absl::Status last;
  for (int64_t n : *numbers) {
    absl::StatusOr<Generation> g = ReadGeneration((std::filesystem::path(dir) / GenerationFileName(n)).string());
    if (g.ok()) return g->num_shards();
    last = g.status();
  }
  return last;
}

std::string HostName() {
  if (const char* env = std::getenv("HOSTNAME"); env != nullptr && *env != '\0') return env;
  char name[256] = {};
  if (gethostname(name, sizeof(name) - 1) != 0) return "";
  return name;
}

int Run(const flags::Args* args) {
  const std::optional<std::string> dir = args->Get("index");
  if (!dir) return Fail("--index DIR is required (see --help)", 2);
  if (args->Has("shard") == args->Has("shard-from-hostname")) {
    return Fail("give exactly one of --shard S and --shard-from-hostname", 2);
  }
  absl::StatusOr<rpc::ServeOptions> serve = rpc::ServeOptionsFromArgs(*args);
  if (!serve.ok()) return Fail(serve.status().message(), 2);

  int shard = 0;
  if (std::optional<std::string> v = args->Get("shard")) {
    if (!absl::SimpleAtoi(*v, &shard) || shard < 0) return Fail("--shard takes a shard number from 0", 2);
  } else {
    absl::StatusOr<int> num_shards = NumShardsOf(*dir);
    if (!num_shards.ok()) return Fail(num_shards.status().message());
    absl::StatusOr<int> s = ShardFromHostname(HostName(), *num_shards);
    if (!s.ok()) return Fail(s.status().message(), 2);
    shard = *s;
  }
  int64_t refresh_ms = 1000;
  if (std::optional<std::string> v = args->Get("refresh-ms")) {
    if (!absl::SimpleAtoi(*v, &refresh_ms) || refresh_ms < 1 || refresh_ms > 86'400'000) {
      return Fail("--refresh-ms takes milliseconds from 1 to 86400000", 2);
    }
  }
  absl::StatusOr<std::unique_ptr<LiveIndex>> live = LiveIndex::Open(*dir, shard);
  if (!live.ok()) return Fail(live.status().message());
  {
    const std::shared_ptr<const EmbeddedIndex> snapshot = (*live)->current();
    const ShardIndex& index = snapshot->shards().front()->shard();
    absl::FPrintF(stderr, "motionsearch-shard: shard %d of %d, %d motions, library %s, generation %d\n", index.shard,
                  index.num_shards, index.motions.size(), snapshot->library().id(), snapshot->generation());
  }

  absl::StatusOr<std::unique_ptr<rpc::ServerMetrics>> metrics = rpc::StartMetrics(*serve);
  if (!metrics.ok()) return Fail(metrics.status().message());
  serve->metrics = metrics->get();
  ShardServiceOptions service_options;
  if (std::optional<std::string> v = args->Get("max-inflight-mb")) {
    int64_t mb = 0;
    if (!absl::SimpleAtoi(*v, &mb) || mb < 1 || mb > 1'000'000) {
      return Fail("--max-inflight-mb takes a whole number from 1 to 1000000", 2);
    }
    service_options.max_inflight_bytes = mb << 20;
  }
  ShardService service(live->get(), service_options);
  (*metrics)->SetInFlightBytesSource([&service] { return service.in_flight_bytes(); });
  absl::Status st;
  {
    // Health stays SERVING across refreshes: a refresh swaps the snapshot, calls never wait for it.
    RefreshThread refresh(live->get(), std::chrono::milliseconds(refresh_ms));
    st = rpc::ServeUntilSignal(*serve, {{&service, v1::ShardService::service_full_name()}});
  }
  (*metrics)->SetInFlightBytesSource(nullptr);  // the service goes first
  if (!st.ok()) return Fail(st.message());
  return 0;
}

}  // namespace
}  // namespace motionsearch::shard

int main(int argc, char** argv) {
  return motionsearch::rpc::ServerMain(argc, argv, motionsearch::shard::Spec, motionsearch::shard::Run);
}
