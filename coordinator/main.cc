// motionsearch-coordinator: the cluster's public gRPC server
// (motionsearch.v1.MotionSearch, plus health and reflection).
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <tuple>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/flags.h"
#include "common/search/match_defaults.h"
#include "common/util/files.h"
#include "common/index/index_writer.h"
#include "coordinator/background_merge.h"
#include "coordinator/coordinator_service.h"
#include "coordinator/index_library.h"
#include "coordinator/metrics_observer.h"
#include "coordinator/topology.h"
#include "coordinator/topology_watcher.h"
#include "rpc/auth.h"
#include "rpc/metrics.h"
#include "rpc/serve.h"
#include "rpc/server_main.h"
#include "rpc/tls.h"

namespace motionsearch::coordinator {
namespace {

flags::VerbSpec Spec() {
  flags::VerbSpec spec{
      "motionsearch-coordinator",
      "(--library FILE | --index DIR [--writer]) (--topology FILE | --shard ADDR[,ADDR...]...) [--listen ADDR]\n"
      "    [--port-file FILE]\n"
      "    [--rig-map MAP]... [--default-deadline-ms N] [--attempt-timeout-ms N] [--readiness-interval-ms N]\n"
      "    [--max-message-mb N] [--max-deadline-ms N] [--shard-budget-ms N] [--hedge-floor-ms N] [--no-hedge]\n"
      "    [--workers N] [--worker-queue N] [--topology-poll-ms N] [--metrics-listen ADDR [--metrics-port-file FILE]]\n"
      "    (--tls-cert FILE --tls-key FILE [--tls-client-ca FILE] [--auth-token-file FILE] | --insecure)\n"
      "    (--shard-tls-ca FILE [--shard-tls-cert FILE --shard-tls-key FILE] | --shard-insecure) [--reflection]\n"
      "    [--max-request-mb N] [--max-query-frames N] [--max-inflight-mb N]",
      "Serves motionsearch.v1.MotionSearch: encodes each query once against the pattern library, fans it\n"
      "out to every shard in parallel, retrying on a shard's next replica when one fails, and merges the\n"
      "shards' top-N lists. Shards may be down at start: answers are then partial (or UNAVAILABLE in\n"
      "strict mode) until they come up. The topology file has one line per shard, 'S ADDR [ADDR ...]'\n"
      "(docs/cluster.md); --shard gives the same in shard order, one flag per shard. It serves TLS, or\n"
      "plaintext with --insecure on a loopback address only; it calls the shards over (mutual) TLS, or\n"
      "plaintext with --shard-insecure to loopback shards (docs/security.md). With --index DIR, a living\n"
      "index (docs/repository.md): the library is the one its newest generation names, followed when a\n"
      "generation switches library; with --writer too, this coordinator is the folder's one writer and\n"
      "takes AddMotions, RemoveMotions and Reindex (it fails to start while another process writes the\n"
      "folder).\n"
      "SIGTERM or SIGINT stops it gracefully.",
      {{"library", "FILE", "the index's pattern library (library.msl), the one the shards serve"},
       {"index", "DIR", "a living index folder: its newest generation's library, followed (docs/repository.md)"},
       {"writer", "", "with --index: be the folder's one writer, taking AddMotions, RemoveMotions and Reindex"},
       {"topology", "FILE", "shards and their replica addresses, one line per shard"},
       {"shard", "ADDR[,ADDR...]", "one shard's replica addresses; repeat in shard order"},
       {"rig-map", "MAP", "a rig map file for query files (and, with --writer, added takes) on other rigs; repeatable"},
       {"default-deadline-ms", "N", "deadline of calls that come without one (default 10000)"},
       {"attempt-timeout-ms", "N", "longest attempt on one replica while another remains (default 2000)"},
       {"max-deadline-ms", "N", "a caller's deadline longer than this is cut to it (default 30000)"},
       {"shard-budget-ms", "N",
        "the most one shard may take in a call; later it is left out, the answer partial (default 2000)"},
       {"hedge-floor-ms", "N",
        "a second replica is asked once the first has not answered within its p95, at least this (default 20)"},
       {"no-hedge", "", "never send a hedged second request"},
       {"workers", "N", "threads for CPU work: parsing, encoding, merging (default: one per core)"},
       {"worker-queue", "N", "calls that may wait for a worker; more are refused RESOURCE_EXHAUSTED (default 64)"},
       {"topology-poll-ms", "N", "how often the --topology file is checked for changes (default 1000)"},
       {"readiness-interval-ms", "N",
        "how often health rechecks that some shard serves (default 2000); the service reports SERVING only then"},
       {"max-request-mb", "N", "the most memory one Search may be estimated to need, MB (default 256; docs/limits.md)"},
       {"max-query-frames", "N", "the longest query (or hybrid part) after resampling to the library's rate, frames "
                                 "(default 9000: 5 min at 30 fps)"},
       {"max-inflight-mb", "N", "the memory all Search calls in flight may reserve at once, MB (default 1024)"}},
  };
  for (flags::FlagSpec& f : rpc::ServeFlags()) spec.flags.push_back(std::move(f));
  for (flags::FlagSpec& f : rpc::ClientSecurityFlags("shard", "the shards")) spec.flags.push_back(std::move(f));
  return spec;
}

constexpr flags::Failure Fail{"motionsearch-coordinator"};

// A positive number of milliseconds, at most a day.
absl::Status ParseMillis(const flags::Args& args, const std::string& flag, std::chrono::milliseconds* out) {
  std::optional<std::string> v = args.Get(flag);
  if (!v) return absl::OkStatus();
  int64_t ms = 0;
  if (!absl::SimpleAtoi(*v, &ms) || ms < 1 || ms > 86'400'000) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, " takes milliseconds from 1 to 86400000"));
  }
  *out = std::chrono::milliseconds(ms);
  return absl::OkStatus();
}

