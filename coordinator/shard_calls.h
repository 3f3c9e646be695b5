// The coordinator's calls to shard servers: one channel per replica address,
// and calls that fail over from replica to replica of the same shard, many
// shards in parallel on gRPC's callback API.
//
// A call tries the replicas of its order one after another, each at most
// once, until one answers: an attempt that fails (UNAVAILABLE, its own
// DEADLINE_EXCEEDED, FAILED_PRECONDITION from a replica of another library,
// an answer `accept` rejects, ...) moves on to the next replica while the
// call's deadline allows. INVALID_ARGUMENT and NOT_FOUND end the call at
// once: every replica would say the same. While another replica remains,
// an attempt gets at most `attempt_timeout`, so a hung replica cannot eat
// the whole deadline; the last attempt gets what is left. A replica that
// failed is tried after its siblings for a few seconds.
//
// Every attempt has a deadline, and CallWithFailover waits at most until
// the policy's deadline plus a second, so nothing blocks forever.
// Thread-safety: ShardPool is safe to share; calls run concurrently.
#ifndef MOTIONSEARCH_COORDINATOR_SHARD_CALLS_H_
#define MOTIONSEARCH_COORDINATOR_SHARD_CALLS_H_

#include <algorithm>
#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <grpcpp/client_context.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/server_context.h>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "coordinator/topology.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "proto/wire.h"

namespace motionsearch::coordinator {

using Clock = std::chrono::system_clock;

// One replica address of one shard, with its own channel.
class Replica {
 public:
  // `credentials` null: plaintext (loopback tests).
  Replica(std::string address, int shard, int max_message_mb,
          std::shared_ptr<grpc::ChannelCredentials> credentials = nullptr);
  const std::string& address() const { return address_; }
  int shard() const { return shard_; }
  v1::ShardService::Stub* stub() const { return stub_.get(); }

  // After a failed attempt the replica goes to the back of its shard's order
  // for a while, so that a hung replica costs one attempt timeout, not one
  // per call.
  void MarkFailed();
  bool RecentlyFailed(Clock::time_point now) const;

 private:
  const std::string address_;
  const int shard_;
  std::unique_ptr<v1::ShardService::Stub> stub_;
  std::atomic<int64_t> avoid_until_ns_{0};
};

class ShardPool {
 public:
  // Creates every channel now; gRPC connects lazily and reconnects after
  // failures, so shards may start before or after the coordinator.
  // `credentials` (rpc/tls.h) for every channel; null: plaintext.
  ShardPool(const Topology& topology, int max_message_mb,
            std::shared_ptr<grpc::ChannelCredentials> credentials = nullptr);
  int num_shards() const { return static_cast<int>(shards_.size()); }
  const std::vector<std::shared_ptr<Replica>>& replicas(int shard) const { return shards_[shard]; }
  // The replicas of `shard` in the order to try them: round robin over
  // those that did not fail recently, then the ones that did.
  std::vector<std::shared_ptr<Replica>> AttemptOrder(int shard);

 private:
  std::vector<std::vector<std::shared_ptr<Replica>>> shards_;
  std::unique_ptr<std::atomic<uint32_t>[]> next_start_;
};

struct CallPolicy {
  Clock::time_point deadline;  // of the whole call, every attempt included
  std::chrono::milliseconds attempt_timeout{2000};
};

template <typename Response>
struct CallResult {
  absl::Status status;  // OK: `response` came from `replica`; else every attempt's failure, by address
  Response response;
  std::string replica;
  absl::Status last_attempt;  // the last attempt's own status (OK when none was made)
};

// Starts one ShardService call with the callback API.
template <typename Request, typename Response>
using AsyncMethod = void (*)(v1::ShardService::Stub*, grpc::ClientContext*, const Request*, Response*,
                             std::function<void(grpc::Status)>);

// Checks an answer before it is taken (e.g. that the replica serves the
// shard it is listed for); an error counts as that attempt's failure.
template <typename Response>
using AcceptFn = std::function<absl::Status(const Replica&, const Response&)>;

// The four ShardService methods, as AsyncMethods.
void StartSearch(v1::ShardService::Stub* stub, grpc::ClientContext* context, const v1::ShardSearchRequest* request,
                 v1::ShardSearchResponse* response, std::function<void(grpc::Status)> done);
void StartGetMotion(v1::ShardService::Stub* stub, grpc::ClientContext* context,
                    const v1::ShardGetMotionRequest* request, v1::Motion* response,
                    std::function<void(grpc::Status)> done);
void StartListMotions(v1::ShardService::Stub* stub, grpc::ClientContext* context,
                      const v1::ShardListMotionsRequest* request, v1::ShardListMotionsResponse* response,
                      std::function<void(grpc::Status)> done);
void StartGetInfo(v1::ShardService::Stub* stub, grpc::ClientContext* context, const v1::ShardInfoRequest* request,
                  v1::ShardInfo* response, std::function<void(grpc::Status)> done);

namespace internal {

// Codes every replica would answer alike: no point asking another.
bool EndsTheCall(absl::StatusCode code);

// The results of several calls, filled in by gRPC's callback threads and
// read by the thread that waits for them.
template <typename Response>
class ResultSet {
 public:
  explicit ResultSet(size_t n) : results_(n), remaining_(n) {}

