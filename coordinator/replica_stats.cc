#include "coordinator/replica_stats.h"

#include <algorithm>
#include <cstdio>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "rpc/log.h"

namespace motionsearch::coordinator {

void LatencyTracker::Record(Clock::duration latency) {
  const int64_t ns = std::max<int64_t>(0, std::chrono::duration_cast<std::chrono::nanoseconds>(latency).count());
  absl::MutexLock lock(&mu_);
  ring_ns_[next_] = ns;
  next_ = (next_ + 1) % kWindow;
  count_ = std::min(count_ + 1, kWindow);
  ewma_ns_ = total_ == 0 ? static_cast<double>(ns) : kEwmaWeight * ns + (1 - kEwmaWeight) * ewma_ns_;
  ++total_;
}

std::optional<Clock::duration> LatencyTracker::P95() const {
  std::vector<int64_t> sorted;
  {
    absl::MutexLock lock(&mu_);
    if (count_ < kMinForP95) return std::nullopt;
    sorted.assign(ring_ns_.begin(), ring_ns_.begin() + count_);
  }
  // The smallest latency at or above which 5% of the samples lie.
  const size_t rank = (sorted.size() * 95 + 99) / 100 - 1;
  std::nth_element(sorted.begin(), sorted.begin() + rank, sorted.end());
  return std::chrono::duration_cast<Clock::duration>(std::chrono::nanoseconds(sorted[rank]));
}

std::optional<Clock::duration> LatencyTracker::Ewma() const {
  absl::MutexLock lock(&mu_);
  if (total_ == 0) return std::nullopt;
  return std::chrono::duration_cast<Clock::duration>(std::chrono::nanoseconds(static_cast<int64_t>(ewma_ns_)));
}

int LatencyTracker::samples() const {
  absl::MutexLock lock(&mu_);
  return total_;
}

const char* ReplicaStateName(ReplicaState state) {
  return state == ReplicaState::kServing ? "serving" : "failing";
}

void LogReplicaObserver::OnStateChange(int shard, const std::string& replica, ReplicaState state,
                                       const absl::Status& reason) {
  if (reason.ok()) {
    rpc::LogEvent("replica_state", {{"shard", shard}, {"replica", replica}, {"state", ReplicaStateName(state)}});
    return;
  }
  // A reason is an error message: bounded, so a log line stays short.
  std::string why = absl::StrCat(absl::StatusCodeToString(reason.code()), ": ", reason.message());
  if (why.size() > 300) why = why.substr(0, 300) + "...";
  rpc::LogEvent("replica_state",
                {{"shard", shard}, {"replica", replica}, {"state", ReplicaStateName(state)}, {"reason", why}});
}

ReplicaObservers::ReplicaObservers(std::vector<ReplicaObserver*> observers) {
  for (ReplicaObserver* o : observers) {
    if (o != nullptr) observers_.push_back(o);
  }
}

void ReplicaObservers::OnStateChange(int shard, const std::string& replica, ReplicaState state,
                                     const absl::Status& reason) {
  for (ReplicaObserver* o : observers_) o->OnStateChange(shard, replica, state, reason);
}

void ReplicaObservers::OnAnswer(int shard, const std::string& replica, Clock::duration latency,
                                const absl::Status& status) {
  for (ReplicaObserver* o : observers_) o->OnAnswer(shard, replica, latency, status);
}

void ReplicaObservers::OnShardDone(int shard, const absl::Status& status, Clock::duration elapsed, bool over_budget) {
  for (ReplicaObserver* o : observers_) o->OnShardDone(shard, status, elapsed, over_budget);
}

void ReplicaObservers::OnHedge(int shard, const std::string& replica) {
  for (ReplicaObserver* o : observers_) o->OnHedge(shard, replica);
}

void ReplicaObservers::OnReplicaRemoved(int shard, const std::string& replica) {
  for (ReplicaObserver* o : observers_) o->OnReplicaRemoved(shard, replica);
}

void ReplicaObservers::OnPartialAnswer() {
  for (ReplicaObserver* o : observers_) o->OnPartialAnswer();
}

void ReplicaObservers::OnRefused(const std::string& reason) {
  for (ReplicaObserver* o : observers_) o->OnRefused(reason);
}

}  // namespace motionsearch::coordinator
