// The coordinator's calls to shard servers: one channel per replica address,
// and calls that fail over and hedge between replicas of the same shard,
// many shards in parallel on gRPC's callback API, without a thread waiting.
//
// A call (one shard) has a budget: it ends by min(the call's deadline, its
// start + shard_budget), answered or not, so a hung shard is left out of
// the merge (the answer is partial and names it) instead of stalling the
// answer, also when the shard has a single replica. Within it the replicas
// of its order are tried, each at most once: an attempt that fails
// (UNAVAILABLE, its own DEADLINE_EXCEEDED, FAILED_PRECONDITION from a
// replica of another library, an answer `accept` rejects, ...) moves on to
// the next replica. INVALID_ARGUMENT and NOT_FOUND end the call at once:
// every replica would say the same. While another replica remains, an
// attempt gets at most `attempt_timeout`.
//
// Hedging ("The Tail at Scale"): with more than one replica, once the first
// attempt has not answered after its replica's observed p95 (at least
// hedge floor), a second request goes to the next replica; the first good
// answer is taken and the other cancelled. At most one hedge per call.
//
// Replica choice: the healthy replicas by observed latency (EWMA), those
// close to the fastest taking turns so that load spreads; replicas that
// failed in the last few seconds go last.
//
// Thread-safety: ShardPool is immutable (its replicas' statistics are
// thread-safe) and safe to share; calls run concurrently.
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
#include "absl/synchronization/notification.h"
#include "absl/time/time.h"
#include "coordinator/replica_stats.h"
#include "coordinator/timer_thread.h"
#include "coordinator/topology.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "proto/wire.h"

namespace motionsearch::coordinator {

// One replica address of one shard, with its own channel and statistics.
class Replica {
 public:
  // `credentials` (rpc/tls.h) null: plaintext (loopback tests). `observer`
  // (may be null) must outlive the replica.
  Replica(std::string address, int shard, int max_message_mb,
          std::shared_ptr<grpc::ChannelCredentials> credentials = nullptr, ReplicaObserver* observer = nullptr);
  const std::string& address() const { return address_; }
  int shard() const { return shard_; }
  v1::ShardService::Stub* stub() const { return stub_.get(); }
  const LatencyTracker& latency() const { return latency_; }
  LatencyTracker& latency() { return latency_; }

  // After a failed attempt the replica goes to the back of its shard's order
  // for a while, so that a hung replica costs one attempt timeout, not one
  // per call.
  void MarkFailed();
  bool RecentlyFailed(Clock::time_point now) const;
  bool failing() const { return failing_.load(std::memory_order_relaxed); }
  ReplicaObserver* observer() const { return observer_; }

  // How an attempt ended, for the statistics and the state: an answer
  // (OK, or an error that is the request's fault) or a failure.
  // `lost_hedge`: cancelled because its sibling answered first (its time
  // so far is then a lower bound of its latency).
  void RecordAttempt(Clock::duration elapsed, const absl::Status& status, bool lost_hedge);

 private:
  void SetFailing(bool failing, const absl::Status& reason);

  const std::string address_;
  const int shard_;
  ReplicaObserver* const observer_;
  std::unique_ptr<v1::ShardService::Stub> stub_;
  std::atomic<int64_t> avoid_until_ns_{0};
  std::atomic<bool> failing_{false};
  LatencyTracker latency_;
};

// The order to try `replicas` in (see the header comment): `turn` rotates
// the replicas close to the fastest.
std::vector<std::shared_ptr<Replica>> ChooseOrder(const std::vector<std::shared_ptr<Replica>>& replicas,
                                                  Clock::time_point now, uint32_t turn);

class ShardPool {
 public:
  // Creates every channel now; gRPC connects lazily and reconnects after
  // failures, so shards may start before or after the coordinator. Replicas
  // of `previous` (may be null) listed again for the same shard are kept,
  // with their channel and statistics. `credentials` (rpc/tls.h) for every
  // new channel; null: plaintext.
  ShardPool(const Topology& topology, int max_message_mb,
            std::shared_ptr<grpc::ChannelCredentials> credentials = nullptr, ReplicaObserver* observer = nullptr,
            const ShardPool* previous = nullptr);
  int num_shards() const { return static_cast<int>(shards_.size()); }
  const std::vector<std::shared_ptr<Replica>>& replicas(int shard) const { return shards_[shard]; }
  // The replicas of `shard` in the order to try them (ChooseOrder).
  std::vector<std::shared_ptr<Replica>> AttemptOrder(int shard) const;
  const Topology& topology() const { return topology_; }

