// motionsearch.v1.ShardService over one shard of an index: scores queries
// the coordinator has already encoded, and serves its own takes' pattern
// lists. Every request must name the library this shard was loaded with
// (else FAILED_PRECONDITION naming both ids); everything a request carries is
// checked before use (INVALID_ARGUMENT), so no request can index out of
// bounds or exhaust memory.
//
// A shard server over a living index (docs/repository.md) serves from a
// LiveIndex that a refresh thread moves to each new generation: every call
// takes one snapshot and answers wholly from it, naming its generation, so
// no answer mixes two generations.
//
// The methods are raw callback methods: a request that does not decode
// answers INVALID_ARGUMENT with a message (rpc/raw_calls.h), and the Do*
// bodies run on a pool of one worker per core (a full queue answers
// RESOURCE_EXHAUSTED), GetInfo at once.
//
// Thread-safety: gRPC may call every method from many threads at once; a
// snapshot is immutable, and the LiveIndex swaps snapshots under its lock.
#ifndef MOTIONSEARCH_SHARD_SHARD_SERVICE_H_
#define MOTIONSEARCH_SHARD_SHARD_SERVICE_H_

#include <atomic>
#include <chrono>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "common/library/pattern_library.h"
#include "common/search/live_index.h"
#include "common/util/background_thread.h"
#include "common/search/searcher.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "rpc/admission.h"
#include "rpc/raw_calls.h"

namespace motionsearch::shard {

// One shard of an index folder with its library, loaded and checked.
struct LoadedShard {
  std::unique_ptr<EmbeddedIndex> index;  // holds exactly one shard
  const ShardSearcher& searcher() const { return *index->shards().front(); }
  const PatternLibrary& library() const { return index->library(); }
};

// Loads the library and only shard `shard`'s file of the index in `dir`
// (EmbeddedIndex::Load with only_shard, so with all its checks).
absl::StatusOr<LoadedShard> LoadShardFromIndex(const std::string& dir, int shard);

// The shard a StatefulSet pod serves: the trailing number of `hostname`
// ("motionsearch-shard-5" is pod 5) modulo `num_shards`, so pods k, k+N, ...
// are replicas of shard k. InvalidArgument when the name ends in no number.
absl::StatusOr<int> ShardFromHostname(const std::string& hostname, int num_shards);

using ShardServiceRawBase = v1::ShardService::WithRawCallbackMethod_Search<
    v1::ShardService::WithRawCallbackMethod_GetMotion<v1::ShardService::WithRawCallbackMethod_ListMotions<
        v1::ShardService::WithRawCallbackMethod_GetInfo<v1::ShardService::Service>>>>;

// What one Search is estimated to need on a shard: the query's
// dissimilarity tables (list length x the node's patterns, per node), its
// refinement features, and the motions' bounds and hits
// (docs/limits.md). Cheap: sizes only.
int64_t EstimateShardSearchBytes(const v1::ShardSearchRequest& request, const PatternLibrary& library,
                                 int num_motions);

struct ShardServiceOptions {
  // The memory all Search calls in flight may reserve at once (--max-inflight-mb).
  int64_t max_inflight_bytes = int64_t{512} << 20;
};

// Calls `live`->Refresh() every `interval` on its own thread until
// destroyed. A refresh that fails is logged once per generation it fails
// on (the old snapshot keeps serving); a new snapshot is logged with its
// generation and motion count.
class RefreshThread {
 public:
  RefreshThread(LiveIndex* live, std::chrono::milliseconds interval);

 private:
  void RefreshOnce();

  LiveIndex* const live_;
  // The generation whose failure was logged last, and its error (only the
  // thread touches them): a damaged commit is named once, not every interval.
  int64_t failed_after_ = -1;
  std::string failed_message_;
  BackgroundThread thread_;  // last: destroyed first
};

class ShardService final : public ShardServiceRawBase {
 public:
  // A fixed shard (one generation, never refreshed).
  explicit ShardService(LoadedShard shard, ShardServiceOptions options = {});
  // The one shard `live` was opened with (LiveIndex::Open's only_shard),
  // in whatever generation it holds at each call. `live` must outlive the service.
  explicit ShardService(LiveIndex* live, ShardServiceOptions options = {});

  grpc::ServerUnaryReactor* Search(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                   grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* GetMotion(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                      grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* ListMotions(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                        grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* GetInfo(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                    grpc::ByteBuffer* response) override;

  // The methods' bodies, on parsed messages.
  grpc::Status DoSearch(grpc::ServerContextBase* context, const v1::ShardSearchRequest* request,
                        v1::ShardSearchResponse* response);
  grpc::Status DoGetMotion(grpc::ServerContextBase* context, const v1::ShardGetMotionRequest* request,
                           v1::Motion* response);
  grpc::Status DoListMotions(grpc::ServerContextBase* context, const v1::ShardListMotionsRequest* request,
                             v1::ShardListMotionsResponse* response);
  grpc::Status DoGetInfo(grpc::ServerContextBase* context, const v1::ShardInfoRequest* request,
                         v1::ShardInfo* response);

  // The snapshot a call answers from now.
  std::shared_ptr<const EmbeddedIndex> Snapshot() const;
  // Bytes reserved by the Search calls in flight now (for a metrics gauge).
  int64_t in_flight_bytes() const { return admission_.in_flight_bytes(); }

 private:
  // The snapshot for a request naming library `requested`: the current one
  // when it uses that library, else (a reindex switching over) the one
  // before the switch if that does; FailedPrecondition otherwise, naming
  // both ids.
  absl::StatusOr<std::shared_ptr<const EmbeddedIndex>> SnapshotFor(const std::string& requested) const;

  // Parses the request, runs `body` (on a worker unless `inline_body`),
  // answers.
  template <typename Request, typename Response>
  grpc::ServerUnaryReactor* Serve(grpc::CallbackServerContext* context, const grpc::ByteBuffer* raw_request,
                                  grpc::ByteBuffer* raw_response,
                                  grpc::Status (ShardService::*body)(grpc::ServerContextBase*, const Request*,
                                                                         Response*),
                                  bool inline_body = false);

  // Exactly one of the two is set.
  std::shared_ptr<const EmbeddedIndex> fixed_;
  LiveIndex* live_ = nullptr;  // refreshed on demand for a call naming a newer library
  const int shard_number_;
  rpc::AdmissionBudget admission_;
  // Last: destroyed first, finishing what is queued.
  rpc::WorkerPool workers_;
};

}  // namespace motionsearch::shard

#endif  // MOTIONSEARCH_SHARD_SHARD_SERVICE_H_
