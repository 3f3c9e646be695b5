// Ingestion through the cluster (docs/repository.md, "Serving a living
// index"): a 2-shard living index of synthetic takes served by shards and a
// writer coordinator (--writer) on loopback.
//
//   build/bench/ingest_bench [--per-class N] [--take-seconds S] [--batch N] [--seconds S] [--probes N]
//
// Prints, in one run:
//  - ingestion throughput: AddMotions of --batch synthetic takes of
//    --take-seconds each, back to back for --seconds, as hours of mocap per
//    minute of wall time (and takes per second);
//  - query latency (median, p99) of one client uploading a 10-second walk,
//    first without ingestion, then while the adds stream at full speed, and
//    the ratio of the two (shards at the default --refresh-ms 1000);
//  - the time from an add's acknowledgement to the take being returned by a
//    search (median, max of --probes adds), with the shards refreshing every
//    1000 ms and then every 100 ms.
// The machine's load average is printed first: other processes' CPU use
// changes every figure.
#include <stdlib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>
#include <vector>

#include <grpcpp/client_context.h>
#include <grpcpp/create_channel.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/support/channel_arguments.h>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/import/bvh_writer.h"
#include "common/util/flags.h"
#include "common/util/scratch_dir.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

using Clock = std::chrono::steady_clock;

const flags::VerbSpec kSpec = {
    "ingest_bench",
    "[--per-class N] [--take-seconds S] [--batch N] [--seconds S] [--probes N]",
    "Measures AddMotions through a writer coordinator: throughput, query latency while ingesting,\n"
    "and the time from acknowledgement to searchable.",
    {{"per-class", "N", "synthetic takes per class in the first build (default 5)"},
     {"take-seconds", "S", "length of each added take (default 10)"},
     {"batch", "N", "takes per AddMotions call (default 4)"},
     {"seconds", "S", "length of the ingestion run (default 20)"},
     {"probes", "N", "adds timed to searchable, per refresh interval (default 10)"}}};

constexpr flags::Failure Fail{"ingest_bench"};
constexpr double kFps = 120;

double Millis(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

// A synthetic take of `seconds` as BVH text.
absl::StatusOr<std::string> SyntheticBvh(const std::string& class_name, uint64_t seed, int seconds) {
  absl::StatusOr<synth::TakeParams> p = synth::SampleTakeParams(class_name, seed, kFps);
  if (!p.ok()) return p.status();
  p->num_frames = static_cast<int>(seconds * kFps) + 1;
  absl::StatusOr<Motion> m = synth::GenerateTake(*p);
  if (!m.ok()) return m.status();
  return WriteBvh(*m);
}

struct Client {
  std::unique_ptr<v1::MotionSearch::Stub> stub;
  explicit Client(const std::string& address) {
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(64 << 20);
    args.SetMaxSendMessageSize(64 << 20);
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);  // its own connection
    stub = v1::MotionSearch::NewStub(grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args));
  }
  absl::StatusOr<v1::SearchResponse> Search(const v1::SearchRequest& request) const {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::SearchResponse response;
    const grpc::Status st = stub->Search(&context, request, &response);
    if (!st.ok()) return absl::UnavailableError(absl::StrCat("Search: ", st.error_message()));
    if (response.partial()) return absl::UnavailableError("Search: partial answer");
    return response;
  }
  absl::StatusOr<v1::AddMotionsResponse> Add(const v1::AddMotionsRequest& request) const {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    v1::AddMotionsResponse response;
    const grpc::Status st = stub->AddMotions(&context, request, &response);
    if (!st.ok()) return absl::UnavailableError(absl::StrCat("AddMotions: ", st.error_message()));
    return response;
  }
};

v1::SearchRequest QueryFor(const std::string& bvh) {
  v1::SearchRequest request;
  request.set_top_n(10);
  request.mutable_query()->mutable_file()->set_name("query.bvh");
  request.mutable_query()->mutable_file()->set_content(bvh);
  return request;
}

struct Latency {
  double median = 0, p99 = 0;
  size_t count = 0;
};
Latency Summarize(std::vector<double> ms) {
  Latency l;
  if (ms.empty()) return l;
  std::sort(ms.begin(), ms.end());
  l.median = ms[ms.size() / 2];
  l.p99 = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
  l.count = ms.size();
  return l;
}

absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> StartCluster(const std::string& index_dir,
                                                                    const std::string& work_dir, int refresh_ms) {
  cluster::ClusterLayout layout;
  layout.shard_binary = MS_SHARD_BINARY;
  layout.coordinator_binary = MS_COORDINATOR_BINARY;
  layout.index_dir = index_dir;
  layout.work_dir = work_dir;
  layout.coordinator_index = true;
  layout.coordinator_flags = {"--writer"};
  layout.shard_flags = {"--refresh-ms", absl::StrCat(refresh_ms)};
  return cluster::LocalCluster::Start(layout);
}

