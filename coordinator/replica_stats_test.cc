#include "coordinator/replica_stats.h"
#include <set>

#include "coordinator/shard_calls.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch::coordinator {
namespace {

using std::chrono::milliseconds;

TEST(LatencyTrackerTest, NoFiguresBeforeSamples) {
  LatencyTracker t;
  EXPECT_FALSE(t.Ewma().has_value());
  EXPECT_FALSE(t.P95().has_value());
  for (int i = 0; i < LatencyTracker::kMinForP95 - 1; ++i) t.Record(milliseconds(5));
  EXPECT_TRUE(t.Ewma().has_value());
  EXPECT_FALSE(t.P95().has_value());
  t.Record(milliseconds(5));
  ASSERT_TRUE(t.P95().has_value());
  EXPECT_EQ(*t.P95(), milliseconds(5));
}

TEST(LatencyTrackerTest, P95IsTheTailOfTheRecentWindow) {
  LatencyTracker t;
  // 1..100 ms: the last 64 are 37..100 ms, whose p95 is the 61st of them, 97 ms.
  for (int ms = 1; ms <= 100; ++ms) t.Record(milliseconds(ms));
  ASSERT_TRUE(t.P95().has_value());
  EXPECT_EQ(*t.P95(), milliseconds(97));
  // Old samples age out: 64 fast answers make the p95 fast again.
  for (int i = 0; i < LatencyTracker::kWindow; ++i) t.Record(milliseconds(2));
  EXPECT_EQ(*t.P95(), milliseconds(2));
}

TEST(LatencyTrackerTest, EwmaFollowsTheNewestSamples) {
  LatencyTracker t;
  t.Record(milliseconds(100));
  EXPECT_EQ(*t.Ewma(), milliseconds(100));
  for (int i = 0; i < 50; ++i) t.Record(milliseconds(10));
  EXPECT_LT(*t.Ewma(), milliseconds(11));
  EXPECT_GE(*t.Ewma(), milliseconds(10));
}

class RecordingObserver : public ReplicaObserver {
 public:
  void OnStateChange(int shard, const std::string& replica, ReplicaState state, const absl::Status& reason) override {
    lines.push_back(absl::StrCat(shard, " ", replica, " ", ReplicaStateName(state), " ", reason.ToString()));
  }
  void OnAnswer(int, const std::string&, Clock::duration, const absl::Status&) override { ++answers; }
  std::vector<std::string> lines;
  int answers = 0;
};

TEST(ReplicaTest, StateChangesAreReportedOncePerTransition) {
  RecordingObserver observer;
  Replica r("127.0.0.1:1", 2, 4, nullptr, &observer);
  r.RecordAttempt(milliseconds(3), absl::OkStatus(), false);  // serving from the start: no line
  r.RecordAttempt(milliseconds(3), absl::UnavailableError("connection refused"), false);
  r.RecordAttempt(milliseconds(3), absl::UnavailableError("connection refused"), false);
  r.RecordAttempt(milliseconds(3), absl::NotFoundError("no such take"), false);  // an answer: it serves
  r.RecordAttempt(milliseconds(3), absl::OkStatus(), false);
  EXPECT_EQ(observer.answers, 5);
  EXPECT_THAT(observer.lines,
              ::testing::ElementsAre("2 127.0.0.1:1 failing UNAVAILABLE: connection refused", "2 127.0.0.1:1 serving OK"));
  EXPECT_TRUE(r.RecentlyFailed(Clock::now()));
}

// Replica choice by observed latency.
std::vector<std::string> Addresses(const std::vector<std::shared_ptr<Replica>>& order) {
  std::vector<std::string> out;
  for (const auto& r : order) out.push_back(r->address());
  return out;
}

std::vector<std::shared_ptr<Replica>> Three() {
  return {std::make_shared<Replica>("127.0.0.1:1", 0, 4), std::make_shared<Replica>("127.0.0.1:2", 0, 4),
          std::make_shared<Replica>("127.0.0.1:3", 0, 4)};
}

TEST(ChooseOrderTest, TheFastestGoesFirstThenByLatency) {
  auto replicas = Three();
  for (int i = 0; i < 10; ++i) {
    replicas[0]->latency().Record(milliseconds(40));
    replicas[1]->latency().Record(milliseconds(5));
    replicas[2]->latency().Record(milliseconds(20));
  }
  for (uint32_t turn = 0; turn < 4; ++turn) {
    EXPECT_THAT(Addresses(ChooseOrder(replicas, Clock::now(), turn)),
                ::testing::ElementsAre("127.0.0.1:2", "127.0.0.1:3", "127.0.0.1:1"));
  }
}

TEST(ChooseOrderTest, CloseOnesTakeTurnsAndFailedOnesGoLast) {
  auto replicas = Three();
  for (int i = 0; i < 10; ++i) {
    replicas[0]->latency().Record(milliseconds(10));
    replicas[1]->latency().Record(milliseconds(11));
    replicas[2]->latency().Record(milliseconds(10));
  }
  std::set<std::string> leaders;
  for (uint32_t turn = 0; turn < 3; ++turn) leaders.insert(ChooseOrder(replicas, Clock::now(), turn)[0]->address());
  EXPECT_EQ(leaders.size(), 3u);
  replicas[0]->MarkFailed();
  for (uint32_t turn = 0; turn < 3; ++turn) {
    EXPECT_EQ(ChooseOrder(replicas, Clock::now(), turn).back()->address(), "127.0.0.1:1");
  }
}

TEST(HedgeDelayTest, P95WithAFloor) {
  Replica r("127.0.0.1:1", 0, 4);
  HedgePolicy policy;
  EXPECT_EQ(internal::HedgeDelay(r, policy), Clock::duration(policy.unknown));
  for (int i = 0; i < 20; ++i) r.latency().Record(milliseconds(1));
  EXPECT_EQ(internal::HedgeDelay(r, policy), Clock::duration(policy.floor));
  for (int i = 0; i < 64; ++i) r.latency().Record(milliseconds(300));
  EXPECT_EQ(internal::HedgeDelay(r, policy), Clock::duration(milliseconds(300)));
}

}  // namespace
}  // namespace motionsearch::coordinator
