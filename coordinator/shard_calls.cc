#include "coordinator/shard_calls.h"

#include "rpc/serve.h"

namespace motionsearch::coordinator {
namespace {

// How long a replica that failed is tried after its healthy siblings.
constexpr std::chrono::seconds kAvoidAfterFailure{3};

int64_t Nanos(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

}  // namespace

Replica::Replica(std::string address, int shard, int max_message_mb,
                 std::shared_ptr<grpc::ChannelCredentials> credentials)
    : address_(std::move(address)), shard_(shard) {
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

ShardPool::ShardPool(const Topology& topology, int max_message_mb,
                     std::shared_ptr<grpc::ChannelCredentials> credentials)
    : next_start_(new std::atomic<uint32_t>[topology.num_shards()]) {
  for (int s = 0; s < topology.num_shards(); ++s) {
    next_start_[s].store(0);
    std::vector<std::shared_ptr<Replica>> replicas;
    for (const std::string& address : topology.shards[s]) {
      replicas.push_back(std::make_shared<Replica>(address, s, max_message_mb, credentials));
    }
    shards_.push_back(std::move(replicas));
  }
}

std::vector<std::shared_ptr<Replica>> ShardPool::AttemptOrder(int shard) {
  const std::vector<std::shared_ptr<Replica>>& all = shards_[shard];
  const size_t start = next_start_[shard].fetch_add(1, std::memory_order_relaxed) % all.size();
  const Clock::time_point now = Clock::now();
  std::vector<std::shared_ptr<Replica>> order, failed;
  for (size_t k = 0; k < all.size(); ++k) {
    const std::shared_ptr<Replica>& r = all[(start + k) % all.size()];
    (r->RecentlyFailed(now) ? failed : order).push_back(r);
  }
  order.insert(order.end(), failed.begin(), failed.end());
  return order;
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

}  // namespace internal
}  // namespace motionsearch::coordinator
