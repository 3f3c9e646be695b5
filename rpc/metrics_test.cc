#include "rpc/metrics.h"

#include <algorithm>
#include <chrono>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <grpcpp/client_context.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/server_context.h>

#include "absl/strings/numbers.h"
#include "absl/synchronization/notification.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "rpc/metrics_testing.h"
#include "rpc/serve.h"
#include "tests/support/test_support.h"

namespace motionsearch::rpc {
namespace {

using ::testing::HasSubstr;
using namespace ::motionsearch::rpc::testing;  // NOLINT: the scraping helpers

Samples ScrapeOverHttp(int port) {
  absl::StatusOr<Samples> samples = Scrape(port);
  EXPECT_TRUE(samples.ok()) << samples.status();
  return samples.ok() ? *std::move(samples) : Samples{};
}

Samples Parse(const std::string& text) {
  absl::StatusOr<Samples> samples = ParseSamples(text);
  EXPECT_TRUE(samples.ok()) << samples.status();
  return samples.ok() ? *std::move(samples) : Samples{};
}

// ---- Services: one on the sync API, one on the callback API ----

// GetMotion: NOT_FOUND for id "missing", else OK.
class SyncSearch : public v1::MotionSearch::Service {
  grpc::Status GetMotion(grpc::ServerContext*, const v1::GetMotionRequest* request, v1::Motion*) override {
    if (request->id() == "missing") return grpc::Status(grpc::StatusCode::NOT_FOUND, "no motion 'missing'");
    return grpc::Status::OK;
  }
};

// GetInfo: OK; ListMotions: INVALID_ARGUMENT.
class CallbackShard : public v1::ShardService::CallbackService {
  grpc::ServerUnaryReactor* GetInfo(grpc::CallbackServerContext* context, const v1::ShardInfoRequest*,
                                    v1::ShardInfo* info) override {
    info->set_shard(3);
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    reactor->Finish(grpc::Status::OK);
    return reactor;
  }
  grpc::ServerUnaryReactor* ListMotions(grpc::CallbackServerContext* context, const v1::ShardListMotionsRequest*,
                                        v1::ShardListMotionsResponse*) override {
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    reactor->Finish(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "bad page"));
    return reactor;
  }
};

std::unique_ptr<grpc::ClientContext> Deadline() {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  return context;
}

const std::string kGetMotion = "motionsearch.v1.MotionSearch/GetMotion";
const std::string kGetInfo = "motionsearch.v1.ShardService/GetInfo";
const std::string kListMotions = "motionsearch.v1.ShardService/ListMotions";

class ServedMetricsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<std::unique_ptr<ServerMetrics>> metrics = ServerMetrics::Serve("127.0.0.1:0");
    ASSERT_TRUE(metrics.ok()) << metrics.status();
    metrics_ = *std::move(metrics);
    ServeOptions options;
    options.metrics = metrics_.get();
    absl::StatusOr<StartedServer> server = StartServer(
        options, {{&search_, v1::MotionSearch::service_full_name()}, {&shard_, v1::ShardService::service_full_name()}});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(server->server);
    channel_ = MakeChannel(server->address);
  }
  void TearDown() override {
    if (server_) server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
  }

  grpc::StatusCode GetMotion(const std::string& id) {
    v1::GetMotionRequest request;
    request.set_id(id);
    v1::Motion motion;
    return v1::MotionSearch::NewStub(channel_)->GetMotion(Deadline().get(), request, &motion).error_code();
  }
  grpc::StatusCode GetInfo() {
    v1::ShardInfo info;
    return v1::ShardService::NewStub(channel_)->GetInfo(Deadline().get(), {}, &info).error_code();
  }
  grpc::StatusCode ListMotions() {
    v1::ShardListMotionsResponse response;
    return v1::ShardService::NewStub(channel_)->ListMotions(Deadline().get(), {}, &response).error_code();
  }

  SyncSearch search_;
  CallbackShard shard_;
  std::unique_ptr<ServerMetrics> metrics_;
  std::unique_ptr<grpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
};

