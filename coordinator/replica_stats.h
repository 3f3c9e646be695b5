// What the coordinator learns about each shard replica from its own calls:
// recent answer latencies (a ring of the last 64, for the p95 that times a
// hedged request, and an EWMA that orders replicas), and whether it is
// failing, with the transitions reported to a ReplicaObserver (by default
// one JSON line on stderr per transition, never one per request).
//
// Thread-safety: LatencyTracker and the observers may be used from many
// threads at once.
#ifndef MOTIONSEARCH_COORDINATOR_REPLICA_STATS_H_
#define MOTIONSEARCH_COORDINATOR_REPLICA_STATS_H_

#include <array>
#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"

namespace motionsearch::coordinator {

using Clock = std::chrono::system_clock;

class LatencyTracker {
 public:
  static constexpr int kWindow = 64;      // latencies kept for the p95
  static constexpr int kMinForP95 = 8;    // fewer: no p95 yet
  static constexpr double kEwmaWeight = 0.2;  // of the newest sample

  void Record(Clock::duration latency);
  // The 95th percentile of the last kWindow latencies; nullopt before kMinForP95.
  std::optional<Clock::duration> P95() const;
  // The exponentially weighted mean; nullopt before the first sample.
  std::optional<Clock::duration> Ewma() const;
  int samples() const;

 private:
  mutable absl::Mutex mu_;
  std::array<int64_t, kWindow> ring_ns_ ABSL_GUARDED_BY(mu_){};
  int count_ ABSL_GUARDED_BY(mu_) = 0;  // samples ever, capped at kWindow for the ring
  int next_ ABSL_GUARDED_BY(mu_) = 0;
  double ewma_ns_ ABSL_GUARDED_BY(mu_) = 0;
  int total_ ABSL_GUARDED_BY(mu_) = 0;
};

enum class ReplicaState { kServing, kFailing };
const char* ReplicaStateName(ReplicaState state);

// Hooks for what the coordinator sees of its replicas (logs, metrics).
// Called on gRPC's callback threads: must be quick and thread-safe.
class ReplicaObserver {
 public:
  virtual ~ReplicaObserver() = default;
  // A replica started failing (`reason`: the failed attempt's status) or
  // answers again (`reason` OK). Transitions only.
  virtual void OnStateChange(int shard, const std::string& replica, ReplicaState state,
                             const absl::Status& reason) = 0;
  // Every finished attempt: how long it took and how it ended.
  virtual void OnAnswer(int shard, const std::string& replica, Clock::duration latency,
                        const absl::Status& status) = 0;

  // The rest have empty defaults, for observers that want them (metrics).
  // One shard's part of a call ended (all its attempts and hedges):
  // `over_budget` when it was left out for not answering within its budget.
  virtual void OnShardDone(int /*shard*/, const absl::Status& /*status*/, Clock::duration /*elapsed*/,
                           bool /*over_budget*/) {}
  // A hedged second request went to `replica`.
  virtual void OnHedge(int /*shard*/, const std::string& /*replica*/) {}
  // A replica left the topology (UpdateTopology).
  virtual void OnReplicaRemoved(int /*shard*/, const std::string& /*replica*/) {}
  // The coordinator answered without every shard.
  virtual void OnPartialAnswer() {}
  // A call was refused before any work: `reason` such as "workers_busy".
  virtual void OnRefused(const std::string& /*reason*/) {}
};

// One JSON line on stderr per state change:
// {"event":"replica_state","shard":1,"replica":"127.0.0.1:7001","state":"failing","reason":"UNAVAILABLE: ..."}
class LogReplicaObserver : public ReplicaObserver {
 public:
  void OnStateChange(int shard, const std::string& replica, ReplicaState state, const absl::Status& reason) override;
  void OnAnswer(int, const std::string&, Clock::duration, const absl::Status&) override {}
};

// Passes every event to each of `observers` (not owned; nulls skipped), in order.
class ReplicaObservers : public ReplicaObserver {
 public:
  explicit ReplicaObservers(std::vector<ReplicaObserver*> observers);
  void OnStateChange(int shard, const std::string& replica, ReplicaState state, const absl::Status& reason) override;
  void OnAnswer(int shard, const std::string& replica, Clock::duration latency, const absl::Status& status) override;
  void OnShardDone(int shard, const absl::Status& status, Clock::duration elapsed, bool over_budget) override;
  void OnHedge(int shard, const std::string& replica) override;
  void OnReplicaRemoved(int shard, const std::string& replica) override;
  void OnPartialAnswer() override;
  void OnRefused(const std::string& reason) override;

 private:
  std::vector<ReplicaObserver*> observers_;
};

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_REPLICA_STATS_H_
