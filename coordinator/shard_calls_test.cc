#include "coordinator/shard_calls.h"

#include <grpcpp/security/server_credentials.h>
#include <grpcpp/server_builder.h>

#include <thread>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch::coordinator {
namespace {

std::vector<std::string> Addresses(const std::vector<std::shared_ptr<Replica>>& order) {
  std::vector<std::string> out;
  for (const auto& r : order) out.push_back(r->address());
  return out;
}

Topology TwoShards() {
  Topology t;
  t.shards = {{"127.0.0.1:1"}, {"127.0.0.1:2", "127.0.0.1:3", "127.0.0.1:4"}};
  return t;
}

TEST(ShardPoolTest, ReplicasTakeTurnsLeadingTheOrder) {
  ShardPool pool(TwoShards(), 4);
  ASSERT_EQ(pool.num_shards(), 2);
  EXPECT_THAT(Addresses(pool.AttemptOrder(1)), ::testing::ElementsAre("127.0.0.1:2", "127.0.0.1:3", "127.0.0.1:4"));
  EXPECT_THAT(Addresses(pool.AttemptOrder(1)), ::testing::ElementsAre("127.0.0.1:3", "127.0.0.1:4", "127.0.0.1:2"));
  EXPECT_THAT(Addresses(pool.AttemptOrder(0)), ::testing::ElementsAre("127.0.0.1:1"));
  EXPECT_EQ(pool.replicas(1)[2]->shard(), 1);
}

TEST(ShardPoolTest, AReplicaThatFailedGoesLastForAWhile) {
  ShardPool pool(TwoShards(), 4);
  pool.replicas(1)[0]->MarkFailed();
  EXPECT_TRUE(pool.replicas(1)[0]->RecentlyFailed(Clock::now()));
  EXPECT_FALSE(pool.replicas(1)[0]->RecentlyFailed(Clock::now() + std::chrono::seconds(10)));
  for (int i = 0; i < 3; ++i) EXPECT_EQ(pool.AttemptOrder(1).back()->address(), "127.0.0.1:2") << i;
}

TEST(CallWithFailoverTest, UnreachableReplicasEndInTimeNamingEachAttempt) {
  // Nothing listens on these ports: every attempt fails, within the deadline.
  Topology t;
  t.shards = {{"127.0.0.1:1", "127.0.0.1:9"}};
  ShardPool pool(t, 4);
  CallPolicy policy;
  policy.deadline = Clock::now() + std::chrono::seconds(5);
  policy.attempt_timeout = std::chrono::milliseconds(500);
  const auto start = std::chrono::steady_clock::now();
  std::vector<CallResult<v1::ShardInfo>> results = CallWithFailover<v1::ShardInfoRequest, v1::ShardInfo>(
      {pool.AttemptOrder(0)}, std::make_shared<v1::ShardInfoRequest>(), &StartGetInfo, policy, nullptr, nullptr);
  ASSERT_EQ(results.size(), 1u);
  EXPECT_EQ(results[0].status.code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(results[0].status.message(), ::testing::HasSubstr("127.0.0.1:1: UNAVAILABLE"));
  EXPECT_THAT(results[0].status.message(), ::testing::HasSubstr("127.0.0.1:9: UNAVAILABLE"));
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
}

TEST(CallWithFailoverTest, APassedDeadlineTriesNothing) {
  ShardPool pool(TwoShards(), 4);
  CallPolicy policy;
  policy.deadline = Clock::now() - std::chrono::seconds(1);
  policy.attempt_timeout = std::chrono::milliseconds(500);
  std::vector<CallResult<v1::ShardInfo>> results = CallWithFailover<v1::ShardInfoRequest, v1::ShardInfo>(
      {pool.AttemptOrder(0), pool.AttemptOrder(1)}, std::make_shared<v1::ShardInfoRequest>(), &StartGetInfo, policy,
      nullptr, nullptr);
  ASSERT_EQ(results.size(), 2u);
  for (const auto& r : results) {
    EXPECT_EQ(r.status.code(), absl::StatusCode::kDeadlineExceeded);
    EXPECT_THAT(r.status.message(), ::testing::HasSubstr("no replica could be tried before the deadline"));
  }
}

// A ShardService whose GetInfo answers at once, or never (until released):
// a hung server behind a live connection, as a SIGSTOPped shard looks.
class TestShard final : public v1::ShardService::CallbackService {
 public:
  explicit TestShard(bool hang) : hang_(hang) {
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port_);
    builder.RegisterService(this);
    server_ = builder.BuildAndStart();
  }
  ~TestShard() override {
    {
      absl::MutexLock lock(&mu_);
      for (grpc::ServerUnaryReactor* r : held_) r->Finish(grpc::Status::CANCELLED);
      held_.clear();
    }
    server_->Shutdown(std::chrono::system_clock::now());
  }
  std::string address() const { return absl::StrCat("127.0.0.1:", port_); }

  grpc::ServerUnaryReactor* GetInfo(grpc::CallbackServerContext* context, const v1::ShardInfoRequest*,
                                    v1::ShardInfo* response) override {
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    if (!hang_) {
      response->set_num_motions(7);
      reactor->Finish(grpc::Status::OK);
      return reactor;
    }
    absl::MutexLock lock(&mu_);
    held_.push_back(reactor);
    return reactor;
  }

 private:
  const bool hang_;
  int port_ = 0;
  std::unique_ptr<grpc::Server> server_;
  absl::Mutex mu_;
  std::vector<grpc::ServerUnaryReactor*> held_ ABSL_GUARDED_BY(mu_);
};

// What a metrics observer would count.
class CountingObserver : public ReplicaObserver {
 public:
  void OnStateChange(int, const std::string&, ReplicaState, const absl::Status&) override {}
  void OnAnswer(int, const std::string&, Clock::duration, const absl::Status&) override {}
  void OnShardDone(int, const absl::Status& status, Clock::duration, bool over_budget) override {
    absl::MutexLock lock(&mu);
    done.push_back(status.code());
    budget_exceeded += over_budget ? 1 : 0;
  }
  void OnHedge(int, const std::string& replica) override {
    absl::MutexLock lock(&mu);
    hedged.push_back(replica);
  }
  absl::Mutex mu;
  std::vector<absl::StatusCode> done;
  std::vector<std::string> hedged;
  int budget_exceeded = 0;
};

// gRPC 1.51 runs callbacks on a process-wide completion queue that lives
// while some server or channel uses it; destroyed and recreated between
// tests, from inside a callback that drops the last channel, it aborts. A
// server for the whole test program keeps it (as a real coordinator's own
// server does).
class KeepCallbackQueue : public ::testing::Environment {
 public:
  // Never deleted: it must outlive every channel, also those gRPC releases at exit.
  void SetUp() override { new TestShard(/*hang=*/false); }
};
const ::testing::Environment* const keep_callback_queue =
    ::testing::AddGlobalTestEnvironment(new KeepCallbackQueue);

TEST(CallWithFailoverTest, AHungSingleReplicaCostsItsBudgetNotTheDeadline) {
  TestShard hung(/*hang=*/true);
  Topology t;
  t.shards = {{hung.address()}};
  CountingObserver observer;
  ShardPool pool(t, 4, nullptr, &observer);
  CallPolicy policy;
  policy.deadline = Clock::now() + std::chrono::seconds(20);
  policy.shard_budget = std::chrono::milliseconds(300);
  const auto start = std::chrono::steady_clock::now();
  std::vector<CallResult<v1::ShardInfo>> results = CallWithFailover<v1::ShardInfoRequest, v1::ShardInfo>(
      {pool.AttemptOrder(0)}, std::make_shared<v1::ShardInfoRequest>(), &StartGetInfo, policy, nullptr, nullptr);
  ASSERT_EQ(results.size(), 1u);
  EXPECT_EQ(results[0].status.code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_THAT(std::string(results[0].status.message()),
              ::testing::StartsWith("no answer within the shard budget (300 ms): " + hung.address()));
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));  // 20 s without the budget
  absl::MutexLock lock(&observer.mu);
  EXPECT_THAT(observer.done, ::testing::ElementsAre(absl::StatusCode::kDeadlineExceeded));
  EXPECT_EQ(observer.budget_exceeded, 1);
}