 private:
  Topology topology_;
  std::vector<std::vector<std::shared_ptr<Replica>>> shards_;
  std::unique_ptr<std::atomic<uint32_t>[]> next_start_;
};

struct HedgePolicy {
  bool enabled = true;
  std::chrono::milliseconds floor{20};    // never hedge sooner
  std::chrono::milliseconds unknown{50};  // the delay while a replica has too few samples for a p95
};

struct CallPolicy {
  Clock::time_point deadline;  // of the whole call, every attempt included
  std::chrono::milliseconds attempt_timeout{2000};
  // The most one shard may take; never past `deadline`.
  Clock::duration shard_budget = Clock::duration::max();
  HedgePolicy hedge;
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

// How long to wait for `replica` before hedging.
Clock::duration HedgeDelay(const Replica& replica, const HedgePolicy& policy);

// One shard's call with failover and hedging; owned by shared pointers held
// by the fan-out and by each attempt's completion callback, so it lives as
// long as either.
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
        done_(std::move(done)),
        start_(Clock::now()) {
    const Clock::time_point now = start_;
    shard_deadline_ = policy_.deadline;
    if (policy_.shard_budget < policy_.deadline - now) shard_deadline_ = now + policy_.shard_budget;
  }

  void Start() {
    Attempt* attempt = nullptr;
    {
      absl::MutexLock lock(&mu_);
      attempt = LaunchLocked(Clock::now());
    }
    if (attempt == nullptr) {
      CallResult<Response> result{absl::DeadlineExceededError("no replica could be tried before the deadline"), {}, "", {}};
      {
        absl::MutexLock lock(&mu_);
        if (finished_) return;
        finished_ = true;
      }
      Report(result.status);
      done_(std::move(result));
      return;
    }
    Send(attempt);
    ArmHedge(*attempt->replica);
  }

  // Cancels the attempts in flight and starts no other; the call then
  // finishes CANCELLED.
  void Cancel() {
    std::vector<grpc::ClientContext*> in_flight;
    {
      absl::MutexLock lock(&mu_);
      cancelled_ = true;
      for (auto& a : attempts_) {
        if (!a->done) in_flight.push_back(&a->context);
      }
    }
    // Outside the lock: gRPC may run the attempt's callback on this thread.
    // Contexts live as long as this call; cancelling a finished call is allowed.
    for (grpc::ClientContext* c : in_flight) c->TryCancel();
  }

 private:
  struct Attempt {
    explicit Attempt(std::shared_ptr<Replica> r) : replica(std::move(r)) {}
    std::shared_ptr<Replica> replica;
    grpc::ClientContext context;
    Response response;
    Clock::time_point start;
    Clock::time_point deadline;
    bool done = false;        // guarded by the call's mu_
    bool lost_hedge = false;  // cancelled because another attempt answered
  };

  // The next replica's attempt, or null when none remains or time is up.
  Attempt* LaunchLocked(Clock::time_point now) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (cancelled_ || next_ >= order_.size() || now >= shard_deadline_) return nullptr;
    std::shared_ptr<Replica> replica = order_[next_++];
    const bool another_remains = next_ < order_.size();
    const Clock::time_point attempt_deadline =
        another_remains ? std::min(shard_deadline_, now + policy_.attempt_timeout) : shard_deadline_;
    // Kept until the call is destroyed: a context must outlive its call.
    attempts_.push_back(std::make_unique<Attempt>(std::move(replica)));
    Attempt* attempt = attempts_.back().get();
    attempt->context.set_deadline(attempt_deadline);
    attempt->start = now;
    attempt->deadline = attempt_deadline;
    ++in_flight_;
    return attempt;
  }