// Adds one take at a time and searches for it with its own file until it is
// returned: the time from each acknowledgement to the first search that
// returns it. Each add waits a different share of the refresh interval
// first, so that the adds do not fall into step with the shards' refreshes
// (an add right after the search that found the last one would otherwise
// meet the same point of every refresh cycle).
absl::StatusOr<Latency> AckToSearchable(const Client& client, int probes, int take_seconds, uint64_t seed_base,
                                        int refresh_ms) {
  std::vector<double> ms;
  for (int i = 0; i < probes; ++i) {
    const double share = std::fmod(0.618034 * (i + 1), 1.0);  // spread evenly over [0, 1)
    std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int>(share * refresh_ms)));
    const std::string id = absl::StrCat("probe_", seed_base + i);
    absl::StatusOr<std::string> bvh = SyntheticBvh("jump", seed_base + i, take_seconds);
    if (!bvh.ok()) return bvh.status();
    v1::AddMotionsRequest add;
    v1::AddedTake* take = add.add_takes();
    take->set_id(id);
    take->mutable_file()->set_name(id + ".bvh");
    take->mutable_file()->set_content(*bvh);
    const v1::SearchRequest query = QueryFor(*bvh);
    absl::StatusOr<v1::AddMotionsResponse> added = client.Add(add);
    if (!added.ok()) return added.status();
    const Clock::time_point acked = Clock::now();
    while (true) {
      absl::StatusOr<v1::SearchResponse> r = client.Search(query);
      if (!r.ok()) return r.status();
      if (std::any_of(r->hits().begin(), r->hits().end(), [&](const v1::SearchHit& h) { return h.motion_id() == id; })) {
        break;
      }
      if (Clock::now() - acked > std::chrono::seconds(60)) return absl::DeadlineExceededError(id + " never searchable");
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ms.push_back(Millis(Clock::now() - acked));
  }
  Latency l = Summarize(ms);
  l.p99 = *std::max_element(ms.begin(), ms.end());  // with a few probes: the max
  return l;
}