TEST_F(ServedMetricsTest, EveryCallIsCountedAndTimedByMethodAndCode) {
  EXPECT_TRUE(metrics_->serving());
  EXPECT_GT(metrics_->port(), 0);
  EXPECT_EQ(metrics_->address(), absl::StrCat("127.0.0.1:", metrics_->port()));
  // One call first, so that the channel is connected before the baseline.
  ASSERT_EQ(GetMotion("warm"), grpc::StatusCode::OK);
  const Samples before = ScrapeOverHttp(metrics_->port());
  ASSERT_FALSE(before.empty());
  ASSERT_EQ(SampleOr0(before, "motionsearch_requests_total", {{"method", kGetMotion}, {"code", "OK"}}), 1);

  for (int i = 0; i < 3; ++i) ASSERT_EQ(GetMotion("a"), grpc::StatusCode::OK);
  for (int i = 0; i < 2; ++i) ASSERT_EQ(GetMotion("missing"), grpc::StatusCode::NOT_FOUND);
  for (int i = 0; i < 4; ++i) ASSERT_EQ(GetInfo(), grpc::StatusCode::OK);
  ASSERT_EQ(ListMotions(), grpc::StatusCode::INVALID_ARGUMENT);

  const Samples after = ScrapeOverHttp(metrics_->port());
  struct Want {
    std::string method, code;
    double calls;
  };
  for (const Want& w : {Want{kGetMotion, "OK", 3}, Want{kGetMotion, "NOT_FOUND", 2}, Want{kGetInfo, "OK", 4},
                        Want{kListMotions, "INVALID_ARGUMENT", 1}, Want{kGetInfo, "INVALID_ARGUMENT", 0},
                        Want{kListMotions, "OK", 0}}) {
    SCOPED_TRACE(absl::StrCat(w.method, " ", w.code));
    const Labels labels = {{"method", w.method}, {"code", w.code}};
    EXPECT_EQ(SampleOr0(after, "motionsearch_requests_total", labels) -
                  SampleOr0(before, "motionsearch_requests_total", labels),
              w.calls);
    EXPECT_EQ(SampleOr0(after, "motionsearch_request_duration_seconds_count", labels) -
                  SampleOr0(before, "motionsearch_request_duration_seconds_count", labels),
              w.calls);
    if (w.calls > 0) {
      Labels inf = labels;
      inf["le"] = "+Inf";
      EXPECT_EQ(SampleOr0(after, "motionsearch_request_duration_seconds_bucket", inf),
                SampleOr0(after, "motionsearch_request_duration_seconds_count", labels));
      // Loopback calls to handlers that do nothing: well under 30 s, above 0.
      Labels slowest = labels;
      slowest["le"] = "30";
      EXPECT_EQ(SampleOr0(after, "motionsearch_request_duration_seconds_bucket", slowest),
                SampleOr0(after, "motionsearch_request_duration_seconds_count", labels));
      EXPECT_GT(SampleOr0(after, "motionsearch_request_duration_seconds_sum", labels), 0);
    }
  }
  // The process's memory is there too.
  EXPECT_GT(SampleOr0(after, "process_resident_memory_bytes", {}), 1 << 20);
}

// A method no service has: gRPC answers UNIMPLEMENTED itself.
grpc::StatusCode CallUnregistered(const std::shared_ptr<grpc::Channel>& channel, const std::string& method) {
  grpc::GenericStub stub(channel);
  grpc::Slice empty("");
  grpc::ByteBuffer request(&empty, 1);  // an empty message (a default ByteBuffer is no message at all)
  grpc::ByteBuffer response;
  std::unique_ptr<grpc::ClientContext> context = Deadline();
  absl::Notification done;
  grpc::Status status;
  stub.UnaryCall(context.get(), method, grpc::StubOptions(), &request, &response, [&](grpc::Status st) {
    status = std::move(st);
    done.Notify();
  });
  done.WaitForNotification();
  return status.error_code();
}