  // Outside the lock: the callback may run on this thread.
  void Send(Attempt* attempt) {
    method_(attempt->replica->stub(), &attempt->context, request_.get(), &attempt->response,
            [self = this->shared_from_this(), attempt](grpc::Status status) { self->OnAttemptDone(attempt, status); });
  }

  void ArmHedge(const Replica& first) {
    if (!policy_.hedge.enabled || order_.size() < 2) return;
    const Clock::time_point at = Clock::now() + HedgeDelay(first, policy_.hedge);
    if (at >= shard_deadline_) return;
    // A weak pointer: a finished call need not wait for its timer.
    std::weak_ptr<FailoverCall> weak = this->shared_from_this();
    TimerThread::Shared().At(at, [weak] {
      if (std::shared_ptr<FailoverCall> self = weak.lock()) self->Hedge();
    });
  }

  void Hedge() {
    Attempt* attempt = nullptr;
    {
      absl::MutexLock lock(&mu_);
      if (finished_ || hedged_ || in_flight_ != 1) return;
      hedged_ = true;
      attempt = LaunchLocked(Clock::now());
    }
    if (attempt == nullptr) return;
    if (ReplicaObserver* o = attempt->replica->observer()) o->OnHedge(attempt->replica->shard(), attempt->replica->address());
    Send(attempt);
  }

  // Tells the observer how this shard's part of the call ended.
  void Report(const absl::Status& status) {
    if (order_.empty() || order_[0]->observer() == nullptr) return;
    bool over_budget = false;
    {
      absl::MutexLock lock(&mu_);
      over_budget = over_budget_;
    }
    order_[0]->observer()->OnShardDone(order_[0]->shard(), status, Clock::now() - start_, over_budget);
  }

  void OnAttemptDone(Attempt* attempt, const grpc::Status& status) {
    const Clock::duration elapsed = Clock::now() - attempt->start;
    absl::Status st = wire::FromGrpcStatus(status);
    if (st.ok() && accept_) st = accept_(*attempt->replica, attempt->response);
    std::vector<grpc::ClientContext*> to_cancel;
    std::optional<CallResult<Response>> result;
    Attempt* next = nullptr;
    bool record = true;
    {
      absl::MutexLock lock(&mu_);
      attempt->done = true;
      --in_flight_;
      if (finished_) {
        record = attempt->lost_hedge;  // a caller who went away says nothing of the replica
      } else if (cancelled_) {
        record = false;
        if (in_flight_ == 0) result = CallResult<Response>{absl::CancelledError("the call was cancelled"), {}, "", last_attempt_};
      } else if (st.ok()) {
        result = CallResult<Response>{absl::OkStatus(), std::move(attempt->response), attempt->replica->address(),
                                      absl::OkStatus()};
      } else {
        failures_.push_back(
            absl::StrCat(attempt->replica->address(), ": ", absl::StatusCodeToString(st.code()), ": ", st.message()));
        last_attempt_ = st;
        if (EndsTheCall(st.code())) {
          result = CallResult<Response>{st, {}, attempt->replica->address(), st};
        } else if (in_flight_ == 0) {
          // gRPC's timer may fire a little before our clock reaches the
          // deadline; an attempt that had the rest of the budget spent it.
          const bool spent_budget =
              st.code() == absl::StatusCode::kDeadlineExceeded && attempt->deadline >= shard_deadline_;
          const Clock::time_point now = spent_budget ? std::max(Clock::now(), shard_deadline_) : Clock::now();
          next = LaunchLocked(now);
          if (next == nullptr) result = CallResult<Response>{FailureLocked(now), {}, "", last_attempt_};
        }
        // else: the hedge (or the first attempt) is still out; wait for it.
      }
      if (result) {
        finished_ = true;
        for (auto& a : attempts_) {
          if (!a->done) {
            a->lost_hedge = true;
            to_cancel.push_back(&a->context);
          }
        }
      }
    }
    if (record) attempt->replica->RecordAttempt(elapsed, st, attempt->lost_hedge);
    if (next != nullptr) Send(next);
    if (result) {
      for (grpc::ClientContext* c : to_cancel) c->TryCancel();
      Report(result->status);
      done_(*std::move(result));
    }
  }

