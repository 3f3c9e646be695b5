#include "coordinator/shard_calls.h"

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
  CallPolicy policy{Clock::now() + std::chrono::seconds(5), std::chrono::milliseconds(500)};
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
  CallPolicy policy{Clock::now() - std::chrono::seconds(1), std::chrono::milliseconds(500)};
  std::vector<CallResult<v1::ShardInfo>> results = CallWithFailover<v1::ShardInfoRequest, v1::ShardInfo>(
      {pool.AttemptOrder(0), pool.AttemptOrder(1)}, std::make_shared<v1::ShardInfoRequest>(), &StartGetInfo, policy,
      nullptr, nullptr);
  ASSERT_EQ(results.size(), 2u);
  for (const auto& r : results) {
    EXPECT_EQ(r.status.code(), absl::StatusCode::kDeadlineExceeded);
    EXPECT_THAT(r.status.message(), ::testing::HasSubstr("no replica could be tried before the deadline"));
  }
}

}  // namespace
}  // namespace motionsearch::coordinator