TEST_F(ServedMetricsTest, MethodsNoServiceHasAreCountedAsUnknown) {
  // Else any client could add a series per name it makes up.
  for (const char* name : {"/nope.Nope/A", "/nope.Nope/B", "/motionsearch.v1.ShardService/Nope"}) {
    ASSERT_EQ(CallUnregistered(channel_, name), grpc::StatusCode::UNIMPLEMENTED) << name;
  }
  ASSERT_EQ(GetInfo(), grpc::StatusCode::OK);
  const Samples s = ScrapeOverHttp(metrics_->port());
  EXPECT_EQ(Sample(s, "motionsearch_requests_total", {{"method", "unknown"}, {"code", "UNIMPLEMENTED"}}), 3);
  EXPECT_EQ(Sample(s, "motionsearch_requests_total", {{"method", kGetInfo}, {"code", "OK"}}), 1);
  auto [begin, end] = s.equal_range("motionsearch_requests_total");
  for (auto it = begin; it != end; ++it) {
    EXPECT_THAT(it->second.first.at("method"), ::testing::Not(HasSubstr("Nope")));
  }
}

TEST_F(ServedMetricsTest, OnlyMetricsPathServesAndTheTextHasHelpAndType) {
  ASSERT_EQ(GetInfo(), grpc::StatusCode::OK);  // a family shows once it has a series
  absl::StatusOr<HttpAnswer> answer = HttpGet(metrics_->port(), "/metrics");
  ASSERT_TRUE(answer.ok()) << answer.status();
  EXPECT_THAT(answer->body, HasSubstr("# HELP motionsearch_requests_total RPCs this server finished"));
  EXPECT_THAT(answer->body, HasSubstr("# TYPE motionsearch_requests_total counter"));
  EXPECT_THAT(answer->body, HasSubstr("# TYPE motionsearch_request_duration_seconds histogram"));
  absl::StatusOr<HttpAnswer> other = HttpGet(metrics_->port(), "/secret");
  ASSERT_TRUE(other.ok()) << other.status();
  EXPECT_THAT(other->status_line, HasSubstr(" 404"));
}

