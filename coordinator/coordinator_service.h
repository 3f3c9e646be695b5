// motionsearch.v1.MotionSearch, the public service of the cluster: encodes
// each query once against the coordinator's own copy of the pattern
// library, fans it out to every shard in parallel (failing over and hedging
// between a shard's replicas), and merges the shards' top-N lists exactly as
// the embedded engine merges its shards, so a cluster and an EmbeddedIndex
// over the same index folder rank alike, score for score.
//
// Serving model (docs/cluster.md): gRPC's callback API with raw methods, so
// no thread waits per call and a request that does not decode answers
// INVALID_ARGUMENT. CPU work (parsing and encoding query files, merging)
// runs on a small pool of the coordinator's own workers with a bounded
// queue (full: RESOURCE_EXHAUSTED); the fan-out to shards is asynchronous
// and its last answer hands the merge back to the pool. A caller who goes
// away cancels the shard calls.
//
// Deadlines: a call's own deadline (cut to max_deadline), or
// default_deadline when it has none, bounds everything it causes; shard
// calls end a little before it (a tenth of the time left, at most 100 ms)
// so that a partial answer still reaches the caller in time, and each shard
// has at most shard_budget.
//
// Ingestion (docs/repository.md): a coordinator given an IndexWriter (the
// writer, --writer) takes AddMotions and RemoveMotions: parsed on its
// workers, then committed one batch at a time on an ingestion thread of
// their own at a lower priority (so that searches neither queue behind a
// commit nor lose their CPU to encoding); after each commit it wakes a
// background merge. Any other coordinator refuses them with
// FAILED_PRECONDITION.
//
// Thread-safety: every method may run on many threads at once; the
// topology (UpdateTopology) and the library (SetLibrary) may be replaced
// while calls run.
#ifndef MOTIONSEARCH_COORDINATOR_COORDINATOR_SERVICE_H_
#define MOTIONSEARCH_COORDINATOR_COORDINATOR_SERVICE_H_

#include <atomic>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/body/rig_map.h"
#include "common/index/index_writer.h"
#include "common/library/pattern_library.h"
#include "common/search/filter.h"
#include "common/search/query.h"
#include "common/util/stop.h"
#include "coordinator/replica_stats.h"
#include "coordinator/request_cost.h"
#include "coordinator/server_paths.h"
#include "coordinator/shard_calls.h"
#include "coordinator/topology.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "rpc/admission.h"
#include "rpc/raw_calls.h"

namespace motionsearch::coordinator {

struct CoordinatorOptions {
  std::chrono::milliseconds default_deadline{10000};  // for calls that come without one
  std::chrono::milliseconds max_deadline{30000};      // a longer deadline asked for is cut to this
  std::chrono::milliseconds attempt_timeout{2000};    // per shard attempt while another replica remains
  std::chrono::milliseconds shard_budget{2000};       // the most one shard may take in a call
  HedgePolicy hedge;
  int workers = 0;        // CPU workers; 0: one per core
  int worker_queue = 64;  // calls that may wait for a worker; more: RESOURCE_EXHAUSTED
  // Also told of replica state changes and every shard answer (e.g. for
  // metrics), besides the JSON state lines on stderr; may be null; must
  // outlive the service.
  ReplicaObserver* observer = nullptr;
  int max_message_mb = 64;
  std::vector<RigMap> rig_maps;  // --rig-map, tried after a request's own rig_maps
  // For the match constants a request leaves unset: the index's defaults.
  MatchParams match_defaults;
  // The channels to the shards (rpc/tls.h); null: plaintext.
  std::shared_ptr<grpc::ChannelCredentials> shard_credentials;
  // Whether a call's caller may see source_path (docs/security.md); null: no one.
  ShowsServerPaths shows_source_paths;
  // Per-request cost limits (--max-request-mb, --max-query-frames) and the
  // bytes all requests in flight may reserve at once (--max-inflight-mb):
  // docs/limits.md.
  RequestLimits request_limits;
  int64_t max_inflight_bytes = int64_t{1024} << 20;
  // The index's one writer (--writer), or null: this coordinator serves
  // reads only. Must outlive the service.
  IndexWriter* writer = nullptr;
  // Called after each commit of an add or remove (e.g. to wake a
  // background merge); may be empty.
  std::function<void()> after_commit;
};

// The eight methods as raw callback methods: the bytes in, parsed here.
using MotionSearchRawBase = v1::MotionSearch::WithRawCallbackMethod_Search<
    v1::MotionSearch::WithRawCallbackMethod_ListMotions<v1::MotionSearch::WithRawCallbackMethod_GetMotion<
        v1::MotionSearch::WithRawCallbackMethod_GetClusterStatus<v1::MotionSearch::WithRawCallbackMethod_ExportMotion<
            v1::MotionSearch::WithRawCallbackMethod_AddMotions<v1::MotionSearch::WithRawCallbackMethod_RemoveMotions<
                v1::MotionSearch::WithRawCallbackMethod_Reindex<v1::MotionSearch::Service>>>>>>>>;

class CoordinatorService final : public MotionSearchRawBase {
 public:
  // `library` must outlive the service and be the one the shards serve.
  CoordinatorService(const PatternLibrary* library, const Topology& topology, CoordinatorOptions options);
  // The same, sharing the library (one SetLibrary may replace).
  CoordinatorService(std::shared_ptr<const PatternLibrary> library, const Topology& topology,
                     CoordinatorOptions options);
  ~CoordinatorService() override;

