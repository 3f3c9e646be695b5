// Latency and throughput of the gRPC cluster on loopback: 4 (or the index's
// count of) motionsearch-shard processes behind a motionsearch-coordinator,
// queried with Search calls that upload a 10-second BVH file (read once;
// the coordinator parses, encodes and fans it out on every call).
//
//   build/bench/cluster_bench [--index DIR] [--per-class N] [--queries N] [--seconds S]
//                             [--query-file FILE.bvh] [--motion ID] [--export ID]
//
// Without --index it builds a 4-shard index of synthetic takes (--per-class
// per class, default 20) in a temporary folder. Without --query-file the query
// is a 10-second synthetic walk; --motion ID queries by a stored take's id
// instead (its first 10 s). Prints the median and 99th-percentile latency of
// one client, then queries per second with 1, 2, 4 and 8 concurrent clients.
// --export ID measures ExportMotion of that whole take instead (docs/export.md):
// the median and 99th-percentile latency of one client and the BVH's size.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>
#include <vector>

#include <grpcpp/client_context.h>
#include <grpcpp/create_channel.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/support/channel_arguments.h>

#include "absl/strings/numbers.h"
#include "bench/bench_client.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/flags.h"
#include "common/import/bvh_writer.h"
#include "common/import/import.h"
#include "common/util/files.h"
#include "common/index/index_builder.h"
#include "common/index/manifest.h"
#include "common/util/scratch_dir.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

using Clock = std::chrono::steady_clock;

const flags::VerbSpec kSpec = {
    "motionsearch-cluster-bench",
    "[--index DIR] [--per-class N] [--queries N] [--seconds S] [--query-file FILE.bvh] [--motion ID] [--export ID]",
    "Starts the index's shards and a coordinator on loopback and measures Search calls.",
    {{"index", "DIR", "an index folder (default: build a synthetic 4-shard one)"},
     {"per-class", "N", "synthetic takes per class when building (default 20)"},
     {"queries", "N", "latency samples with one client (default 300)"},
     {"seconds", "S", "length of each throughput run (default 4)"},
     {"query-file", "FILE", "the .bvh to upload (default: a 10-second synthetic walk)"},
     {"motion", "ID", "query by this stored take's first 10 s instead of uploading a file"},
     {"export", "ID", "measure ExportMotion of this whole stored take instead of Search"}}};

constexpr flags::Failure Fail{"cluster_bench"};

absl::StatusOr<std::string> BuildSyntheticIndex(const std::string& dir, int per_class) {
  synth::SetOptions set;
  set.out_dir = dir + "/takes";
  set.per_class = per_class;
  set.seed = 3;
  if (absl::Status st = synth::WriteSyntheticSet(set).status(); !st.ok()) return st;
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({set.out_dir});
  if (!files.ok()) return files.status();
  IndexBuildOptions options;
  options.num_shards = 4;
  absl::StatusOr<IndexBuildReport> report = BuildIndex(*files, dir + "/index", options);
  if (!report.ok()) return report.status();
  absl::PrintF("index: %d synthetic takes, %d frames, 4 shards (built in %s)\n", report->motions,
               report->source_frames, dir + "/index");
  return dir + "/index";
}

// A 10-second synthetic walk as BVH text.
absl::StatusOr<std::string> TenSecondWalk() {
  absl::StatusOr<synth::TakeParams> p = synth::SampleTakeParams("walk", 4242, 120);
  if (!p.ok()) return p.status();
  p->num_frames = 10 * 120 + 1;
  absl::StatusOr<Motion> m = synth::GenerateTake(*p);
  if (!m.ok()) return m.status();
  return WriteBvh(*m);
}

// The first 10 s of a stored take, in its frames (all of it if shorter).
absl::StatusOr<int> TenSecondsOf(const std::string& id, const std::string& address) {
  bench::BenchClient client(address);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  v1::GetMotionRequest request;
  request.set_id(id);
  v1::Motion motion;
  const grpc::Status st = client.stub().GetMotion(&context, request, &motion);
  if (!st.ok()) return absl::NotFoundError(absl::StrCat("motion ", id, ": ", st.error_message()));
  return std::min(motion.info().num_frames(), static_cast<int>(10 * motion.info().fps()));
}

using bench::Millis;

// ExportMotion of a whole stored take, `calls` times after a warm-up: one
// client's latency, and what one answer holds.
int BenchExport(const std::string& id, const std::string& address, int calls) {
  bench::BenchClient client(address);
  v1::ExportMotionRequest request;
  request.set_motion_id(id);
  std::vector<double> ms;
  v1::ExportMotionResponse response;
  for (int i = 0; i < calls + 5; ++i) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    const Clock::time_point t = Clock::now();
    const grpc::Status st = client.stub().ExportMotion(&context, request, &response);
    if (!st.ok()) return Fail(absl::StrCat("ExportMotion ", id, ": ", st.error_message()));
    if (i >= 5) ms.push_back(Millis(Clock::now() - t));
  }
  std::sort(ms.begin(), ms.end());
  absl::PrintF("export: motion %s, frames 0:%d at %g fps, %d joints, %d bytes of BVH\n", id,
               response.frames().end(), response.info().fps(), response.joint_nodes_size(), response.bvh().size());
  absl::PrintF("latency, 1 client, %d exports: median %.2f ms, p99 %.2f ms\n", calls, ms[ms.size() / 2],
               ms[std::min(ms.size() - 1, ms.size() * 99 / 100)]);
  return 0;
}

