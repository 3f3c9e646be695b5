// The coordinator's view of its replicas, as Prometheus metrics
// (docs/observability.md): per-shard answer latency by outcome, hedges,
// partial answers, refused calls and replica states, recorded into the
// process's ServerMetrics. Thread-safe, as ServerMetrics is.
#ifndef MOTIONSEARCH_COORDINATOR_METRICS_OBSERVER_H_
#define MOTIONSEARCH_COORDINATOR_METRICS_OBSERVER_H_

#include <string>

#include "coordinator/replica_stats.h"
#include "rpc/metrics.h"

namespace motionsearch::coordinator {

class MetricsObserver : public ReplicaObserver {
 public:
  // `metrics` is not owned and must outlive the observer.
  explicit MetricsObserver(rpc::ServerMetrics* metrics) : metrics_(metrics) {}

  void OnStateChange(int shard, const std::string& replica, ReplicaState state, const absl::Status& reason) override;
  // Per attempt: nothing (the per-shard figure is OnShardDone's).
  void OnAnswer(int, const std::string&, Clock::duration, const absl::Status&) override {}
  void OnShardDone(int shard, const absl::Status& status, Clock::duration elapsed, bool over_budget) override;
  void OnHedge(int shard, const std::string& replica) override;
  void OnReplicaRemoved(int shard, const std::string& replica) override;
  void OnPartialAnswer() override;
  void OnRefused(const std::string& reason) override;

 private:
  rpc::ServerMetrics* const metrics_;
};

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_METRICS_OBSERVER_H_