  void Set(size_t i, CallResult<Response> result) {
    absl::MutexLock lock(&mu_);
    if (results_[i]) return;
    results_[i] = std::move(result);
    --remaining_;
  }
  // True once every result is in; waits until `until` at most.
  bool WaitAll(absl::Time until) {
    absl::MutexLock lock(&mu_);
    return mu_.AwaitWithDeadline(absl::Condition(this, &ResultSet::AllIn), until);
  }
  // Every result; one that never came reads as DEADLINE_EXCEEDED.
  std::vector<CallResult<Response>> Take() {
    absl::MutexLock lock(&mu_);
    std::vector<CallResult<Response>> out;
    for (std::optional<CallResult<Response>>& r : results_) {
      out.push_back(r ? std::move(*r)
                      : CallResult<Response>{absl::DeadlineExceededError("no answer by the deadline"), {}, "", {}});
    }
    return out;
  }

 private:
  bool AllIn() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) { return remaining_ == 0; }
  absl::Mutex mu_;
  std::vector<std::optional<CallResult<Response>>> results_ ABSL_GUARDED_BY(mu_);
  size_t remaining_ ABSL_GUARDED_BY(mu_);
};

// One call with failover; owned by shared pointers held by the caller and
// by each attempt's completion callback, so it lives as long as either.
template <typename Request, typename Response>
class FailoverCall : public std::enable_shared_from_this<FailoverCall<Request, Response>> {
 public:
  using DoneFn = std::function<void(CallResult<Response>)>;

  FailoverCall(std::vector<std::shared_ptr<Replica>> order, std::shared_ptr<const Request> request,
               AsyncMethod<Request, Response> method, CallPolicy policy, AcceptFn<Response> accept, DoneFn done)
      : order_(std::move(order)),
        request_(std::move(request)),
        method_(method),
        policy_(policy),
        accept_(std::move(accept)),
        done_(std::move(done)) {}

  void Start() { StartNextAttempt(); }

  // Cancels the attempt in flight and starts no other; the call then
  // finishes CANCELLED.
  void Cancel() {
    grpc::ClientContext* in_flight = nullptr;
    {
      absl::MutexLock lock(&mu_);
      cancelled_ = true;
      if (!attempts_.empty()) in_flight = &attempts_.back()->context;
    }
    // Outside the lock: gRPC may run the attempt's callback on this thread.
    // The context lives as long as this call, and cancelling a finished
    // (or not yet started) call is allowed.
    if (in_flight != nullptr) in_flight->TryCancel();
  }

 private:
  struct Attempt {
    explicit Attempt(std::shared_ptr<Replica> r) : replica(std::move(r)) {}
    std::shared_ptr<Replica> replica;
    grpc::ClientContext context;
    Response response;
  };

  void StartNextAttempt() {
    Attempt* attempt = nullptr;
    std::optional<absl::Status> failure;
    {
      absl::MutexLock lock(&mu_);
      const Clock::time_point now = Clock::now();
      if (cancelled_) {
        failure = absl::CancelledError("the call was cancelled");
      } else if (next_ >= order_.size() || now >= policy_.deadline) {
        failure = FailureLocked(now);
      } else {
        std::shared_ptr<Replica> replica = order_[next_++];
        const bool another_remains = next_ < order_.size();
        const Clock::time_point attempt_deadline =
            another_remains ? std::min(policy_.deadline, now + policy_.attempt_timeout) : policy_.deadline;
        // Kept until the call is destroyed: a context must outlive its call.
        attempts_.push_back(std::make_unique<Attempt>(std::move(replica)));
        attempt = attempts_.back().get();
        attempt->context.set_deadline(attempt_deadline);
      }
    }
    if (failure) {
      Finish({*std::move(failure), {}, "", LastAttempt()});
      return;
    }
    // Outside the lock: the callback may run on this thread.
    method_(attempt->replica->stub(), &attempt->context, request_.get(), &attempt->response,
            [self = this->shared_from_this(), attempt](grpc::Status status) { self->OnAttemptDone(attempt, status); });
  }

