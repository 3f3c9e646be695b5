// The servers' /metrics end to end: motionsearch-shard and
// motionsearch-coordinator processes started with --metrics-listen
// 127.0.0.1:0 write the bound port to --metrics-port-file and serve
// Prometheus text there, counting the calls a client made through the
// coordinator and the coordinator's calls to the shards
// (docs/observability.md).
#include <chrono>
#include <fstream>

#include <grpcpp/client_context.h>

#include "absl/strings/str_cat.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "common/index/manifest.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "rpc/metrics_testing.h"
#include "rpc/serve.h"
#include "tests/support/test_support.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

using rpc::testing::Sample;
using rpc::testing::SampleOr0;
using rpc::testing::Samples;
using ::testing::HasSubstr;

constexpr int kShards = 2;

int ReadPort(const std::string& path) {
  std::ifstream in(path);
  int port = 0;
  in >> port;
  return port;
}

Samples ScrapeOrFail(int port) {
  absl::StatusOr<Samples> samples = rpc::testing::Scrape(port);
  EXPECT_TRUE(samples.ok()) << samples.status();
  return samples.ok() ? *std::move(samples) : Samples{};
}

std::unique_ptr<grpc::ClientContext> Deadline() {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  return context;
}

class ServerMetricsClusterTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    synth::SetOptions set;
    set.out_dir = dir_->File("takes");
    set.per_class = 1;
    set.seed = 5;
    set.fps = 30;
    absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(set, IndexDir(), kShards);
    ASSERT_TRUE(files.ok()) << files.status();
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string IndexDir() { return dir_->File("index"); }
  static std::string LibraryPath() {
    absl::StatusOr<IndexManifest> manifest = ReadIndexManifest(IndexDir());
    EXPECT_TRUE(manifest.ok()) << manifest.status();
    return manifest.ok() ? manifest->library_path : "";
  }

  void SetUp() override { work_ = std::make_unique<testing::TempDir>(); }
  void TearDown() override {
    servers_.clear();  // stops them while their folder exists
    work_.reset();
  }

  // Starts a server with metrics on a free port; the metrics port, or 0.
  int StartWithMetrics(const std::string& binary, std::vector<std::string> args, const std::string& name) {
    const std::string port_file = work_->File(name + ".metrics-port");
    args.insert(args.end(), {"--listen", "127.0.0.1:0", "--insecure", "--metrics-listen", "127.0.0.1:0", "--metrics-port-file",
                             port_file});
    absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> p =
        cluster::ServerProcess::Start(binary, args, work_->File("servers"), name);
    EXPECT_TRUE(p.ok()) << p.status();
    if (!p.ok()) return 0;  // the caller's ASSERT then stops before servers_.back()
    servers_.push_back(*std::move(p));
    // Written before the gRPC port file, which Start waited for.
    return ReadPort(port_file);
  }

  static testing::TempDir* dir_;
  std::unique_ptr<testing::TempDir> work_;
  std::vector<std::unique_ptr<cluster::ServerProcess>> servers_;
};
testing::TempDir* ServerMetricsClusterTest::dir_ = nullptr;

TEST_F(ServerMetricsClusterTest, BothServersCountTheCallsTheyServed) {
  std::vector<int> shard_metrics;
  std::vector<std::string> coordinator_args = {"--library", LibraryPath(), "--shard-insecure"};
  for (int s = 0; s < kShards; ++s) {
    shard_metrics.push_back(StartWithMetrics(MS_SHARD_BINARY, {"--index", IndexDir(), "--shard", absl::StrCat(s)},
                                             absl::StrCat("shard", s)));
    ASSERT_GT(shard_metrics.back(), 0);
    coordinator_args.insert(coordinator_args.end(), {"--shard", servers_.back()->address()});
  }
  const int coordinator_metrics = StartWithMetrics(MS_COORDINATOR_BINARY, coordinator_args, "coordinator");
  ASSERT_GT(coordinator_metrics, 0);
  EXPECT_THAT(servers_.back()->LogTail(), HasSubstr(absl::StrCat("metrics on http://127.0.0.1:", coordinator_metrics,
                                                                 "/metrics")));

  auto stub = v1::MotionSearch::NewStub(rpc::MakeChannel(servers_.back()->address()));
  v1::ListMotionsResponse listed;
  grpc::Status st = stub->ListMotions(Deadline().get(), v1::ListMotionsRequest(), &listed);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_GT(listed.motions_size(), 0);
  v1::GetMotionRequest get;
  v1::Motion motion;
  for (int i = 0; i < 3; ++i) {
    get.set_id(listed.motions(i % listed.motions_size()).id());
    st = stub->GetMotion(Deadline().get(), get, &motion);
    ASSERT_TRUE(st.ok()) << st.error_message();
  }
  get.set_id("no-such-motion");
  EXPECT_EQ(stub->GetMotion(Deadline().get(), get, &motion).error_code(), grpc::StatusCode::NOT_FOUND);

  const Samples coordinator = ScrapeOrFail(coordinator_metrics);
  const std::string requests = "motionsearch_requests_total";
  const std::string public_api = "motionsearch.v1.MotionSearch/";
  EXPECT_EQ(Sample(coordinator, requests, {{"method", public_api + "ListMotions"}, {"code", "OK"}}), 1);
  EXPECT_EQ(Sample(coordinator, requests, {{"method", public_api + "GetMotion"}, {"code", "OK"}}), 3);
  EXPECT_EQ(Sample(coordinator, requests, {{"method", public_api + "GetMotion"}, {"code", "NOT_FOUND"}}), 1);
  EXPECT_EQ(Sample(coordinator, "motionsearch_request_duration_seconds_count",
                   {{"method", public_api + "GetMotion"}, {"code", "OK"}}),
            3);
  EXPECT_GT(SampleOr0(coordinator, "process_resident_memory_bytes", {}), 1 << 20);

  // Every shard took part in the listing, and counted it.
  for (int s = 0; s < kShards; ++s) {
    SCOPED_TRACE(absl::StrCat("shard ", s));
    const Samples shard = ScrapeOrFail(shard_metrics[s]);
    EXPECT_GE(SampleOr0(shard, requests, {{"method", "motionsearch.v1.ShardService/ListMotions"}, {"code", "OK"}}), 1);
    // The public API is not the shard's: nothing of it there.
    EXPECT_EQ(Sample(shard, requests, {{"method", public_api + "ListMotions"}, {"code", "OK"}}), std::nullopt);
  }

  // A graceful stop with the metrics server running stays quick (the
  // client first: an idle one would hold the server's shutdown for 5 s).
  stub.reset();
  const auto start = std::chrono::steady_clock::now();
  absl::StatusOr<int> exit_code = servers_.back()->Terminate(absl::Seconds(10));
  ASSERT_TRUE(exit_code.ok()) << exit_code.status();
  EXPECT_EQ(*exit_code, 0);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(8));
}

