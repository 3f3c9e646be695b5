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
#include "cli/args.h"
#include "common/search/match_defaults.h"
#include "coordinator/coordinator_service.h"
#include "coordinator/topology.h"
#include "rpc/admission.h"
#include "rpc/serve.h"

namespace motionsearch {
namespace {

cli::VerbSpec Spec() {
  cli::VerbSpec spec{
      "motionsearch-coordinator",
      "--library FILE (--topology FILE | --shard ADDR[,ADDR...]...) [--listen ADDR] [--port-file FILE]\n"
      "    [--rig-map MAP]... [--default-deadline-ms N] [--attempt-timeout-ms N] [--readiness-interval-ms N]\n"
      "    [--max-message-mb N] [--max-request-mb N] [--max-query-frames N] [--max-inflight-mb N]",
      "Serves motionsearch.v1.MotionSearch: encodes each query once against the pattern library, fans it\n"
      "out to every shard in parallel, retrying on a shard's next replica when one fails, and merges the\n"
      "shards' top-N lists. Shards may be down at start: answers are then partial (or UNAVAILABLE in\n"
      "strict mode) until they come up. The topology file has one line per shard, 'S ADDR [ADDR ...]'\n"
      "(docs/cluster.md); --shard gives the same in shard order, one flag per shard. SIGTERM or SIGINT\n"
      "stops it gracefully.",
      {{"library", "FILE", "the index's pattern library (library.msl), the one the shards serve"},
       {"topology", "FILE", "shards and their replica addresses, one line per shard"},
       {"shard", "ADDR[,ADDR...]", "one shard's replica addresses; repeat in shard order"},
       {"rig-map", "MAP", "a rig map file for query files on other rigs; repeatable"},
       {"default-deadline-ms", "N", "deadline of calls that come without one (default 10000)"},
       {"attempt-timeout-ms", "N", "longest attempt on one replica while another remains (default 2000)"},
       {"readiness-interval-ms", "N",
        "how often health rechecks that some shard serves (default 2000); the service reports SERVING only then"},
       {"max-request-mb", "N", "the most memory one Search may be estimated to need, MB (default 256; docs/limits.md)"},
       {"max-query-frames", "N", "the longest query (or hybrid part) after resampling to the library's rate, frames "
                                 "(default 9000: 5 min at 30 fps)"},
       {"max-inflight-mb", "N", "the memory all Search calls in flight may reserve at once, MB (default 1024)"}},
  };
  for (cli::FlagSpec& f : rpc::ServeFlags()) spec.flags.push_back(std::move(f));
  return spec;
}

int Fail(absl::string_view message, int code = 1) {
  absl::FPrintF(stderr, "motionsearch-coordinator: %s\n", message);
  return code;
}

// A positive number of milliseconds, at most a day.
absl::Status ParseMillis(const cli::Args& args, const std::string& flag, std::chrono::milliseconds* out) {
  std::optional<std::string> v = args.Get(flag);
  if (!v) return absl::OkStatus();
  int64_t ms = 0;
  if (!absl::SimpleAtoi(*v, &ms) || ms < 1 || ms > 86'400'000) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, " takes milliseconds from 1 to 86400000"));
  }
  *out = std::chrono::milliseconds(ms);
  return absl::OkStatus();
}

// A whole number from 1 to 1e9; MB flags are stored in bytes.
absl::Status ParsePositive(const cli::Args& args, const std::string& flag, bool megabytes, int64_t* out) {
  std::optional<std::string> v = args.Get(flag);
  if (!v) return absl::OkStatus();
  int64_t n = 0;
  if (!absl::SimpleAtoi(*v, &n) || n < 1 || n > 1'000'000'000) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, " takes a whole number from 1 to 1000000000"));
  }
  *out = megabytes ? n << 20 : n;
  return absl::OkStatus();
}

int Run(const std::vector<std::string>& argv) {
  const cli::VerbSpec spec = Spec();
  int exit_code = 0;
  std::optional<cli::Args> args = cli::ParseOrExit(spec, argv, &exit_code);
  if (!args) return exit_code;
  const std::optional<std::string> library_path = args->Get("library");
  if (!library_path) return Fail("--library FILE is required (see --help)", 2);
  if (args->Has("topology") == args->Has("shard")) return Fail("give exactly one of --topology FILE and --shard ADDR...", 2);
  absl::StatusOr<rpc::ServeOptions> serve = rpc::ServeOptionsFromArgs(*args);
  if (!serve.ok()) return Fail(serve.status().message(), 2);
  coordinator::CoordinatorOptions options;
  options.max_message_mb = serve->max_message_mb;
  rpc::Readiness readiness;
  for (const auto& [flag, field] : {std::pair{"default-deadline-ms", &options.default_deadline},
                                    std::pair{"attempt-timeout-ms", &options.attempt_timeout},
                                    std::pair{"readiness-interval-ms", &readiness.interval}}) {
    if (absl::Status st = ParseMillis(*args, flag, field); !st.ok()) return Fail(st.message(), 2);
  }
  absl::StatusOr<Topology> topology = args->Has("topology") ? ReadTopologyFile(*args->Get("topology"))
                                                            : TopologyFromFlags(args->GetAll("shard"));
  for (const auto& [flag, field, mb] : {std::tuple{"max-request-mb", &options.request_limits.max_request_bytes, true},
                                        std::tuple{"max-query-frames", &options.request_limits.max_query_frames, false},
                                        std::tuple{"max-inflight-mb", &options.max_inflight_bytes, true}}) {
    if (absl::Status st = ParsePositive(*args, flag, mb, field); !st.ok()) return Fail(st.message(), 2);
  }
  if (!topology.ok()) return Fail(topology.status().message(), 2);
  absl::StatusOr<std::vector<RigMap>> rig_maps = ReadRigMapFiles(args->GetAll("rig-map"));
  if (!rig_maps.ok()) return Fail(rig_maps.status().message());
  options.rig_maps = *std::move(rig_maps);
  absl::StatusOr<PatternLibrary> library = PatternLibrary::Load(*library_path);
  if (!library.ok()) return Fail(library.status().message());
  // The index's query defaults sit beside its library (match_defaults.h).
  absl::StatusOr<MatchParams> defaults =
      ReadMatchDefaults(std::filesystem::path(*library_path).parent_path().string());
  if (!defaults.ok()) return Fail(defaults.status().message());
  options.match_defaults = *defaults;
  absl::FPrintF(stderr, "motionsearch-coordinator: library %s, %d shards (%s)\n", library->id(), topology->num_shards(),
                DescribeTopology(*topology));

  coordinator::CoordinatorService service(&*library, *topology, std::move(options));
  // Ready while it can answer at all, if only partially: with one shard.
  readiness.ready = [&service] { return service.AnyShardServing(); };
  absl::Status st = rpc::ServeUntilSignal(*serve, {{&service, v1::MotionSearch::service_full_name()}}, &readiness);
  if (!st.ok()) return Fail(st.message());
  return 0;
}

}  // namespace
}  // namespace motionsearch

int main(int argc, char** argv) {
  // Before any thread exists, so that every thread inherits the mask.
  motionsearch::rpc::BlockShutdownSignals();
  // Few malloc arenas: freed memory is then reused (and trimmed) instead of
  // stranded in one of dozens (issue 10, defect 8).
  motionsearch::rpc::LimitMallocArenas();
  return motionsearch::Run(std::vector<std::string>(argv + 1, argv + argc));
}
