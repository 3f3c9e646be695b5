#include "coordinator/metrics_observer.h"

#include "absl/time/time.h"

namespace motionsearch::coordinator {

void MetricsObserver::OnStateChange(int shard, const std::string& replica, ReplicaState state, const absl::Status&) {
  metrics_->SetReplicaState(shard, replica, state == ReplicaState::kServing);
}

void MetricsObserver::OnShardDone(int shard, const absl::Status& status, Clock::duration elapsed, bool over_budget) {
  const absl::Duration d = absl::FromChrono(elapsed);
  if (over_budget) {
    metrics_->RecordShardOverBudget(shard, d);
  } else {
    metrics_->RecordShardAnswer(shard, static_cast<grpc::StatusCode>(status.code()), d);
  }
}

void MetricsObserver::OnHedge(int shard, const std::string&) { metrics_->CountHedgedRequest(shard); }

void MetricsObserver::OnReplicaRemoved(int shard, const std::string& replica) { metrics_->ForgetReplica(shard, replica); }

void MetricsObserver::OnPartialAnswer() { metrics_->CountPartialAnswer(); }

void MetricsObserver::OnRefused(const std::string& reason) { metrics_->CountRefused(reason); }

}  // namespace motionsearch::coordinator