// What the coordinator reports of its fan-out: per-shard answers by
// outcome, partial answers, replica states, refusals by reason, and the
// in-flight gauge (back at 0 once the calls are answered).
TEST_F(ServerMetricsClusterTest, TheCoordinatorReportsShardAnswersPartialsStatesAndRefusals) {
  // Readiness asks the shards too: once at start, then not again in this test.
  std::vector<std::string> coordinator_args = {"--library", LibraryPath(), "--shard-insecure",
                                               "--readiness-interval-ms", "86400000"};
  for (int s = 0; s < kShards; ++s) {
    ASSERT_GT(StartWithMetrics(MS_SHARD_BINARY, {"--index", IndexDir(), "--shard", absl::StrCat(s)},
                               absl::StrCat("shard", s)),
              0);
    coordinator_args.insert(coordinator_args.end(), {"--shard", servers_.back()->address()});
  }
  const int metrics_port = StartWithMetrics(MS_COORDINATOR_BINARY, coordinator_args, "coordinator");
  ASSERT_GT(metrics_port, 0);
  const Samples before = ScrapeOrFail(metrics_port);
  auto stub = v1::MotionSearch::NewStub(rpc::MakeChannel(servers_.back()->address()));
  v1::SearchRequest upload;
  upload.mutable_query()->mutable_file()->set_name("walk_01.bvh");
  upload.mutable_query()->mutable_file()->set_content(testing::ReadFileForTest(dir_->File("takes/walk_01.bvh")));
  v1::SearchResponse response;
  grpc::Status st = stub->Search(Deadline().get(), upload, &response);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_FALSE(response.partial());

  // A file that declares far more frames than a query may have: refused on its cost.
  v1::SearchRequest costly;
  costly.mutable_query()->mutable_file()->set_name("long.bvh");
  costly.mutable_query()->mutable_file()->set_content(
      "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n"
      "    OFFSET 0 1 0\n  }\n}\nMOTION\nFrames: 1900000\nFrame Time: 0.008333\n0 0 0\n");
  EXPECT_EQ(stub->Search(Deadline().get(), costly, &response).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);

  servers_[1]->Kill();  // shard 1's only replica
  st = stub->Search(Deadline().get(), upload, &response);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_TRUE(response.partial());

  const Samples m = ScrapeOrFail(metrics_port);
  const std::string answers = "motionsearch_shard_answer_duration_seconds_count";
  const auto added = [&](const rpc::testing::Labels& labels) {
    return SampleOr0(m, answers, labels) - SampleOr0(before, answers, labels);
  };
  EXPECT_EQ(added({{"shard", "0"}, {"outcome", "ok"}}), 2);
  EXPECT_EQ(added({{"shard", "1"}, {"outcome", "ok"}}), 1);
  EXPECT_EQ(Sample(m, answers, {{"shard", "1"}, {"outcome", "unavailable"}}), 1);
  EXPECT_EQ(Sample(m, "motionsearch_partial_answers_total", {}), 1);
  EXPECT_EQ(Sample(m, "motionsearch_refused_requests_total", {{"reason", "cost"}}), 1);
  EXPECT_EQ(Sample(m, "motionsearch_replica_serving", {{"shard", "1"}, {"address", servers_[1]->address()}}), 0);
  EXPECT_EQ(Sample(m, "motionsearch_inflight_bytes", {}), 0);
}

TEST_F(ServerMetricsClusterTest, BadMetricsFlagsStopTheServerWithAClearExit) {
  testing::TempDir dir;
  absl::StatusOr<cluster::CompletedRun> bad_address = cluster::RunToCompletion(
      MS_SHARD_BINARY, {"--index", IndexDir(), "--shard", "0", "--insecure", "--metrics-listen", "9090"}, dir.path());
  ASSERT_TRUE(bad_address.ok()) << bad_address.status();
  EXPECT_EQ(bad_address->exit_code, 2);
  absl::StatusOr<cluster::CompletedRun> lone_port_file = cluster::RunToCompletion(
      MS_COORDINATOR_BINARY,
      {"--library", LibraryPath(), "--shard", "127.0.0.1:1", "--insecure", "--shard-insecure", "--metrics-port-file", "x"},
      dir.path());
  ASSERT_TRUE(lone_port_file.ok()) << lone_port_file.status();
  EXPECT_EQ(lone_port_file->exit_code, 2);
  EXPECT_THAT(lone_port_file->out, ::testing::Not(HasSubstr("metrics on")));
}

}  // namespace
}  // namespace motionsearch