  absl::Status FailureLocked(Clock::time_point now) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    std::string tried = failures_.empty() ? "no replica could be tried before the deadline"
                                          : absl::StrJoin(failures_, "; ");
    const bool out_of_time = now >= shard_deadline_;
    if (out_of_time && shard_deadline_ < policy_.deadline) {
      over_budget_ = true;
      tried = absl::StrCat("no answer within the shard budget (", 
                           std::chrono::duration_cast<std::chrono::milliseconds>(policy_.shard_budget).count(),
                           " ms): ", tried);
    }
    const absl::StatusCode code = out_of_time || last_attempt_.ok() ? absl::StatusCode::kDeadlineExceeded
                                                                    : last_attempt_.code();
    return absl::Status(code, tried);
  }

  const std::vector<std::shared_ptr<Replica>> order_;
  const std::shared_ptr<const Request> request_;
  const AsyncMethod<Request, Response> method_;
  const CallPolicy policy_;
  const AcceptFn<Response> accept_;
  const DoneFn done_;
  const Clock::time_point start_;
  Clock::time_point shard_deadline_;

  absl::Mutex mu_;
  std::vector<std::unique_ptr<Attempt>> attempts_ ABSL_GUARDED_BY(mu_);
  size_t next_ ABSL_GUARDED_BY(mu_) = 0;
  int in_flight_ ABSL_GUARDED_BY(mu_) = 0;
  bool hedged_ ABSL_GUARDED_BY(mu_) = false;
  bool cancelled_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  bool over_budget_ ABSL_GUARDED_BY(mu_) = false;  // ended by the shard budget, not the call's deadline
  std::vector<std::string> failures_ ABSL_GUARDED_BY(mu_);
  absl::Status last_attempt_ ABSL_GUARDED_BY(mu_);
};

// The results of several calls, in order; `done` runs once, when the last is in.
template <typename Response>
class ResultSet {
 public:
  using DoneFn = std::function<void(std::vector<CallResult<Response>>)>;
  ResultSet(size_t n, DoneFn done) : results_(n), remaining_(n), done_(std::move(done)) {}

  void Set(size_t i, CallResult<Response> result) {
    std::vector<CallResult<Response>> all;
    {
      absl::MutexLock lock(&mu_);
      if (results_[i]) return;
      results_[i] = std::move(result);
      if (--remaining_ > 0) return;
      for (std::optional<CallResult<Response>>& r : results_) all.push_back(std::move(*r));
    }
    done_(std::move(all));
  }

 private:
  absl::Mutex mu_;
  std::vector<std::optional<CallResult<Response>>> results_ ABSL_GUARDED_BY(mu_);
  size_t remaining_ ABSL_GUARDED_BY(mu_);
  const DoneFn done_;
};

}  // namespace internal

// Calls in flight for one entry each of `orders`; Cancel cancels them all.
class FanOut {
 public:
  virtual ~FanOut() = default;
  virtual void Cancel() = 0;
};

// Several fan-outs as one; one added after Cancel is cancelled at once.
class FanOutGroup : public FanOut {
 public:
  void Add(std::shared_ptr<FanOut> fan_out) {
    bool cancelled = false;
    {
      absl::MutexLock lock(&mu_);
      members_.push_back(fan_out);
      cancelled = cancelled_;
    }
    if (cancelled) fan_out->Cancel();
  }
  void Cancel() override {
    std::vector<std::shared_ptr<FanOut>> members;
    {
      absl::MutexLock lock(&mu_);
      cancelled_ = true;
      members = members_;
    }
    for (auto& m : members) m->Cancel();
  }