TEST(ServerMetricsTest, CoordinatorAndAdmissionCallsAppearWithTheirLabels) {
  ServerMetrics m;
  EXPECT_FALSE(m.serving());
  EXPECT_EQ(m.port(), 0);
  m.RecordShardAnswer(1, grpc::StatusCode::OK, absl::Milliseconds(3));
  m.RecordShardAnswer(1, grpc::StatusCode::OK, absl::Milliseconds(700));
  m.RecordShardAnswer(1, grpc::StatusCode::UNAVAILABLE, absl::Milliseconds(1));
  m.RecordShardOverBudget(2, absl::Milliseconds(250));
  m.CountPartialAnswer();
  m.CountPartialAnswer();
  m.CountHedgedRequest(3);
  m.CountRefused("cost");
  m.CountRefused("cost");
  m.CountRefused("queue_full");
  m.CountRefused("Not A Reason\n");  // counted, under "other"
  m.SetInFlightBytes(12345);
  m.SetReplicaState(0, "127.0.0.1:7001", true);   // first sight: no change counted
  m.SetReplicaState(0, "127.0.0.1:7001", false);  // serving -> failing
  m.SetReplicaState(0, "127.0.0.1:7001", false);  // no change
  m.SetReplicaState(0, "127.0.0.1:7001", true);   // failing -> serving
  m.SetReplicaState(0, "127.0.0.1:7002", false);
  m.SetReplicaState(1, "127.0.0.1:7003", true);

  Samples s = Parse(m.Scrape());
  const std::string shard_hist = "motionsearch_shard_answer_duration_seconds";
  EXPECT_EQ(SampleOr0(s, shard_hist + "_count", {{"shard", "1"}, {"outcome", "ok"}}), 2);
  EXPECT_EQ(SampleOr0(s, shard_hist + "_bucket", {{"shard", "1"}, {"outcome", "ok"}, {"le", "0.005"}}), 1);
  EXPECT_EQ(SampleOr0(s, shard_hist + "_bucket", {{"shard", "1"}, {"outcome", "ok"}, {"le", "1"}}), 2);
  EXPECT_NEAR(SampleOr0(s, shard_hist + "_sum", {{"shard", "1"}, {"outcome", "ok"}}), 0.703, 1e-9);
  EXPECT_EQ(SampleOr0(s, shard_hist + "_count", {{"shard", "1"}, {"outcome", "unavailable"}}), 1);
  EXPECT_EQ(SampleOr0(s, shard_hist + "_count", {{"shard", "2"}, {"outcome", "budget_exceeded"}}), 1);
  EXPECT_EQ(Sample(s, "motionsearch_partial_answers_total", {}), 2);
  EXPECT_EQ(Sample(s, "motionsearch_hedged_requests_total", {{"shard", "3"}}), 1);
  EXPECT_EQ(Sample(s, "motionsearch_refused_requests_total", {{"reason", "cost"}}), 2);
  EXPECT_EQ(Sample(s, "motionsearch_refused_requests_total", {{"reason", "queue_full"}}), 1);
  EXPECT_EQ(Sample(s, "motionsearch_refused_requests_total", {{"reason", "other"}}), 1);
  EXPECT_EQ(Sample(s, "motionsearch_inflight_bytes", {}), 12345);
  EXPECT_EQ(Sample(s, "motionsearch_replica_serving", {{"shard", "0"}, {"address", "127.0.0.1:7001"}}), 1);
  EXPECT_EQ(Sample(s, "motionsearch_replica_serving", {{"shard", "0"}, {"address", "127.0.0.1:7002"}}), 0);
  EXPECT_EQ(Sample(s, "motionsearch_replica_serving", {{"shard", "1"}, {"address", "127.0.0.1:7003"}}), 1);
  const std::string changes = "motionsearch_replica_state_changes_total";
  EXPECT_EQ(Sample(s, changes, {{"shard", "0"}, {"address", "127.0.0.1:7001"}, {"state", "failing"}}), 1);
  EXPECT_EQ(Sample(s, changes, {{"shard", "0"}, {"address", "127.0.0.1:7001"}, {"state", "serving"}}), 1);
  EXPECT_EQ(Sample(s, changes, {{"shard", "0"}, {"address", "127.0.0.1:7002"}, {"state", "failing"}}), std::nullopt);
  // No interceptor without a server: no request series at all.
  EXPECT_EQ(s.count("motionsearch_requests_total"), 0u);

  // A source replaces the set value and is asked at each scrape; a replica
  // that left the topology leaves the gauge.
  int64_t held = 777;
  m.SetInFlightBytesSource([&held] { return held; });
  m.ForgetReplica(0, "127.0.0.1:7002");
  s = Parse(m.Scrape());
  EXPECT_EQ(Sample(s, "motionsearch_inflight_bytes", {}), 777);
  EXPECT_EQ(Sample(s, "motionsearch_replica_serving", {{"shard", "0"}, {"address", "127.0.0.1:7002"}}), std::nullopt);
  EXPECT_EQ(Sample(s, "motionsearch_replica_serving", {{"shard", "0"}, {"address", "127.0.0.1:7001"}}), 1);
  held = 5;
  EXPECT_EQ(Sample(Parse(m.Scrape()), "motionsearch_inflight_bytes", {}), 5);
}

TEST(ServerMetricsTest, MetricsThatDoNotServeAddNoInterceptor) {
  ServerMetrics m;
  SyncSearch search;
  ServeOptions options;
  options.metrics = &m;
  absl::StatusOr<StartedServer> server = StartServer(options, {{&search, v1::MotionSearch::service_full_name()}});
  ASSERT_TRUE(server.ok()) << server.status();
  v1::Motion motion;
  EXPECT_TRUE(v1::MotionSearch::NewStub(MakeChannel(server->address))
                  ->GetMotion(Deadline().get(), v1::GetMotionRequest(), &motion)
                  .ok());
  EXPECT_EQ(Parse(m.Scrape()).count("motionsearch_requests_total"), 0u);
  server->server->Shutdown(std::chrono::system_clock::now());
}