// The shard channels' credentials (mutual TLS, or plaintext to loopback
// shards) and who may see server paths (docs/security.md).
absl::Status SetSecurity(const flags::Args& args, const rpc::ServeOptions& serve, const Topology& topology,
                         CoordinatorOptions* options) {
  absl::StatusOr<rpc::ClientSecurity> shard_security =
      rpc::ClientSecurityFromArgs(args, "shard", /*require_choice=*/true);
  if (!shard_security.ok()) return shard_security.status();
  std::vector<std::string> addresses;
  for (const std::vector<std::string>& replicas : topology.shards) {
    addresses.insert(addresses.end(), replicas.begin(), replicas.end());
  }
  absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials =
      rpc::MakeChannelCredentials(*shard_security, addresses);
  if (!credentials.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("shard channels: ", credentials.status().message()));
  }
  options->shard_credentials = *std::move(credentials);
  options->shows_source_paths = rpc::MakeAdminCheck(serve.tokens, rpc::IsLoopbackHost(rpc::HostOf(serve.listen)));
  return absl::OkStatus();
}

// A whole number from 1 to 1e9; MB flags are stored in bytes.
absl::Status ParsePositive(const flags::Args& args, const std::string& flag, bool megabytes, int64_t* out) {
  std::optional<std::string> v = args.Get(flag);
  if (!v) return absl::OkStatus();
  int64_t n = 0;
  if (!absl::SimpleAtoi(*v, &n) || n < 1 || n > 1'000'000'000) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, " takes a whole number from 1 to 1000000000"));
  }
  *out = megabytes ? n << 20 : n;
  return absl::OkStatus();
}