  grpc::ServerUnaryReactor* Search(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                   grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* ListMotions(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                        grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* GetMotion(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                      grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* GetClusterStatus(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                             grpc::ByteBuffer* response) override;
  // A stored take's range as BVH (docs/export.md): the take's info from the
  // shard that holds it (as GetMotion), its frames from the file the index
  // recorded, read and written on a worker.
  grpc::ServerUnaryReactor* ExportMotion(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                         grpc::ByteBuffer* response) override;
  // One commit each, on a worker, through options.writer (docs/repository.md).
  grpc::ServerUnaryReactor* AddMotions(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                       grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* RemoveMotions(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                          grpc::ByteBuffer* response) override;
  // A new library and a generation of every shard (IndexWriter::Reindex) on
  // a thread of its own, so that adds go on; then queries are encoded
  // against the new library. A reindex running when the service is
  // destroyed is finished first.
  grpc::ServerUnaryReactor* Reindex(grpc::CallbackServerContext* context, const grpc::ByteBuffer* request,
                                    grpc::ByteBuffer* response) override;

  // Whether some shard has a replica that answers now (each asked with a
  // deadline of at most a second): the coordinator's readiness, since it can
  // answer, if only partially, as long as one shard serves. Blocks.
  bool AnyShardServing();

  // Uses `topology` for the calls that start from now on; replicas listed
  // again keep their channels and statistics. FailedPrecondition (and the
  // old topology stays) when it has another shard count than the current.
  absl::Status UpdateTopology(const Topology& topology);
  Topology CurrentTopology() const;

  // Encodes the calls that start from now on against `library` (the index
  // switched library: docs/repository.md).
  void SetLibrary(std::shared_ptr<const PatternLibrary> library);
  std::shared_ptr<const PatternLibrary> Library() const;

  // Bytes reserved by the Search calls in flight now (for a metrics gauge).
  int64_t in_flight_bytes() const { return admission_.in_flight_bytes(); }

 private:
  class CallBase;
  class SearchCall;
  class ListCall;
  class GetCall;
  class StatusCall;
  class ExportCall;
  class AddCall;
  class RemoveCall;
  class ReindexCall;

  struct Deadlines {
    Clock::time_point caller;  // the call's own (at most max_deadline away), or now + default_deadline
    Clock::time_point shards;  // for calls to shards: a little earlier
  };
  // Stored takes a query names, fetched before it is encoded.
  using PrefetchedMotions = std::map<std::string, absl::StatusOr<v1::Motion>>;
  // What one call may use, and what it needs to reach the shards.
  struct CallScope {
    Deadlines deadlines;
    const grpc::ServerContextBase* context = nullptr;
    // Stops at the caller's deadline or when the caller goes away; for the
    // loops of parsing, encoding and merging to poll.
    StopToken stop;
    // The topology this call uses, whatever happens to it meanwhile.
    std::shared_ptr<const ShardPool> pool;
    // The library this call encodes against and names to the shards,
    // whatever SetLibrary does meanwhile (a reindex switching over).
    std::shared_ptr<const PatternLibrary> library;
    const PrefetchedMotions* prefetched = nullptr;
  };
  CallScope ScopeOf(const grpc::ServerContextBase* context) const;
  // PermissionDenied for a `source` filter from a caller not shown source paths.
  absl::Status CheckSourceFilter(const CallScope& scope, const MotionFilter& filter) const;

  // Search in three steps: DoSearch checks and encodes the request into the
  // shard request (on a worker), the fan-out runs, FinishSearch merges the
  // shards' answers (on a worker).
  struct PreparedSearch {
    std::shared_ptr<v1::ShardSearchRequest> shard_request;
    SearchOptions options;
    // The request's estimated memory, reserved until its answer is built.
    std::optional<rpc::AdmissionBudget::Ticket> ticket;
  };
  absl::Status DoSearch(const CallScope& scope, const v1::SearchRequest& request, PreparedSearch* prepared);
  absl::Status FinishSearch(const CallScope& scope, const v1::SearchRequest& request, const PreparedSearch& prepared,
                            const std::vector<CallResult<v1::ShardSearchResponse>>& answers,
                            v1::SearchResponse* response);
  // ListMotions likewise: the shard request, then the merge.
  absl::StatusOr<std::shared_ptr<v1::ShardListMotionsRequest>> DoListMotions(const CallScope& scope,
                                                                              const v1::ListMotionsRequest& request);
  absl::Status FinishListMotions(const CallScope& scope, const v1::ListMotionsRequest& request,
                                 std::vector<CallResult<v1::ShardListMotionsResponse>> results,
                                 v1::ListMotionsResponse* response);
  // Asks every replica for its info; `done` gets the status (on gRPC's thread).
  std::shared_ptr<FanOut> StartClusterStatus(const CallScope& scope, std::function<void(v1::ClusterStatus)> done);

  // The query's lists: a source, or the hybrid of the parts. Adds the
  // query's own frames in its own take to `options`' excluded regions unless
  // the request includes them. With options->match.mirror, also the query's
  // mirror image, into options->mirrored_query (docs/mirror.md); a stored
  // take whose file this server cannot read is then FAILED_PRECONDITION if
  // the request asked for the mirror, else searched unmirrored (match.mirror
  // turned off, as the response reports).
  absl::StatusOr<EncodedQuery> EncodeQuery(const CallScope& scope, const v1::SearchRequest& request,
                                           const std::vector<RigMap>& rig_maps, SearchOptions* options);
  // A source's query and, when asked, its mirror (or why there is none).
  struct SourceQueries {
    EncodedQuery query;
    absl::StatusOr<EncodedQuery> mirrored = absl::UnimplementedError("no mirror asked");
  };
  absl::StatusOr<SourceQueries> EncodeSource(const CallScope& scope, const v1::MotionSource& source,
                                             const std::string& field, const std::vector<RigMap>& rig_maps,
                                             bool mirror);
  absl::StatusOr<SourceQueries> EncodeFile(const v1::MotionFile& file, const std::optional<FrameRange>& frames,
                                           const std::vector<RigMap>& rig_maps, const CallScope& scope, bool mirror);
  // A stored take's mirror, from the file it was indexed from.
  absl::StatusOr<EncodedQuery> MirrorStored(const MotionInfo& info, const std::optional<FrameRange>& frames,
                                            const std::vector<RigMap>& rig_maps, const CallScope& scope);
  // A stored take: prefetched (scope.prefetched), else from the shard that
  // owns it (its replicas in turn), waiting.
  absl::StatusOr<v1::Motion> FetchMotion(const CallScope& scope, const std::string& id);
  // Starts fetching stored take `id`; `done` gets it (or the error FetchMotion gives).
  std::shared_ptr<FanOut> StartFetchMotion(const CallScope& scope, const std::string& id,
                                           std::function<void(absl::StatusOr<v1::Motion>)> done);

  // ExportMotion: checks the request and fetches the take's info (on a
  // worker), then DoExport reads and writes its frames (on a worker).
  void ExportStart(ExportCall* call);
  absl::Status DoExport(const CallScope& scope, bool shows_paths, const v1::ExportMotionRequest& request,
                        const v1::Motion& stored, v1::ExportMotionResponse* response);

  // The request's rig maps, then the coordinator's.
  absl::StatusOr<std::vector<RigMap>> RigMapsFor(const v1::SearchRequest& request) const;
  // Every shard's replicas in attempt order.
  static std::vector<std::vector<std::shared_ptr<Replica>>> AllShardOrders(const ShardPool& pool);
  CallPolicy PolicyUntil(Clock::time_point deadline) const;
  std::shared_ptr<const ShardPool> Pool() const;

  // Parses the request and hands `step` to a worker; else finishes the call
  // (INVALID_ARGUMENT, or RESOURCE_EXHAUSTED when every worker is busy and
  // the queue full).
  template <typename Call>
  grpc::ServerUnaryReactor* Begin(Call* call, const grpc::ByteBuffer& raw, void (CoordinatorService::*step)(Call*));
  void SearchStart(SearchCall* call);
  void SearchEncode(SearchCall* call);
  void ListStart(ListCall* call);
  void AddStart(AddCall* call);
  void AddCommit(AddCall* call);
  void RemoveStart(RemoveCall* call);
  void RemoveCommit(RemoveCall* call);
  void ReindexStart(ReindexCall* call);
  void ReindexRun(ReindexCall* call);
  // Hands `commit` to the ingestion thread; RESOURCE_EXHAUSTED (the call
  // is the caller's to finish) when too many batches wait already.
  template <typename Call>
  absl::Status QueueCommit(Call* call, void (CoordinatorService::*commit)(Call*));
  // FailedPrecondition without a writer; else the scope's deadline passed or not.
  absl::Status CheckWritable(const CallScope& scope) const;

  mutable absl::Mutex library_mu_;
  std::shared_ptr<const PatternLibrary> library_ ABSL_GUARDED_BY(library_mu_);
  const CoordinatorOptions options_;
  LogReplicaObserver log_observer_;
  ReplicaObservers observers_;  // the log, then options_.observer
  ReplicaObserver* const observer_;
  mutable absl::Mutex pool_mu_;
  std::shared_ptr<const ShardPool> pool_ ABSL_GUARDED_BY(pool_mu_);
  rpc::AdmissionBudget admission_;
  // With a writer: one thread for commits, at a lower priority (null otherwise).
  std::unique_ptr<rpc::WorkerPool> ingest_workers_;
  // With a writer: the thread a reindex runs on, and whether one does.
  std::unique_ptr<rpc::WorkerPool> reindex_worker_;
  std::atomic<bool> reindexing_{false};
  // Last: destroyed first, running what is queued while the rest still exists.
  std::unique_ptr<rpc::WorkerPool> workers_;
};

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_COORDINATOR_SERVICE_H_