TEST(ServerMetricsTest, APortInUseIsRefusedAndFlagsAreChecked) {
  absl::StatusOr<std::unique_ptr<ServerMetrics>> a = ServerMetrics::Serve("127.0.0.1:0");
  ASSERT_TRUE(a.ok()) << a.status();
  absl::StatusOr<std::unique_ptr<ServerMetrics>> b = ServerMetrics::Serve((*a)->address());
  EXPECT_EQ(b.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(b.status().message(), HasSubstr("cannot listen on " + (*a)->address()));

  flags::VerbSpec spec{"motionsearch-test-server", "", "", ServeFlags()};
  const auto parse = [&spec](const std::vector<std::string>& argv) -> absl::StatusOr<ServeOptions> {
    absl::StatusOr<flags::Args> args = flags::Args::Parse(spec, argv);
    if (!args.ok()) return args.status();
    return ServeOptionsFromArgs(*args);
  };
  EXPECT_THAT(parse({"--metrics-listen", "9090"}).status().message(), HasSubstr("--metrics-listen: expected HOST:PORT"));
  EXPECT_THAT(parse({"--metrics-port-file", "/tmp/x"}).status().message(), HasSubstr("needs --metrics-listen"));
  absl::StatusOr<ServeOptions> off = parse({"--insecure"});
  ASSERT_TRUE(off.ok());
  EXPECT_TRUE(off->metrics_listen.empty());
  absl::StatusOr<std::unique_ptr<ServerMetrics>> unserved = StartMetrics(*off);
  ASSERT_TRUE(unserved.ok());
  EXPECT_FALSE((*unserved)->serving());

  ::motionsearch::testing::TempDir dir;
  absl::StatusOr<ServeOptions> on = parse({"--insecure", "--metrics-listen", "127.0.0.1:0", "--metrics-port-file", dir.File("m.port")});
  ASSERT_TRUE(on.ok()) << on.status();
  absl::StatusOr<std::unique_ptr<ServerMetrics>> served = StartMetrics(*on);
  ASSERT_TRUE(served.ok()) << served.status();
  std::ifstream port_file(dir.File("m.port"));
  int written = 0;
  ASSERT_TRUE(port_file >> written);
  EXPECT_EQ(written, (*served)->port());
  EXPECT_TRUE(HttpGet(written, "/metrics").ok());
}

// Not a regular test (it times things): the interceptor's cost per call.
// Run with --gtest_also_run_disabled_tests --gtest_filter='*Overhead*'.
TEST(ServerMetricsBenchmark, DISABLED_InterceptorOverhead) {
  constexpr int kCalls = 4000;
  const auto time_calls = [](ServerMetrics* metrics) {
    SyncSearch search;
    ServeOptions options;
    options.metrics = metrics;
    absl::StatusOr<StartedServer> server = StartServer(options, {{&search, v1::MotionSearch::service_full_name()}});
    EXPECT_TRUE(server.ok());
    auto stub = v1::MotionSearch::NewStub(MakeChannel(server->address));
    v1::Motion motion;
    for (int i = 0; i < 200; ++i) stub->GetMotion(Deadline().get(), v1::GetMotionRequest(), &motion);  // warm up
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < kCalls; ++i) stub->GetMotion(Deadline().get(), v1::GetMotionRequest(), &motion);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    server->server->Shutdown(std::chrono::system_clock::now());
    return seconds / kCalls;
  };
  absl::StatusOr<std::unique_ptr<ServerMetrics>> metrics = ServerMetrics::Serve("127.0.0.1:0");
  ASSERT_TRUE(metrics.ok());
  // Interleaved rounds, the best of each kept: the machine's noise only
  // ever adds time, so the minimum is the closest to the cost itself.
  double without = 1e9, with = 1e9;
  for (int round = 0; round < 7; ++round) {
    without = std::min(without, time_calls(nullptr));
    with = std::min(with, time_calls(metrics->get()));
  }
  std::printf("unary call on loopback, best of 7 rounds of %d: %.1f us without metrics, %.1f us with; ratio %.3f\n",
              kCalls, without * 1e6, with * 1e6, with / without);
  // And the recording alone, without gRPC around it.
  ServerMetrics alone;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < 100000; ++i) alone.RecordRequest(kGetMotion, grpc::StatusCode::OK, absl::Microseconds(50));
  std::printf("RecordRequest alone: %.0f ns\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / 100000 * 1e9);
}

}  // namespace
}  // namespace motionsearch::rpc