 private:
  absl::Mutex mu_;
  bool cancelled_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::shared_ptr<FanOut>> members_ ABSL_GUARDED_BY(mu_);
};

namespace internal {
template <typename Request, typename Response>
class FanOutOf : public FanOut {
 public:
  std::vector<std::shared_ptr<FailoverCall<Request, Response>>> calls;
  void Cancel() override {
    for (auto& call : calls) call->Cancel();
  }
};
}  // namespace internal

// Starts one call per entry of `orders` (each a list of replicas to try),
// all at once, without waiting: `done` runs once with their results in the
// same order, when every call has finished (answered, failed, or out of its
// budget), on the thread of the last to finish (gRPC's, or this one).
// With no orders, `done` runs at once.
template <typename Request, typename Response>
std::shared_ptr<FanOut> StartCallsWithFailover(const std::vector<std::vector<std::shared_ptr<Replica>>>& orders,
                                               std::shared_ptr<const Request> request,
                                               AsyncMethod<Request, Response> method, const CallPolicy& policy,
                                               AcceptFn<Response> accept,
                                               std::function<void(std::vector<CallResult<Response>>)> done) {
  auto fan_out = std::make_shared<internal::FanOutOf<Request, Response>>();
  if (orders.empty()) {
    done({});
    return fan_out;
  }
  auto results = std::make_shared<internal::ResultSet<Response>>(orders.size(), std::move(done));
  for (size_t i = 0; i < orders.size(); ++i) {
    fan_out->calls.push_back(std::make_shared<internal::FailoverCall<Request, Response>>(
        orders[i], request, method, policy, accept,
        [results, i](CallResult<Response> r) { results->Set(i, std::move(r)); }));
  }
  for (auto& call : fan_out->calls) call->Start();
  return fan_out;
}

// StartCallsWithFailover, waiting for the results (for the readiness check
// and tools, which have a thread to spare). Waits at most until the
// policy's deadline and a second; when `caller` (may be null) is
// cancelled, cancels the calls.
template <typename Request, typename Response>
std::vector<CallResult<Response>> CallWithFailover(const std::vector<std::vector<std::shared_ptr<Replica>>>& orders,
                                                   std::shared_ptr<const Request> request,
                                                   AsyncMethod<Request, Response> method, const CallPolicy& policy,
                                                   AcceptFn<Response> accept, const grpc::ServerContextBase* caller) {
  struct Wait {
    absl::Notification done;
    std::vector<CallResult<Response>> results;
  };
  auto wait = std::make_shared<Wait>();
  std::shared_ptr<FanOut> calls = StartCallsWithFailover<Request, Response>(
      orders, std::move(request), method, policy, std::move(accept), [wait](std::vector<CallResult<Response>> r) {
        wait->results = std::move(r);
        wait->done.Notify();
      });
  const absl::Time hard_limit = absl::FromChrono(policy.deadline) + absl::Seconds(1);
  bool cancelled = false;
  // In short slices, to notice a caller who gave up.
  while (!wait->done.WaitForNotificationWithDeadline(std::min(absl::Now() + absl::Milliseconds(50), hard_limit))) {
    if (absl::Now() >= hard_limit) break;
    if (!cancelled && caller != nullptr && caller->IsCancelled()) {
      cancelled = true;
      calls->Cancel();
    }
  }
  if (!wait->done.HasBeenNotified()) {
    calls->Cancel();
    std::vector<CallResult<Response>> late(orders.size());
    for (auto& r : late) r.status = absl::DeadlineExceededError("no answer by the deadline");
    return late;
  }
  return std::move(wait->results);
}

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_SHARD_CALLS_H_