int Run(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(kSpec, argv, &exit_code);
  if (!args) return exit_code;
  int per_class = 20, queries = 300, seconds = 4;
  for (const auto& [flag, value] : {std::pair{"per-class", &per_class}, std::pair{"queries", &queries},
                                    std::pair{"seconds", &seconds}}) {
    if (std::optional<std::string> v = args->Get(flag); v && (!absl::SimpleAtoi(*v, value) || *value < 1)) {
      return Fail(absl::StrCat("--", flag, " takes a whole number of at least 1"));
    }
  }
  absl::StatusOr<std::unique_ptr<ScratchDir>> scratch = ScratchDir::Create("ms-cluster-bench-");
  if (!scratch.ok()) return Fail(scratch.status().message());
  std::string index_dir;
  if (std::optional<std::string> dir = args->Get("index")) {
    index_dir = *dir;
  } else {
    absl::StatusOr<std::string> built = BuildSyntheticIndex((*scratch)->path(), per_class);
    if (!built.ok()) return Fail(built.status().message());
    index_dir = *built;
  }
  absl::StatusOr<IndexManifest> manifest = ReadIndexManifest(index_dir);
  if (!manifest.ok()) return Fail(manifest.status().message());

  cluster::ClusterLayout layout;
  layout.shard_binary = MS_SHARD_BINARY;
  layout.coordinator_binary = MS_COORDINATOR_BINARY;
  layout.index_dir = index_dir;
  layout.work_dir = (*scratch)->path() + "/servers";
  absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> cluster = cluster::LocalCluster::Start(layout);
  if (!cluster.ok()) return Fail(cluster.status().message());
  absl::PrintF("cluster: %d shards and a coordinator on loopback, %d cores on this machine\n",
               (*cluster)->num_shards(), std::thread::hardware_concurrency());

  if (std::optional<std::string> id = args->Get("export")) {
    return BenchExport(*id, (*cluster)->coordinator_address(), queries);
  }

  v1::SearchRequest request;
  request.set_top_n(10);
  if (std::optional<std::string> id = args->Get("motion")) {
    absl::StatusOr<int> frames = TenSecondsOf(*id, (*cluster)->coordinator_address());
    if (!frames.ok()) return Fail(frames.status().message());
    request.mutable_query()->set_motion_id(*id);
    request.mutable_query()->mutable_frames()->set_begin(0);
    request.mutable_query()->mutable_frames()->set_end(*frames);
    absl::PrintF("query: motion %s, frames 0:%d, by id\n", *id, *frames);
  } else {
    absl::StatusOr<std::string> bvh = args->Has("query-file")
                                          ? ReadFileToString(*args->Get("query-file"), int64_t{1} << 30)
                                          : TenSecondWalk();
    if (!bvh.ok()) return Fail(bvh.status().message());
    request.mutable_query()->mutable_file()->set_name(args->Get("query-file").value_or("walk_10s.bvh"));
    request.mutable_query()->mutable_file()->set_content(*bvh);
    absl::PrintF("query: %s uploaded, %d bytes of BVH\n", request.query().file().name(), bvh->size());
  }

  // One client: latency.
  {
    bench::BenchClient client((*cluster)->coordinator_address());
    for (int i = 0; i < 20; ++i) {
      if (!client.Search(request, "cluster_bench")) return Fail("warm-up query failed or was partial");
    }
    std::vector<double> ms;
    for (int i = 0; i < queries; ++i) {
      const Clock::time_point t = Clock::now();
      if (!client.Search(request, "cluster_bench")) return Fail("query failed or was partial");
      ms.push_back(Millis(Clock::now() - t));
    }
    std::sort(ms.begin(), ms.end());
    absl::PrintF("latency, 1 client, %d queries: median %.2f ms, p99 %.2f ms\n", queries, ms[ms.size() / 2],
                 ms[std::min(ms.size() - 1, ms.size() * 99 / 100)]);
  }

  // Concurrent clients: throughput.
  for (int clients : {1, 2, 4, 8}) {
    std::atomic<int64_t> done{0};
    std::atomic<bool> failed{false};
    const Clock::time_point end = Clock::now() + std::chrono::seconds(seconds);
    std::vector<std::thread> threads;
    const Clock::time_point start = Clock::now();
    for (int c = 0; c < clients; ++c) {
      threads.emplace_back([&] {
        bench::BenchClient client((*cluster)->coordinator_address());
        while (Clock::now() < end && !failed) {
          if (!client.Search(request, "cluster_bench")) failed = true;
          ++done;
        }
      });
    }
    for (std::thread& t : threads) t.join();
    if (failed) return Fail("a query failed or was partial");
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    absl::PrintF("throughput, %d client%s: %.1f queries/s (%d in %.1f s)\n", clients, clients == 1 ? "" : "s",
                 done / elapsed, done.load(), elapsed);
  }
  return 0;
}

}  // namespace
}  // namespace motionsearch

int main(int argc, char** argv) { return motionsearch::Run(std::vector<std::string>(argv + 1, argv + argc)); }