int Run(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(kSpec, argv, &exit_code);
  if (!args) return exit_code;
  int per_class = 5, take_seconds = 10, batch = 4, seconds = 20, probes = 10;
  for (const auto& [flag, value] : {std::pair{"per-class", &per_class}, std::pair{"take-seconds", &take_seconds},
                                    std::pair{"batch", &batch}, std::pair{"seconds", &seconds},
                                    std::pair{"probes", &probes}}) {
    if (std::optional<std::string> v = args->Get(flag); v && (!absl::SimpleAtoi(*v, value) || *value < 1)) {
      return Fail(absl::StrCat("--", flag, " takes a whole number of at least 1"));
    }
  }
  absl::StatusOr<std::unique_ptr<ScratchDir>> scratch = ScratchDir::Create("ms-ingest-bench-");
  if (!scratch.ok()) return Fail(scratch.status().message());
  const std::string index_dir = (*scratch)->path() + "/index";
  synth::SetOptions set;
  set.out_dir = (*scratch)->path() + "/takes";
  set.per_class = per_class;
  set.seed = 3;
  absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(set, index_dir, 2);
  if (!files.ok()) return Fail(files.status().message());
  double load[3] = {0, 0, 0};
  getloadavg(load, 3);
  absl::PrintF("index: %d synthetic takes, 2 shards; %d cores on this machine, load average %.2f %.2f %.2f\n",
               files->size(), std::thread::hardware_concurrency(), load[0], load[1], load[2]);

  // The uploads, made before the clock starts: distinct takes of every class.
  const std::vector<std::string>& classes = synth::SyntheticClassNames();
  const int max_batches = std::max(200, seconds * 10);
  std::vector<v1::AddMotionsRequest> batches;
  std::atomic<int> next_batch{0};
  auto make_batch = [&](int b) -> absl::StatusOr<v1::AddMotionsRequest> {
    v1::AddMotionsRequest request;
    for (int t = 0; t < batch; ++t) {
      const int n = b * batch + t;
      absl::StatusOr<std::string> bvh = SyntheticBvh(classes[n % classes.size()], 5000 + n, take_seconds);
      if (!bvh.ok()) return bvh.status();
      v1::AddedTake* take = request.add_takes();
      take->set_id(absl::StrCat("ingest/take_", n));
      take->mutable_file()->set_name(take->id() + ".bvh");
      take->mutable_file()->set_content(*bvh);
    }
    return request;
  };
  absl::StatusOr<std::string> walk = SyntheticBvh("walk", 4242, 10);
  if (!walk.ok()) return Fail(walk.status().message());
  const v1::SearchRequest query = QueryFor(*walk);

  absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> cluster =
      StartCluster(index_dir, (*scratch)->path() + "/servers-1000", 1000);
  if (!cluster.ok()) return Fail(cluster.status().message());
  const std::string address = (*cluster)->coordinator_address();
  Client searcher(address), writer(address);

  // Query latency without ingestion, for as long as the ingestion run lasts.
  for (int i = 0; i < 10; ++i) {
    if (absl::Status st = searcher.Search(query).status(); !st.ok()) return Fail(st.message());
  }
  auto search_for = [&](Clock::time_point until, std::vector<double>* ms) -> absl::Status {
    while (Clock::now() < until) {
      const Clock::time_point t = Clock::now();
      if (absl::Status st = searcher.Search(query).status(); !st.ok()) return st;
      ms->push_back(Millis(Clock::now() - t));
    }
    return absl::OkStatus();
  };
  std::vector<double> idle_ms;
  if (absl::Status st = search_for(Clock::now() + std::chrono::seconds(seconds), &idle_ms); !st.ok()) {
    return Fail(st.message());
  }

  // Ingestion at full speed (one writer client, batches back to back), searched meanwhile.
  for (int b = 0; b < std::min(max_batches, seconds * 4 + 8); ++b) {
    absl::StatusOr<v1::AddMotionsRequest> request = make_batch(b);
    if (!request.ok()) return Fail(request.status().message());
    batches.push_back(*std::move(request));
  }
  std::atomic<bool> ingesting{true};
  std::atomic<int64_t> frames_added{0}, takes_added{0};
  absl::Status ingest_status;
  const Clock::time_point ingest_start = Clock::now();
  const Clock::time_point ingest_end = ingest_start + std::chrono::seconds(seconds);
  Clock::time_point ingest_stopped;
  std::thread ingester([&] {
    while (Clock::now() < ingest_end) {
      const int b = next_batch++;
      if (b >= static_cast<int>(batches.size())) break;
      absl::StatusOr<v1::AddMotionsResponse> added = writer.Add(batches[b]);
      if (!added.ok()) {
        ingest_status = added.status();
        break;
      }
      for (const v1::AddedTakeResult& t : added->takes()) frames_added += t.frames();
      takes_added += added->takes_size();
    }
    ingest_stopped = Clock::now();
    ingesting = false;
  });
  std::vector<double> busy_ms;
  absl::Status search_status;
  while (ingesting.load() && search_status.ok()) {
    const Clock::time_point t = Clock::now();
    search_status = searcher.Search(query).status();
    if (search_status.ok()) busy_ms.push_back(Millis(Clock::now() - t));
  }
  ingester.join();
  if (!ingest_status.ok()) return Fail(ingest_status.message());
  if (!search_status.ok()) return Fail(absl::StrCat("a search while ingesting: ", search_status.message()));
  const double ingest_s = std::chrono::duration<double>(ingest_stopped - ingest_start).count();
  const double mocap_hours = frames_added.load() / kFps / 3600.0;
  absl::PrintF("ingestion: %d takes of %d s in batches of %d, %.1f s of wall time: %.2f hours of mocap per minute "
               "(%.2f takes/s)\n",
               takes_added.load(), take_seconds, batch, ingest_s, mocap_hours / (ingest_s / 60), takes_added / ingest_s);
  const Latency idle = Summarize(idle_ms), busy = Summarize(busy_ms);
  absl::PrintF("query latency, 1 client, 10 s walk uploaded: without ingestion median %.2f ms, p99 %.2f ms (%d "
               "queries); while ingesting median %.2f ms, p99 %.2f ms (%d queries); ratio median %.2fx, p99 %.2fx\n",
               idle.median, idle.p99, idle.count, busy.median, busy.p99, busy.count, busy.median / idle.median,
               busy.p99 / idle.p99);

  absl::StatusOr<Latency> slow = AckToSearchable(writer, probes, take_seconds, 90000, 1000);
  if (!slow.ok()) return Fail(slow.status().message());
  absl::PrintF("acknowledged to searchable, --refresh-ms 1000: median %.0f ms, max %.0f ms (%d adds)\n",
               slow->median, slow->p99, probes);
  cluster->reset();

  absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> fast_cluster =
      StartCluster(index_dir, (*scratch)->path() + "/servers-100", 100);
  if (!fast_cluster.ok()) return Fail(fast_cluster.status().message());
  Client fast_writer((*fast_cluster)->coordinator_address());
  absl::StatusOr<Latency> fast = AckToSearchable(fast_writer, probes, take_seconds, 95000, 100);
  if (!fast.ok()) return Fail(fast.status().message());
  absl::PrintF("acknowledged to searchable, --refresh-ms 100: median %.0f ms, max %.0f ms (%d adds)\n", fast->median,
               fast->p99, probes);
  return 0;
}

}  // namespace
}  // namespace motionsearch

int main(int argc, char** argv) { return motionsearch::Run(std::vector<std::string>(argv + 1, argv + argc)); }