TEST(CallWithFailoverTest, StartCallsWithFailoverCallsBackWithoutAWaitingThread) {
  TestShard hung(/*hang=*/true);
  Topology t;
  t.shards = {{hung.address()}, {"127.0.0.1:1"}};
  ShardPool pool(t, 4);
  CallPolicy policy;
  policy.deadline = Clock::now() + std::chrono::seconds(20);
  policy.shard_budget = std::chrono::milliseconds(300);
  absl::Notification done;
  std::vector<CallResult<v1::ShardInfo>> got;
  std::shared_ptr<FanOut> calls = StartCallsWithFailover<v1::ShardInfoRequest, v1::ShardInfo>(
      {pool.AttemptOrder(0), pool.AttemptOrder(1)}, std::make_shared<v1::ShardInfoRequest>(), &StartGetInfo, policy,
      nullptr, [&](std::vector<CallResult<v1::ShardInfo>> r) {
        got = std::move(r);
        done.Notify();
      });
  ASSERT_TRUE(done.WaitForNotificationWithTimeout(absl::Seconds(5)));
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].status.code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_EQ(got[1].status.code(), absl::StatusCode::kUnavailable);
}

TEST(CallWithFailoverTest, AHedgeToTheNextReplicaAnswersForAHungFirstOne) {
  TestShard hung(/*hang=*/true), fast(/*hang=*/false);
  CountingObserver observer;
  auto first = std::make_shared<Replica>(hung.address(), 0, 4, nullptr, &observer);
  auto second = std::make_shared<Replica>(fast.address(), 0, 4, nullptr, &observer);
  CallPolicy policy;
  policy.deadline = Clock::now() + std::chrono::seconds(20);
  policy.attempt_timeout = std::chrono::seconds(10);  // failover alone would wait this long
  const auto start = std::chrono::steady_clock::now();
  std::vector<CallResult<v1::ShardInfo>> results = CallWithFailover<v1::ShardInfoRequest, v1::ShardInfo>(
      {{first, second}}, std::make_shared<v1::ShardInfoRequest>(), &StartGetInfo, policy, nullptr, nullptr);
  ASSERT_TRUE(results[0].status.ok()) << results[0].status;
  EXPECT_EQ(results[0].replica, fast.address());
  EXPECT_EQ(results[0].response.num_motions(), 7);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  // The loser counts as at least as slow as the hedge delay (once its
  // cancellation comes back, which may be just after the answer); the winner answered.
  for (int i = 0; i < 200 && first->latency().samples() == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(first->latency().samples(), 1);
  EXPECT_EQ(second->latency().samples(), 1);
  EXPECT_GE(*first->latency().Ewma(), Clock::duration(policy.hedge.unknown));
  absl::MutexLock lock(&observer.mu);
  EXPECT_THAT(observer.hedged, ::testing::ElementsAre(fast.address()));
  EXPECT_THAT(observer.done, ::testing::ElementsAre(absl::StatusCode::kOk));
  EXPECT_EQ(observer.budget_exceeded, 0);
}

TEST(CallWithFailoverTest, WithoutHedgingAHungFirstReplicaCostsTheAttemptTimeout) {
  TestShard hung(/*hang=*/true), fast(/*hang=*/false);
  auto first = std::make_shared<Replica>(hung.address(), 0, 4);
  auto second = std::make_shared<Replica>(fast.address(), 0, 4);
  CallPolicy policy;
  policy.deadline = Clock::now() + std::chrono::seconds(20);
  policy.attempt_timeout = std::chrono::milliseconds(400);
  policy.hedge.enabled = false;
  const auto start = std::chrono::steady_clock::now();
  std::vector<CallResult<v1::ShardInfo>> results = CallWithFailover<v1::ShardInfoRequest, v1::ShardInfo>(
      {{first, second}}, std::make_shared<v1::ShardInfoRequest>(), &StartGetInfo, policy, nullptr, nullptr);
  ASSERT_TRUE(results[0].status.ok()) << results[0].status;
  EXPECT_EQ(results[0].replica, fast.address());
  // At least the attempt timeout, less a little: gRPC's timers may fire a
  // fraction of a millisecond early (399.6 ms was seen in CI).
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(395));
  EXPECT_TRUE(first->failing());
}

TEST(CallWithFailoverTest, CancelEndsTheCallsAtOnce) {
  TestShard hung(/*hang=*/true);
  Topology t;
  t.shards = {{hung.address()}};
  ShardPool pool(t, 4);
  CallPolicy policy;
  policy.deadline = Clock::now() + std::chrono::seconds(20);
  absl::Notification done;
  absl::Status status;
  std::shared_ptr<FanOut> calls = StartCallsWithFailover<v1::ShardInfoRequest, v1::ShardInfo>(
      {pool.AttemptOrder(0)}, std::make_shared<v1::ShardInfoRequest>(), &StartGetInfo, policy, nullptr,
      [&](std::vector<CallResult<v1::ShardInfo>> r) {
        status = r[0].status;
        done.Notify();
      });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  calls->Cancel();
  ASSERT_TRUE(done.WaitForNotificationWithTimeout(absl::Seconds(5)));
  EXPECT_EQ(status.code(), absl::StatusCode::kCancelled);
}

}  // namespace
}  // namespace motionsearch::coordinator