  void OnAttemptDone(Attempt* attempt, const grpc::Status& status) {
    absl::Status st = wire::FromGrpcStatus(status);
    if (st.ok() && accept_) st = accept_(*attempt->replica, attempt->response);
    if (st.ok()) {
      Finish({absl::OkStatus(), std::move(attempt->response), attempt->replica->address(), absl::OkStatus()});
      return;
    }
    bool cancelled = false;
    {
      absl::MutexLock lock(&mu_);
      failures_.push_back(
          absl::StrCat(attempt->replica->address(), ": ", absl::StatusCodeToString(st.code()), ": ", st.message()));
      last_attempt_ = st;
      cancelled = cancelled_;
    }
    if (internal::EndsTheCall(st.code())) {
      Finish({st, {}, attempt->replica->address(), st});
      return;
    }
    if (!cancelled) attempt->replica->MarkFailed();
    StartNextAttempt();
  }

  absl::Status FailureLocked(Clock::time_point now) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    const std::string tried = failures_.empty() ? "no replica could be tried before the deadline"
                                                : absl::StrJoin(failures_, "; ");
    const absl::StatusCode code = now >= policy_.deadline || last_attempt_.ok() ? absl::StatusCode::kDeadlineExceeded
                                                                               : last_attempt_.code();
    return absl::Status(code, tried);
  }

  absl::Status LastAttempt() {
    absl::MutexLock lock(&mu_);
    return last_attempt_;
  }

  void Finish(CallResult<Response> result) {
    {
      absl::MutexLock lock(&mu_);
      if (finished_) return;
      finished_ = true;
    }
    done_(std::move(result));
  }

  const std::vector<std::shared_ptr<Replica>> order_;
  const std::shared_ptr<const Request> request_;
  const AsyncMethod<Request, Response> method_;
  const CallPolicy policy_;
  const AcceptFn<Response> accept_;
  const DoneFn done_;

  absl::Mutex mu_;
  std::vector<std::unique_ptr<Attempt>> attempts_ ABSL_GUARDED_BY(mu_);
  size_t next_ ABSL_GUARDED_BY(mu_) = 0;
  bool cancelled_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::string> failures_ ABSL_GUARDED_BY(mu_);
  absl::Status last_attempt_ ABSL_GUARDED_BY(mu_);
};

}  // namespace internal

// Runs one call per entry of `orders` (each a list of replicas to try in
// turn), all at once, and returns their results in the same order. Waits
// until every call has finished, or at most until the policy's deadline and
// a second; when `caller` (may be null) is cancelled, cancels the calls.
template <typename Request, typename Response>
std::vector<CallResult<Response>> CallWithFailover(const std::vector<std::vector<std::shared_ptr<Replica>>>& orders,
                                                   std::shared_ptr<const Request> request,
                                                   AsyncMethod<Request, Response> method, const CallPolicy& policy,
                                                   AcceptFn<Response> accept, const grpc::ServerContext* caller) {
  auto results = std::make_shared<internal::ResultSet<Response>>(orders.size());
  std::vector<std::shared_ptr<internal::FailoverCall<Request, Response>>> calls;
  for (size_t i = 0; i < orders.size(); ++i) {
    calls.push_back(std::make_shared<internal::FailoverCall<Request, Response>>(
        orders[i], request, method, policy, accept,
        [results, i](CallResult<Response> r) { results->Set(i, std::move(r)); }));
  }
  for (auto& call : calls) call->Start();

  const absl::Time hard_limit = absl::FromChrono(policy.deadline) + absl::Seconds(1);
  bool cancelled = false;
  // In short slices, to notice a caller who gave up.
  while (!results->WaitAll(std::min(absl::Now() + absl::Milliseconds(50), hard_limit))) {
    if (absl::Now() >= hard_limit) break;
    if (!cancelled && caller != nullptr && caller->IsCancelled()) {
      cancelled = true;
      for (auto& call : calls) call->Cancel();
    }
  }
  return results->Take();
}

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_SHARD_CALLS_H_
