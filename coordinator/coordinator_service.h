// motionsearch.v1.MotionSearch, the public service of the cluster: encodes
// each query once against the coordinator's own copy of the pattern
// library, fans it out to every shard in parallel (failing over between a
// shard's replicas), and merges the shards' top-N lists exactly as the
// embedded engine merges its shards, so a cluster and an EmbeddedIndex over
// the same index folder rank alike, score for score.
//
// Deadlines: a call's own deadline, or --default-deadline-ms when it has
// none, bounds everything it causes; shard calls end a little before it
// (a tenth of the time left, at most 100 ms) so that a partial answer still
// reaches the caller in time.
//
// Thread-safety: every method may run on many threads at once.
#ifndef MOTIONSEARCH_COORDINATOR_COORDINATOR_SERVICE_H_
#define MOTIONSEARCH_COORDINATOR_COORDINATOR_SERVICE_H_

#include <chrono>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/body/rig_map.h"
#include "common/library/pattern_library.h"
#include "common/search/query.h"
#include "common/util/stop.h"
#include "coordinator/request_cost.h"
#include "coordinator/shard_calls.h"
#include "coordinator/topology.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "rpc/admission.h"

namespace motionsearch::coordinator {

struct CoordinatorOptions {
  std::chrono::milliseconds default_deadline{10000};  // for calls that come without one
  std::chrono::milliseconds attempt_timeout{2000};    // per shard attempt while another replica remains
  int max_message_mb = 64;
  std::vector<RigMap> rig_maps;  // --rig-map, tried after a request's own rig_maps
  // For the match constants a request leaves unset: the index's defaults.
  MatchParams match_defaults;
  // Per-request cost limits (--max-request-mb, --max-query-frames) and the
  // bytes all requests in flight may reserve at once (--max-inflight-mb):
  // docs/limits.md.
  RequestLimits request_limits;
  int64_t max_inflight_bytes = int64_t{1024} << 20;
};

class CoordinatorService final : public v1::MotionSearch::Service {
 public:
  // `library` must outlive the service and be the one the shards serve.
  CoordinatorService(const PatternLibrary* library, const Topology& topology, CoordinatorOptions options);

  grpc::Status Search(grpc::ServerContext* context, const v1::SearchRequest* request,
                      v1::SearchResponse* response) override;
  grpc::Status ListMotions(grpc::ServerContext* context, const v1::ListMotionsRequest* request,
                           v1::ListMotionsResponse* response) override;
  grpc::Status GetMotion(grpc::ServerContext* context, const v1::GetMotionRequest* request,
                         v1::Motion* response) override;
  grpc::Status GetClusterStatus(grpc::ServerContext* context, const v1::ClusterStatusRequest* request,
                                v1::ClusterStatus* response) override;

  // Whether some shard has a replica that answers now (each asked with a
  // deadline of at most a second): the coordinator's readiness, since it can
  // answer, if only partially, as long as one shard serves.
  bool AnyShardServing();

  // Bytes reserved by the Search calls in flight now (for a metrics gauge).
  int64_t in_flight_bytes() const { return admission_.in_flight_bytes(); }

 private:
  struct Deadlines {
    Clock::time_point caller;  // the call's own, or now + default_deadline
    Clock::time_point shards;  // for calls to shards: a little earlier
  };
  // What one call may use, and what it needs to reach the shards.
  struct CallScope {
    Deadlines deadlines;
    const grpc::ServerContext* context;
    // Fires at deadlines.caller or when the caller goes away: polled by the
    // parsing and encoding of query files.
    StopToken stop;
  };
  CallScope ScopeOf(const grpc::ServerContext* context) const;

  absl::Status DoSearch(const CallScope& scope, const v1::SearchRequest& request, v1::SearchResponse* response);
  absl::Status DoListMotions(const CallScope& scope, const v1::ListMotionsRequest& request,
                             v1::ListMotionsResponse* response);
  void DoClusterStatus(const CallScope& scope, v1::ClusterStatus* response);

  // The query's lists: a source, or the hybrid of the parts. Adds the
  // query's own frames in its own take to `options`' excluded regions unless
  // the request includes them.
  absl::StatusOr<EncodedQuery> EncodeQuery(const CallScope& scope, const v1::SearchRequest& request,
                                           const std::vector<RigMap>& rig_maps, SearchOptions* options);
  absl::StatusOr<EncodedQuery> EncodeSource(const CallScope& scope, const v1::MotionSource& source,
                                            const std::string& field, const std::vector<RigMap>& rig_maps);
  absl::StatusOr<EncodedQuery> EncodeFile(const v1::MotionFile& file, const std::optional<FrameRange>& frames,
                                          const std::vector<RigMap>& rig_maps, const StopToken& stop);
  // A stored take, from the shard that owns it (its replicas in turn).
  absl::StatusOr<v1::Motion> FetchMotion(const CallScope& scope, const std::string& id);

  // The request's rig maps, then the coordinator's.
  absl::StatusOr<std::vector<RigMap>> RigMapsFor(const v1::SearchRequest& request) const;
  // Every shard's replicas in attempt order.
  std::vector<std::vector<std::shared_ptr<Replica>>> AllShardOrders();
  CallPolicy PolicyUntil(Clock::time_point deadline) const;

  const PatternLibrary* library_;
  const CoordinatorOptions options_;
  ShardPool pool_;
  rpc::AdmissionBudget admission_;
};

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_COORDINATOR_SERVICE_H_