int Run(const flags::Args* args) {
  const std::optional<std::string> library_path = args->Get("library");
  const std::optional<std::string> index_dir = args->Get("index");
  if (library_path.has_value() == index_dir.has_value()) {
    return Fail("give exactly one of --library FILE and --index DIR (see --help)", 2);
  }
  if (args->Has("writer") && !index_dir) return Fail("--writer needs --index DIR, the folder to write", 2);
  if (args->Has("topology") == args->Has("shard")) return Fail("give exactly one of --topology FILE and --shard ADDR...", 2);
  absl::StatusOr<rpc::ServeOptions> serve = rpc::ServeOptionsFromArgs(*args);
  if (!serve.ok()) return Fail(serve.status().message(), 2);
  CoordinatorOptions options;
  options.max_message_mb = serve->max_message_mb;
  rpc::Readiness readiness;
  std::chrono::milliseconds topology_poll{1000};
  for (const auto& [flag, field] : {std::pair{"default-deadline-ms", &options.default_deadline},
                                    std::pair{"attempt-timeout-ms", &options.attempt_timeout},
                                    std::pair{"max-deadline-ms", &options.max_deadline},
                                    std::pair{"shard-budget-ms", &options.shard_budget},
                                    std::pair{"hedge-floor-ms", &options.hedge.floor},
                                    std::pair{"topology-poll-ms", &topology_poll},
                                    std::pair{"readiness-interval-ms", &readiness.interval}}) {
    if (absl::Status st = ParseMillis(*args, flag, field); !st.ok()) return Fail(st.message(), 2);
  }
  options.hedge.enabled = !args->Has("no-hedge");
  for (const auto& [flag, field] : {std::pair{"workers", &options.workers}, std::pair{"worker-queue", &options.worker_queue}}) {
    if (std::optional<std::string> v = args->Get(flag); v && (!absl::SimpleAtoi(*v, field) || *field < 1 || *field > 4096)) {
      return Fail(absl::StrCat("--", flag, " takes a whole number from 1 to 4096"), 2);
    }
  }
  // The topology file's text, kept to notice when it changes.
  std::string topology_text;
  absl::StatusOr<Topology> topology = absl::InvalidArgumentError("no topology");
  if (args->Has("topology")) {
    absl::StatusOr<std::string> text = ReadFileToString(*args->Get("topology"), 1 << 20, "topology file");
    if (!text.ok()) return Fail(text.status().message(), 2);
    topology_text = *text;
    topology = ParseTopology(topology_text, *args->Get("topology"));
  } else {
    topology = TopologyFromFlags(args->GetAll("shard"));
  }
  for (const auto& [flag, field, mb] : {std::tuple{"max-request-mb", &options.request_limits.max_request_bytes, true},
                                        std::tuple{"max-query-frames", &options.request_limits.max_query_frames, false},
                                        std::tuple{"max-inflight-mb", &options.max_inflight_bytes, true}}) {
    if (absl::Status st = ParsePositive(*args, flag, mb, field); !st.ok()) return Fail(st.message(), 2);
  }
  if (!topology.ok()) return Fail(topology.status().message(), 2);
  if (absl::Status st = SetSecurity(*args, *serve, *topology, &options); !st.ok()) return Fail(st.message(), 2);
  absl::StatusOr<std::vector<RigMap>> rig_maps = ReadRigMapFiles(args->GetAll("rig-map"));
  if (!rig_maps.ok()) return Fail(rig_maps.status().message());
  options.rig_maps = *std::move(rig_maps);
  // The writer first: while another process writes the folder, this one must not start.
  std::unique_ptr<IndexWriter> writer;
  if (args->Has("writer")) {
    WriterOptions writer_options;
    writer_options.rig_maps = options.rig_maps;  // for added takes and a reindex as for queries
    absl::StatusOr<std::unique_ptr<IndexWriter>> opened = IndexWriter::Open(*index_dir, std::move(writer_options));
    if (!opened.ok()) return Fail(opened.status().message());
    writer = *std::move(opened);
    options.writer = writer.get();
  }
  std::shared_ptr<const PatternLibrary> library;
  if (writer != nullptr) {
    library = writer->library();
  } else if (index_dir) {
    absl::StatusOr<IndexLibrary> loaded = LoadIndexLibrary(*index_dir);
    if (!loaded.ok()) return Fail(loaded.status().message());
    library = std::move(loaded->library);
  } else {
    absl::StatusOr<PatternLibrary> loaded = PatternLibrary::Load(*library_path);
    if (!loaded.ok()) return Fail(loaded.status().message());
    library = std::make_shared<const PatternLibrary>(*std::move(loaded));
  }
  // The index's query defaults sit beside its library (match_defaults.h).
  absl::StatusOr<MatchParams> defaults =
      ReadMatchDefaults(index_dir ? *index_dir : std::filesystem::path(*library_path).parent_path().string());
  if (!defaults.ok()) return Fail(defaults.status().message());
  options.match_defaults = *defaults;
  // After each commit, small segments are merged off the calls' path.
  std::unique_ptr<BackgroundMerge> merge;
  if (writer != nullptr) {
    merge = std::make_unique<BackgroundMerge>(writer.get());
    options.after_commit = [m = merge.get()] { m->Wake(); };
  }
  absl::FPrintF(stderr, "motionsearch-coordinator: library %s, %d shards (%s)%s\n", library->id(),
                topology->num_shards(), DescribeTopology(*topology),
                writer != nullptr ? absl::StrCat(", the writer of ", *index_dir, " at generation ",
                                                 writer->current().number)
                                  : "");

  // Before the service, which reports into it (docs/observability.md).
  absl::StatusOr<std::unique_ptr<rpc::ServerMetrics>> metrics = rpc::StartMetrics(*serve);
  if (!metrics.ok()) return Fail(metrics.status().message());
  serve->metrics = metrics->get();
  MetricsObserver metrics_observer(metrics->get());
  options.observer = &metrics_observer;
  CoordinatorService service(library, *topology, std::move(options));
  // A reader follows the folder's library; the writer's changes only through itself.
  std::unique_ptr<LibraryFollower> follower;
  if (index_dir && writer == nullptr) {
    follower = std::make_unique<LibraryFollower>(
        *index_dir, library, topology_poll,
        [&service](std::shared_ptr<const PatternLibrary> next) { service.SetLibrary(std::move(next)); });
  }
  (*metrics)->SetInFlightBytesSource([&service] { return service.in_flight_bytes(); });
  // Membership: a changed topology file is used without a restart.
  std::unique_ptr<TopologyWatcher> watcher;
  if (args->Has("topology")) {
    watcher = std::make_unique<TopologyWatcher>(
        *args->Get("topology"), topology_text, topology_poll,
        [&service](const Topology& t) { return service.UpdateTopology(t); });
    watcher->Start();
  }
  // Ready while it can answer at all, if only partially: with one shard.
  readiness.ready = [&service] { return service.AnyShardServing(); };
  absl::Status st = rpc::ServeUntilSignal(*serve, {{&service, v1::MotionSearch::service_full_name()}}, &readiness);
  follower.reset();
  (*metrics)->SetInFlightBytesSource(nullptr);  // the service goes first
  if (!st.ok()) return Fail(st.message());
  return 0;
}

}  // namespace
}  // namespace motionsearch::coordinator

int main(int argc, char** argv) {
  return motionsearch::rpc::ServerMain(argc, argv, motionsearch::coordinator::Spec, motionsearch::coordinator::Run);
}
