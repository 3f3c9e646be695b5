#include "coordinator/shard_calls.h"

#include <map>
#include <utility>

#include "rpc/serve.h"

namespace motionsearch::coordinator {
namespace {

// How long a replica that failed is tried after its healthy siblings.
constexpr std::chrono::seconds kAvoidAfterFailure{3};
// Replicas whose EWMA is within this of the fastest's count as equally fast
// and take turns, so that load spreads instead of piling on one.
constexpr double kCloseRatio = 1.25;
constexpr std::chrono::milliseconds kCloseSlack{1};

int64_t Nanos(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

// Errors that are the request's fault, or ours: the replica answered.
bool ReplicaAnswered(const absl::Status& st) {
  return st.ok() || internal::EndsTheCall(st.code()) || st.code() == absl::StatusCode::kCancelled;
}

}  // namespace

Replica::Replica(std::string address, int shard, int max_message_mb,
                 std::shared_ptr<grpc::ChannelCredentials> credentials, ReplicaObserver* observer)
    : address_(std::move(address)), shard_(shard), observer_(observer) {
  std::shared_ptr<grpc::Channel> channel =
      credentials ? rpc::MakeChannel(address_, credentials, max_message_mb) : rpc::MakeChannel(address_, max_message_mb);
  // Connect now rather than on the first query, which then need not wait for it.
  channel->GetState(/*try_to_connect=*/true);
  stub_ = v1::ShardService::NewStub(channel);
}

void Replica::MarkFailed() { avoid_until_ns_.store(Nanos(Clock::now() + kAvoidAfterFailure), std::memory_order_relaxed); }

bool Replica::RecentlyFailed(Clock::time_point now) const {
  return avoid_until_ns_.load(std::memory_order_relaxed) > Nanos(now);
}

void Replica::SetFailing(bool failing, const absl::Status& reason) {
  bool was = !failing;
  if (!failing_.compare_exchange_strong(was, failing)) return;  // no transition
  if (observer_ != nullptr) {
    observer_->OnStateChange(shard_, address_, failing ? ReplicaState::kFailing : ReplicaState::kServing, reason);
  }
}

void Replica::RecordAttempt(Clock::duration elapsed, const absl::Status& status, bool lost_hedge) {
  if (observer_ != nullptr) observer_->OnAnswer(shard_, address_, elapsed, status);
  if (lost_hedge) {
    // Slower than its sibling this time: at least this slow.
    latency_.Record(elapsed);
    return;
  }
  if (ReplicaAnswered(status)) {
    if (status.code() == absl::StatusCode::kCancelled) return;
    latency_.Record(elapsed);
    SetFailing(false, absl::OkStatus());
    return;
  }
  // A timed-out attempt took at least this long.
  if (status.code() == absl::StatusCode::kDeadlineExceeded) latency_.Record(elapsed);
  MarkFailed();
  SetFailing(true, status);
}

std::vector<std::shared_ptr<Replica>> ChooseOrder(const std::vector<std::shared_ptr<Replica>>& replicas,
                                                  Clock::time_point now, uint32_t turn) {
  struct Candidate {
    std::shared_ptr<Replica> replica;
    Clock::duration ewma;  // zero before the first sample: try it, to learn it
  };
  std::vector<Candidate> healthy;
  std::vector<std::shared_ptr<Replica>> failed;
  for (const std::shared_ptr<Replica>& r : replicas) {
    if (r->RecentlyFailed(now)) {
      failed.push_back(r);
    } else {
      healthy.push_back({r, r->latency().Ewma().value_or(Clock::duration::zero())});
    }
  }
  std::vector<std::shared_ptr<Replica>> order;
  if (!healthy.empty()) {
    // Stable: equal ones keep the topology's order, for the rotation below.
    std::stable_sort(healthy.begin(), healthy.end(),
                     [](const Candidate& a, const Candidate& b) { return a.ewma < b.ewma; });
    const auto fastest = healthy.front().ewma;
    const auto close_limit =
        std::chrono::duration_cast<Clock::duration>(fastest * kCloseRatio) + kCloseSlack;
    size_t close = 0;
    while (close < healthy.size() && healthy[close].ewma <= close_limit) ++close;
    // The close ones back in the topology's order, then rotated by `turn`.
    std::vector<std::shared_ptr<Replica>> close_ones;
    for (const std::shared_ptr<Replica>& r : replicas) {
      for (size_t i = 0; i < close; ++i) {
        if (healthy[i].replica == r) close_ones.push_back(r);
      }
    }
    for (size_t k = 0; k < close_ones.size(); ++k) order.push_back(close_ones[(turn + k) % close_ones.size()]);
    for (size_t i = close; i < healthy.size(); ++i) order.push_back(healthy[i].replica);
  }
  order.insert(order.end(), failed.begin(), failed.end());
  return order;
}

ShardPool::ShardPool(const Topology& topology, int max_message_mb,
                     std::shared_ptr<grpc::ChannelCredentials> credentials, ReplicaObserver* observer,
                     const ShardPool* previous)
    : topology_(topology), next_start_(new std::atomic<uint32_t>[topology.num_shards()]) {
  for (int s = 0; s < topology.num_shards(); ++s) {
    next_start_[s].store(0);
    std::map<std::string, std::shared_ptr<Replica>> kept;
    if (previous != nullptr && s < previous->num_shards()) {
      for (const std::shared_ptr<Replica>& r : previous->replicas(s)) kept[r->address()] = r;
    }
    std::vector<std::shared_ptr<Replica>> replicas;
    for (const std::string& address : topology.shards[s]) {
      auto it = kept.find(address);
      replicas.push_back(it != kept.end() ? it->second : std::make_shared<Replica>(address, s, max_message_mb, credentials, observer));
    }
    shards_.push_back(std::move(replicas));
  }
}

std::vector<std::shared_ptr<Replica>> ShardPool::AttemptOrder(int shard) const {
  const uint32_t turn = next_start_[shard].fetch_add(1, std::memory_order_relaxed);
  return ChooseOrder(shards_[shard], Clock::now(), turn);
}

void StartSearch(v1::ShardService::Stub* stub, grpc::ClientContext* context, const v1::ShardSearchRequest* request,
                 v1::ShardSearchResponse* response, std::function<void(grpc::Status)> done) {
  stub->async()->Search(context, request, response, std::move(done));
}

void StartGetMotion(v1::ShardService::Stub* stub, grpc::ClientContext* context,
                    const v1::ShardGetMotionRequest* request, v1::Motion* response,
                    std::function<void(grpc::Status)> done) {
  stub->async()->GetMotion(context, request, response, std::move(done));
}

void StartListMotions(v1::ShardService::Stub* stub, grpc::ClientContext* context,
                      const v1::ShardListMotionsRequest* request, v1::ShardListMotionsResponse* response,
                      std::function<void(grpc::Status)> done) {
  stub->async()->ListMotions(context, request, response, std::move(done));
}

void StartGetInfo(v1::ShardService::Stub* stub, grpc::ClientContext* context, const v1::ShardInfoRequest* request,
                  v1::ShardInfo* response, std::function<void(grpc::Status)> done) {
  stub->async()->GetInfo(context, request, response, std::move(done));
}

namespace internal {

bool EndsTheCall(absl::StatusCode code) {
  return code == absl::StatusCode::kInvalidArgument || code == absl::StatusCode::kNotFound;
}

Clock::duration HedgeDelay(const Replica& replica, const HedgePolicy& policy) {
  const std::optional<Clock::duration> p95 = replica.latency().P95();
  const Clock::duration wait = p95 ? *p95 : Clock::duration(policy.unknown);
  return std::max<Clock::duration>(wait, policy.floor);
}

}  // namespace internal
}  // namespace motionsearch::coordinator
