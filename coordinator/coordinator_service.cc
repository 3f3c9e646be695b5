#include "coordinator/coordinator_service.h"

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <set>

#include <grpc/support/time.h>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/import/import.h"
#include "common/import/bvh_writer.h"
#include "common/index/shard_index.h"
#include "common/search/query_check.h"
#include "common/search/searcher.h"
#include "common/search/take_export.h"
#include "common/util/parallel.h"
#include "common/util/quote.h"
#include "coordinator/background_merge.h"
#include "coordinator/server_paths.h"
#include "proto/wire.h"

namespace motionsearch::coordinator {
namespace {

constexpr int kDefaultPageSize = 100;
constexpr int kMaxPageSize = 10000;
// The most a call keeps back from its shard calls to answer in time.
constexpr std::chrono::milliseconds kMaxReplyMargin{100};
// Batches that may wait for the writer's ingestion thread; more: RESOURCE_EXHAUSTED.
constexpr int kMaxQueuedCommits = 16;

bool HasNoDeadline(const grpc::ServerContextBase* context) {
  const gpr_timespec raw = context->raw_deadline();
  return gpr_time_cmp(raw, gpr_inf_future(raw.clock_type)) == 0;
}

// Everything wrong with a query is the request's fault; ResolveFrameRange
// says OutOfRange for a range past the take's end.
absl::Status AsBadRequest(const absl::Status& st) {
  if (st.code() == absl::StatusCode::kOutOfRange) return absl::InvalidArgumentError(st.message());
  return st;
}

absl::Status WithField(const std::string& field, const absl::Status& st) {
  return absl::Status(st.code(), absl::StrCat(field, ": ", st.message()));
}

// "shard 2: DEADLINE_EXCEEDED: 127.0.0.1:7002: DEADLINE_EXCEEDED: ..."
std::string ShardError(int shard, const absl::Status& st) {
  return absl::StrCat("shard ", shard, ": ", absl::StatusCodeToString(st.code()), ": ", st.message());
}

// No shard answered: DEADLINE_EXCEEDED once the time for shards is up,
// else UNAVAILABLE (retry later).
absl::Status NoShardAnswered(Clock::time_point shards_deadline, const std::vector<std::string>& errors) {
  const std::string message = absl::StrCat("no shard answered: ", absl::StrJoin(errors, "; "));
  if (Clock::now() >= shards_deadline) return absl::DeadlineExceededError(message);
  return absl::UnavailableError(message);
}

// An answer must come from the shard the replica is listed for, of an
// index with as many shards as the topology: else motions would be missed
// or counted twice while the answer claims to be whole.
AcceptFn<v1::ShardSearchResponse> FromListedShard(int num_shards) {
  return [num_shards](const Replica& replica, const v1::ShardSearchResponse& response) {
    if (response.shard() == replica.shard() && response.num_shards() == num_shards) return absl::OkStatus();
    return absl::FailedPreconditionError(absl::StrCat("answered as shard ", response.shard(), " of ",
                                                      response.num_shards(), ", but the topology lists it as shard ",
                                                      replica.shard(), " of ", num_shards));
  };
}

absl::StatusOr<ShardAnswer> PartFromWire(const v1::ShardSearchResponse& response, int shard) {
  absl::StatusOr<ShardAnswer> part = wire::AnswerFromWire(response);
  if (!part.ok()) return absl::InternalError(absl::StrCat("a malformed answer: ", part.status().message()));
  for (SearchHit& hit : part->hits) hit.shard = shard;
  return part;
}

// The shards' answers merged into `response` (MergeShardAnswers: the
// embedded engine's answer), with one error line per shard that did not answer.
void MergeAnswers(const std::vector<CallResult<v1::ShardSearchResponse>>& answers, int top_n,
                  v1::SearchResponse* response) {
  std::vector<ShardAnswer> parts;
  int answered = 0, searched = 0;
  for (int s = 0; s < static_cast<int>(answers.size()); ++s) {
    absl::StatusOr<ShardAnswer> part =
        answers[s].status.ok() ? PartFromWire(answers[s].response, s) : absl::StatusOr<ShardAnswer>(answers[s].status);
    if (!part.ok()) {
      response->add_shard_errors(ShardError(s, part.status()));
      response->add_shard_generations(0);
      continue;
    }
    ++answered;
    response->add_shard_generations(answers[s].response.generation());
    searched += answers[s].response.motions_searched();
    parts.push_back(*std::move(part));
  }
  for (const SearchHit& h : MergeShardAnswers(std::move(parts), top_n)) wire::ToWire(h, response->add_hits());
  const int total = static_cast<int>(answers.size());
  response->set_shards_total(total);
  response->set_shards_answered(answered);
  response->set_partial(answered < total);
  response->set_motions_searched(searched);
}

// Every stored take a request names, for prefetching.
std::vector<std::string> MotionIdsOf(const v1::SearchRequest& request) {
  std::set<std::string> ids;
  if (request.has_query() && request.query().has_motion_id() && !request.query().motion_id().empty()) {
    ids.insert(request.query().motion_id());
  }
  for (const v1::QueryPart& part : request.parts()) {
    if (part.source().has_motion_id() && !part.source().motion_id().empty()) ids.insert(part.source().motion_id());
  }
  return {ids.begin(), ids.end()};
}

}  // namespace

// ---- Calls in flight ----

// One call: a reactor that deletes itself when gRPC is done with it, and
// remembers the shard calls in flight so that a caller who goes away cancels
// them. Each step of a call runs after the one before it ends, so a call's
// own fields need no lock; only what OnCancel reads does.
class CoordinatorService::CallBase : public grpc::ServerUnaryReactor {
 public:
  CallBase(grpc::CallbackServerContext* context, grpc::ByteBuffer* raw_response)
      : context_(context), raw_response_(raw_response) {}
  ~CallBase() override = default;

  void OnCancel() override {
    std::shared_ptr<FanOut> in_flight;
    {
      absl::MutexLock lock(&mu_);
      cancelled_ = true;
      in_flight = fan_out_;
    }
    if (in_flight) in_flight->Cancel();
  }
  void OnDone() override { Release(); }

  // Keeps the call alive past its Finish: held while a step still touches
  // the call after starting shard calls whose answer may finish it at once.
  void Hold() { refs_.fetch_add(1, std::memory_order_relaxed); }
  void Release() {
    if (refs_.fetch_sub(1, std::memory_order_acq_rel) == 1) delete this;
  }

  // The shard calls now in flight, for OnCancel; cancelled at once when the
  // caller has already gone.
  void Track(std::shared_ptr<FanOut> fan_out) {
    bool cancelled = false;
    {
      absl::MutexLock lock(&mu_);
      fan_out_ = fan_out;
      cancelled = cancelled_;
    }
    if (cancelled && fan_out) fan_out->Cancel();
  }

  // Finishes with `st`, and `response` when it is OK.
  void FinishWith(absl::Status st, const google::protobuf::Message& response) {
    Track(nullptr);
    if (st.ok()) st = rpc::SerializeResponse(response, raw_response_);
    Finish(wire::ToGrpcStatus(st));
  }

  grpc::CallbackServerContext* context() const { return context_; }
  CallScope scope;

 private:
  grpc::CallbackServerContext* const context_;
  grpc::ByteBuffer* const raw_response_;
  std::atomic<int> refs_{1};  // gRPC's, released in OnDone
  absl::Mutex mu_;
  bool cancelled_ ABSL_GUARDED_BY(mu_) = false;
  std::shared_ptr<FanOut> fan_out_ ABSL_GUARDED_BY(mu_);
};

class CoordinatorService::SearchCall : public CallBase {
 public:
  using CallBase::CallBase;
  v1::SearchRequest request;
  v1::SearchResponse response;
  PrefetchedMotions prefetched;
  PreparedSearch prepared;
};

class CoordinatorService::ListCall : public CallBase {
 public:
  using CallBase::CallBase;
  v1::ListMotionsRequest request;
  v1::ListMotionsResponse response;
};

class CoordinatorService::GetCall : public CallBase {
 public:
  using CallBase::CallBase;
  v1::GetMotionRequest request;
  v1::Motion response;
};

class CoordinatorService::StatusCall : public CallBase {
 public:
  using CallBase::CallBase;
  v1::ClusterStatusRequest request;
  v1::ClusterStatus response;
};

class CoordinatorService::ExportCall : public CallBase {
 public:
  using CallBase::CallBase;
  v1::ExportMotionRequest request;
  v1::ExportMotionResponse response;
};

class CoordinatorService::AddCall : public CallBase {
 public:
  using CallBase::CallBase;
  v1::AddMotionsRequest request;
  v1::AddMotionsResponse response;
  // The upload's bytes, counted against --max-inflight-mb like a Search.
  std::optional<rpc::AdmissionBudget::Ticket> ticket;
};

class CoordinatorService::RemoveCall : public CallBase {
 public:
  using CallBase::CallBase;
  v1::RemoveMotionsRequest request;
  v1::RemoveMotionsResponse response;
};

class CoordinatorService::ReindexCall : public CallBase {
 public:
  using CallBase::CallBase;
  v1::ReindexRequest request;
  v1::ReindexResponse response;
};

CoordinatorService::CoordinatorService(const PatternLibrary* library, const Topology& topology,
                                       CoordinatorOptions options)
    : CoordinatorService(std::shared_ptr<const PatternLibrary>(library, [](const PatternLibrary*) {}), topology,
                         std::move(options)) {}

CoordinatorService::CoordinatorService(std::shared_ptr<const PatternLibrary> library, const Topology& topology,
                                       CoordinatorOptions options)
    : library_(std::move(library)),
      options_(std::move(options)),
      observers_({&log_observer_, options_.observer}),
      observer_(&observers_),
      pool_(std::make_shared<ShardPool>(topology, options_.max_message_mb, options_.shard_credentials, observer_)),
      admission_(options_.max_inflight_bytes),
      workers_(std::make_unique<rpc::WorkerPool>(options_.workers > 0 ? options_.workers : rpc::DefaultWorkerCount(),
                                                 options_.worker_queue)) {
  rpc::InstallProtobufLogFilter();
  if (options_.writer != nullptr) {
    ingest_workers_ = std::make_unique<rpc::WorkerPool>(1, kMaxQueuedCommits);
    ingest_workers_->Submit(&LowerThreadPriority);  // its one thread runs this first
    reindex_worker_ = std::make_unique<rpc::WorkerPool>(1, 1);
    reindex_worker_->Submit(&LowerThreadPriority);
  }
}

CoordinatorService::~CoordinatorService() {
  workers_.reset();
  ingest_workers_.reset();  // finishes the commits queued
  reindex_worker_.reset();
}

std::shared_ptr<const ShardPool> CoordinatorService::Pool() const {
  absl::MutexLock lock(&pool_mu_);
  return pool_;
}

absl::Status CoordinatorService::UpdateTopology(const Topology& topology) {
  absl::MutexLock lock(&pool_mu_);
  if (topology.num_shards() != pool_->num_shards()) {
    return absl::FailedPreconditionError(absl::StrCat("the new topology has ", topology.num_shards(),
                                                      " shards, the index ", pool_->num_shards(),
                                                      ": refused (a new shard count needs a new index and a restart)"));
  }
  auto next =
      std::make_shared<ShardPool>(topology, options_.max_message_mb, options_.shard_credentials, observer_, pool_.get());
  for (int s = 0; s < pool_->num_shards(); ++s) {
    for (const std::shared_ptr<Replica>& old : pool_->replicas(s)) {
      const auto& kept = next->replicas(s);
      if (std::find(kept.begin(), kept.end(), old) == kept.end()) observer_->OnReplicaRemoved(s, old->address());
    }
  }
  pool_ = std::move(next);
  return absl::OkStatus();
}

Topology CoordinatorService::CurrentTopology() const { return Pool()->topology(); }

void CoordinatorService::SetLibrary(std::shared_ptr<const PatternLibrary> library) {
  absl::MutexLock lock(&library_mu_);
  library_ = std::move(library);
}

std::shared_ptr<const PatternLibrary> CoordinatorService::Library() const {
  absl::MutexLock lock(&library_mu_);
  return library_;
}

CoordinatorService::CallScope CoordinatorService::ScopeOf(const grpc::ServerContextBase* context) const {
  const Clock::time_point now = Clock::now();
  Deadlines d;
  d.caller = now + options_.default_deadline;
  if (context != nullptr && !HasNoDeadline(context)) d.caller = std::min(context->deadline(), now + options_.max_deadline);
  const auto left = std::max(Clock::duration::zero(), d.caller - now);
  d.shards = d.caller - std::min<Clock::duration>(kMaxReplyMargin, left / 10);
  CallScope scope;
  scope.deadlines = d;
  scope.context = context;
  std::function<bool()> cancelled;
  if (context != nullptr) cancelled = [context] { return context->IsCancelled(); };
  scope.stop = StopToken::ForSystemDeadline(d.caller, std::move(cancelled));
  scope.pool = Pool();
  scope.library = Library();
  return scope;
}

CallPolicy CoordinatorService::PolicyUntil(Clock::time_point deadline) const {
  CallPolicy policy;
  policy.deadline = deadline;
  policy.attempt_timeout = options_.attempt_timeout;
  policy.shard_budget = options_.shard_budget;
  policy.hedge = options_.hedge;
  return policy;
}

std::vector<std::vector<std::shared_ptr<Replica>>> CoordinatorService::AllShardOrders(const ShardPool& pool) {
  std::vector<std::vector<std::shared_ptr<Replica>>> orders;
  for (int s = 0; s < pool.num_shards(); ++s) orders.push_back(pool.AttemptOrder(s));
  return orders;
}

absl::StatusOr<std::vector<RigMap>> CoordinatorService::RigMapsFor(const v1::SearchRequest& request) const {
  std::vector<RigMap> maps;
  for (int i = 0; i < request.rig_maps_size(); ++i) {
    absl::StatusOr<RigMap> map = ParseRigMap(request.rig_maps(i), absl::StrCat("rig_maps[", i, "]"));
    if (!map.ok()) return absl::InvalidArgumentError(map.status().message());
    maps.push_back(*std::move(map));
  }
  maps.insert(maps.end(), options_.rig_maps.begin(), options_.rig_maps.end());
  return maps;
}

template <typename Call>
grpc::ServerUnaryReactor* CoordinatorService::Begin(Call* call, const grpc::ByteBuffer& raw,
                                                    void (CoordinatorService::*step)(Call*)) {
  call->scope = ScopeOf(call->context());
  // Parsed on the worker too: a request of many megabytes must not hold
  // gRPC's few callback threads. `raw` lives until the call finishes.
  const grpc::ByteBuffer* bytes = &raw;
  if (!workers_->TrySubmit([this, call, bytes, step] {
        if (absl::Status st = rpc::ParseRequest(*bytes, &call->request); !st.ok()) {
          call->FinishWith(st, call->response);
          return;
        }
        (this->*step)(call);
      })) {
    observer_->OnRefused("workers_busy");
    call->FinishWith(absl::ResourceExhaustedError(absl::StrCat(
                         "the coordinator is busy: its ", workers_->threads(), " workers and the ",
                         workers_->max_queued(), " places in their queue are all taken (--workers, --worker-queue); "
                         "retry later")),
                     call->response);
  }
  return call;
}

// ---- Search ----

grpc::ServerUnaryReactor* CoordinatorService::Search(grpc::CallbackServerContext* context,
                                                     const grpc::ByteBuffer* request, grpc::ByteBuffer* response) {
  return Begin(new SearchCall(context, response), *request, &CoordinatorService::SearchStart);
}

// On a worker: fetches the stored takes the query names (without holding
// the worker), then encodes.
void CoordinatorService::SearchStart(SearchCall* call) {
  const std::vector<std::string> ids = MotionIdsOf(call->request);
  if (ids.empty()) {
    SearchEncode(call);
    return;
  }
  struct Pending {
    absl::Mutex mu;
    size_t left;
  };
  auto pending = std::make_shared<Pending>();
  pending->left = ids.size();
  // Every fetch's slot exists before any answer comes, so no map rehash races.
  for (const std::string& id : ids) call->prefetched.emplace(id, absl::UnknownError("not fetched"));
  // Tracked as one, so that a caller who goes away cancels them all.
  auto fetches = std::make_shared<FanOutGroup>();
  call->Hold();
  call->Track(fetches);
  for (const std::string& id : ids) {
    absl::StatusOr<v1::Motion>* slot = &call->prefetched.at(id);
    fetches->Add(StartFetchMotion(call->scope, id, [this, call, pending, slot](absl::StatusOr<v1::Motion> m) {
      *slot = std::move(m);
      {
        absl::MutexLock lock(&pending->mu);
        if (--pending->left > 0) return;
      }
      workers_->Submit([this, call] { SearchEncode(call); });
    }));
  }
  call->Release();
}

// On a worker: encodes, then fans out; the last shard's answer hands the
// merge back to a worker.
void CoordinatorService::SearchEncode(SearchCall* call) {
  call->scope.prefetched = &call->prefetched;
  if (absl::Status st = DoSearch(call->scope, call->request, &call->prepared); !st.ok()) {
    call->prepared.ticket.reset();
    call->FinishWith(st, call->response);
    return;
  }
  const ShardPool& pool = *call->scope.pool;
  call->Hold();
  call->Track(StartCallsWithFailover<v1::ShardSearchRequest, v1::ShardSearchResponse>(
      AllShardOrders(pool), call->prepared.shard_request, &StartSearch, PolicyUntil(call->scope.deadlines.shards),
      FromListedShard(pool.num_shards()), [this, call](std::vector<CallResult<v1::ShardSearchResponse>> answers) {
        workers_->Submit([this, call, answers = std::move(answers)] {
          const absl::Status st = FinishSearch(call->scope, call->request, call->prepared, answers, &call->response);
          // The answer is built: its memory is no longer reserved, before the caller can hear of it.
          call->prepared.ticket.reset();
          StripServerPaths(options_.shows_source_paths, *call->context(), &call->response);
          call->FinishWith(st, call->response);
        });
      }));
  call->Release();
}

absl::Status CoordinatorService::DoSearch(const CallScope& scope, const v1::SearchRequest& request,
                                          PreparedSearch* prepared) {
  const std::shared_ptr<const PatternLibrary>& library = scope.library;
  absl::StatusOr<SearchOptions> options = wire::SearchOptionsFromRequest(request, options_.match_defaults);
  if (!options.ok()) return options.status();
  if (absl::Status st = CheckSourceFilter(scope, options->filter); !st.ok()) return st;
  // Cost before work: refused from what the request declares, then reserved
  // against the server's in-flight budget until the answer is built.
  absl::StatusOr<RequestCost> cost = EstimateRequestCost(request, library->params().canonical_fps,
                                                         scope.pool->num_shards(), options_.request_limits,
                                                         options->match.mirror);
  if (!cost.ok()) {
    if (cost.status().code() == absl::StatusCode::kResourceExhausted) observer_->OnRefused("cost");
    return cost.status();
  }
  absl::StatusOr<rpc::AdmissionBudget::Ticket> ticket = admission_.Reserve(cost->bytes);
  if (!ticket.ok()) {
    observer_->OnRefused("inflight");
    return ticket.status();
  }
  prepared->ticket = *std::move(ticket);
  absl::StatusOr<std::vector<RigMap>> rig_maps = RigMapsFor(request);
  if (!rig_maps.ok()) return rig_maps.status();
  absl::StatusOr<EncodedQuery> query = EncodeQuery(scope, request, *rig_maps, &*options);
  if (!query.ok()) return query.status();
  if (absl::Status st = CheckEncodedQuery(*query, *library); !st.ok()) return st;
  if (options->mirrored_query != nullptr) {
    if (absl::Status st = CheckEncodedQuery(*options->mirrored_query, *library); !st.ok()) return st;
  }

  // Encoded once, sent to every shard.
  auto shard_request = std::make_shared<v1::ShardSearchRequest>();
  shard_request->set_library_id(library->id());
  wire::ToWire(*query, shard_request->mutable_query());
  wire::ToWire(*options, shard_request.get());
  prepared->shard_request = std::move(shard_request);
  prepared->options = *std::move(options);
  return absl::OkStatus();
}

absl::Status CoordinatorService::FinishSearch(const CallScope& scope, const v1::SearchRequest& request,
                                              const PreparedSearch& prepared,
                                              const std::vector<CallResult<v1::ShardSearchResponse>>& answers,
                                              v1::SearchResponse* response) {
  const SearchOptions* options = &prepared.options;
  MergeAnswers(answers, options->top_n, response);
  if (response->shards_answered() == 0) {
    return NoShardAnswered(scope.deadlines.shards, {response->shard_errors().begin(), response->shard_errors().end()});
  }
  if (request.strict() && response->partial()) {
    return absl::UnavailableError(absl::StrCat("strict: ", response->shards_total() - response->shards_answered(),
                                               " of ", response->shards_total(), " shards did not answer: ",
                                               absl::StrJoin(response->shard_errors(), "; ")));
  }
  if (response->partial()) observer_->OnPartialAnswer();
  response->set_library_id(scope.library->id());
  wire::ToWire(options->match, response->mutable_match());
  return absl::OkStatus();
}

absl::StatusOr<EncodedQuery> CoordinatorService::EncodeQuery(const CallScope& scope, const v1::SearchRequest& request,
                                                             const std::vector<RigMap>& rig_maps,
                                                             SearchOptions* options) {
  if (request.has_query() == (request.parts_size() > 0)) {
    return absl::InvalidArgumentError("give exactly one of query (one source) and parts (a hybrid query)");
  }
  const bool mirror = options->match.mirror;
  // The mirror, once every source has one; else why not (docs/mirror.md).
  auto use_mirror = [&](absl::StatusOr<EncodedQuery> mirrored) -> absl::Status {
    if (!mirror) return absl::OkStatus();
    if (mirrored.ok()) {
      options->mirrored_query = std::make_shared<const EncodedQuery>(*std::move(mirrored));
      return absl::OkStatus();
    }
    if (request.has_mirror()) return mirrored.status();
    options->match.mirror = false;  // the index's default, which this query cannot follow
    return absl::OkStatus();
  };
  if (request.has_query()) {
    const v1::MotionSource& source = request.query();
    absl::StatusOr<SourceQueries> queries = EncodeSource(scope, source, "query", rig_maps, mirror);
    if (!queries.ok()) return queries.status();
    // As `motionsearch query --motion ID` does: the query's own frames would rank first.
    if (source.has_motion_id() && !request.include_self()) {
      absl::StatusOr<std::optional<FrameRange>> frames = wire::FramesFromWire(source);  // checked by EncodeSource
      options->exclude_regions.push_back(OwnRegion(source.motion_id(), *frames));
    }
    if (absl::Status st = use_mirror(std::move(queries->mirrored)); !st.ok()) return st;
    return std::move(queries->query);
  }
  // Every node first (cheap), so that overlapping parts are refused before any is encoded.
  std::vector<BodyNode> nodes;
  for (int i = 0; i < request.parts_size(); ++i) {
    const std::optional<BodyNode> node = NodeFromName(request.parts(i).node());
    if (!node) {
      return absl::InvalidArgumentError(
          absl::StrCat("parts[", i, "].node: unknown body node '", QuoteForError(request.parts(i).node()), "'"));
    }
    nodes.push_back(*node);
  }
  if (absl::Status st = CheckHybridNodes(nodes); !st.ok()) return st;
  std::vector<QueryPart> parts;
  std::vector<EncodedQuery> mirrored;
  absl::Status no_mirror;
  for (int i = 0; i < request.parts_size(); ++i) {
    absl::StatusOr<SourceQueries> q =
        EncodeSource(scope, request.parts(i).source(), absl::StrCat("parts[", i, "].source"), rig_maps, mirror);
    if (!q.ok()) return q.status();
    parts.push_back({nodes[i], std::move(q->query)});
    if (q->mirrored.ok()) {
      mirrored.push_back(*std::move(q->mirrored));
    } else if (no_mirror.ok()) {
      no_mirror = q->mirrored.status();
    }
  }
  const FeatureLayout layout = FeatureLayoutOf(*scope.library);
  if (mirror) {
    absl::StatusOr<EncodedQuery> hybrid_mirror =
        no_mirror.ok() ? absl::StatusOr<EncodedQuery>(HybridQuery(MirrorParts(parts, std::move(mirrored)), layout))
                       : absl::StatusOr<EncodedQuery>(no_mirror);
    if (absl::Status st = use_mirror(std::move(hybrid_mirror)); !st.ok()) return st;
  }
  return HybridQuery(parts, layout);
}

absl::StatusOr<CoordinatorService::SourceQueries> CoordinatorService::EncodeSource(
    const CallScope& scope, const v1::MotionSource& source, const std::string& field,
    const std::vector<RigMap>& rig_maps, bool mirror) {
  absl::StatusOr<std::optional<FrameRange>> frames = wire::FramesFromWire(source);
  if (!frames.ok()) return WithField(field + ".frames", frames.status());
  switch (source.source_case()) {
    case v1::MotionSource::kMotionId: {
      if (source.motion_id().empty()) return absl::InvalidArgumentError(field + ".motion_id is empty");
      absl::StatusOr<v1::Motion> wire_motion = FetchMotion(scope, source.motion_id());
      if (!wire_motion.ok()) return wire_motion.status();
      absl::StatusOr<EncodedMotion> motion = wire::MotionFromWire(*wire_motion);
      if (!motion.ok()) return absl::InternalError(absl::StrCat("a shard sent a malformed motion: ", motion.status().message()));
      absl::StatusOr<EncodedQuery> q = QueryFromEncoded(*motion, *frames);
      if (!q.ok()) return AsBadRequest(q.status());
      SourceQueries out{*std::move(q)};
      if (mirror) out.mirrored = MirrorStored(motion->info, *frames, rig_maps, scope);
      return out;
    }
    case v1::MotionSource::kFile:
      return EncodeFile(source.file(), *frames, rig_maps, scope, mirror);
    case v1::MotionSource::SOURCE_NOT_SET:
      break;
  }
  return absl::InvalidArgumentError(field + ": give a motion_id or a file");
}

absl::StatusOr<EncodedQuery> CoordinatorService::MirrorStored(const MotionInfo& info,
                                                              const std::optional<FrameRange>& frames,
                                                              const std::vector<RigMap>& rig_maps,
                                                              const CallScope& scope) {
  const StopToken& stop = scope.stop;
  // The index keeps no motion, only its encoding: the mirror is made from
  // the file the take was indexed from, when this server can read it.
  const std::string id = QuoteForError(info.id);
  ImportLimits limits;
  limits.stop = &stop;
  absl::StatusOr<Motion> motion = LoadMotion(info.source_path, limits);
  if (!motion.ok()) {
    return absl::FailedPreconditionError(absl::StrCat("mirroring stored take '", id,
                                                      "' needs the file it was indexed from, which this server "
                                                      "cannot read: ", motion.status().message()));
  }
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, rig_maps);
  if (!rig.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat("mirroring stored take '", id, "': its file's rig: ", rig.status().message()));
  }
  return MirroredQueryFromMotion(*motion, *rig, *scope.library, frames, &stop);
}

absl::StatusOr<CoordinatorService::SourceQueries> CoordinatorService::EncodeFile(
    const v1::MotionFile& file, const std::optional<FrameRange>& frames, const std::vector<RigMap>& rig_maps,
    const CallScope& scope, bool mirror) {
  const StopToken& stop = scope.stop;
  if (file.name().empty()) return absl::InvalidArgumentError("file.name is required: its extension (.bvh, .amc, .fbx, .glb, .gltf) gives the format");
  // The name as errors quote it: client input, so cut short and escaped.
  const std::string name = QuoteForError(file.name());
  ImportLimits limits;
  limits.stop = &stop;
  absl::StatusOr<Motion> motion = ParseMotionFile(file.name(), file.content(), file.asf_content(), limits);
  if (!motion.ok()) return AsBadRequest(motion.status());
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, rig_maps);
  if (!rig.ok()) return absl::InvalidArgumentError(absl::StrCat(name, ": ", rig.status().message()));
  absl::StatusOr<EncodedQuery> q = QueryFromMotion(*motion, *rig, *scope.library, frames, &stop);
  if (!q.ok()) return AsBadRequest(q.status());
  SourceQueries out{*std::move(q)};
  if (mirror) {
    absl::StatusOr<EncodedQuery> m = MirroredQueryFromMotion(*motion, *rig, *scope.library, frames, &stop);
    if (!m.ok()) return AsBadRequest(m.status());
    out.mirrored = *std::move(m);
  }
  return out;
}

namespace {

// A fetch's result as the caller sees it: NOT_FOUND naming the id, or the
// shard that holds it, which did not answer.
absl::StatusOr<v1::Motion> MotionFromResult(int shard, const std::string& id, CallResult<v1::Motion> result) {
  const absl::Status& st = result.status;
  if (st.code() == absl::StatusCode::kNotFound) return absl::NotFoundError(absl::StrCat("no motion '", QuoteForError(id), "' in the index"));
  if (!st.ok()) {
    return absl::Status(st.code(), absl::StrCat("shard ", shard, ", which holds motion ", QuoteForError(id),
                                                " if any does, did not answer: ", st.message()));
  }
  return std::move(result.response);
}

AcceptFn<v1::Motion> SameTake(const std::string& id) {
  return [id](const Replica&, const v1::Motion& m) {
    if (m.info().id() == id) return absl::OkStatus();
    return absl::InternalError(absl::StrCat("asked for motion ", id, ", sent ", m.info().id()));
  };
}

}  // namespace

absl::StatusOr<v1::Motion> CoordinatorService::FetchMotion(const CallScope& scope, const std::string& id) {
  if (scope.prefetched != nullptr) {
    if (auto it = scope.prefetched->find(id); it != scope.prefetched->end()) return it->second;
  }
  const int shard = ShardOf(id, scope.pool->num_shards());
  auto request = std::make_shared<v1::ShardGetMotionRequest>();
  request->set_library_id(scope.library->id());
  request->set_id(id);
  std::vector<CallResult<v1::Motion>> result = CallWithFailover<v1::ShardGetMotionRequest, v1::Motion>(
      {scope.pool->AttemptOrder(shard)}, request, &StartGetMotion, PolicyUntil(scope.deadlines.shards), SameTake(id),
      scope.context);
  return MotionFromResult(shard, id, std::move(result[0]));
}

std::shared_ptr<FanOut> CoordinatorService::StartFetchMotion(const CallScope& scope, const std::string& id,
                                                             std::function<void(absl::StatusOr<v1::Motion>)> done) {
  const int shard = ShardOf(id, scope.pool->num_shards());
  auto request = std::make_shared<v1::ShardGetMotionRequest>();
  request->set_library_id(scope.library->id());
  request->set_id(id);
  return StartCallsWithFailover<v1::ShardGetMotionRequest, v1::Motion>(
      {scope.pool->AttemptOrder(shard)}, request, &StartGetMotion, PolicyUntil(scope.deadlines.shards), SameTake(id),
      [shard, id, done = std::move(done)](std::vector<CallResult<v1::Motion>> results) {
        done(MotionFromResult(shard, id, std::move(results[0])));
      });
}

// ---- ListMotions, GetMotion ----

grpc::ServerUnaryReactor* CoordinatorService::ListMotions(grpc::CallbackServerContext* context,
                                                          const grpc::ByteBuffer* request, grpc::ByteBuffer* response) {
  return Begin(new ListCall(context, response), *request, &CoordinatorService::ListStart);
}

void CoordinatorService::ListStart(ListCall* call) {
  absl::StatusOr<std::shared_ptr<v1::ShardListMotionsRequest>> shard_request = DoListMotions(call->scope, call->request);
  if (!shard_request.ok()) {
    call->FinishWith(shard_request.status(), call->response);
    return;
  }
  call->Hold();
  call->Track(StartCallsWithFailover<v1::ShardListMotionsRequest, v1::ShardListMotionsResponse>(
      AllShardOrders(*call->scope.pool), *shard_request, &StartListMotions, PolicyUntil(call->scope.deadlines.shards),
      nullptr, [this, call](std::vector<CallResult<v1::ShardListMotionsResponse>> results) {
        workers_->Submit([this, call, results = std::move(results)]() mutable {
          const absl::Status st = FinishListMotions(call->scope, call->request, std::move(results), &call->response);
          StripServerPaths(options_.shows_source_paths, *call->context(), &call->response);
          call->FinishWith(st, call->response);
        });
      }));
  call->Release();
}

// A `source` filter would tell a caller who may not see source paths what
// they are, one guess at a time.
absl::Status CoordinatorService::CheckSourceFilter(const CallScope& scope, const MotionFilter& filter) const {
  if (!filter.UsesField(MotionFilter::Field::kSource) || scope.context == nullptr ||
      ShowsPathsTo(options_.shows_source_paths, *scope.context)) {
    return absl::OkStatus();
  }
  return absl::PermissionDeniedError("where: this server does not show source paths to this caller, so it does not "
                                     "filter on `source` either (docs/metadata.md)");
}

absl::StatusOr<std::shared_ptr<v1::ShardListMotionsRequest>> CoordinatorService::DoListMotions(
    const CallScope& scope, const v1::ListMotionsRequest& request) {
  if (request.page_size() < 0 || request.page_size() > kMaxPageSize) {
    return absl::InvalidArgumentError(absl::StrCat("page_size must be from 0 to ", kMaxPageSize, " (0 = ",
                                                   kDefaultPageSize, "), found ", request.page_size()));
  }
  // A malformed filter is the caller's fault, found before any shard is asked.
  absl::StatusOr<MotionFilter> filter = wire::FilterFromWire(request.where());
  if (!filter.ok()) return filter.status();
  if (absl::Status st = CheckSourceFilter(scope, *filter); !st.ok()) return st;
  const int page_size = request.page_size() == 0 ? kDefaultPageSize : request.page_size();
  auto shard_request = std::make_shared<v1::ShardListMotionsRequest>();
  shard_request->set_library_id(scope.library->id());
  shard_request->set_after_id(request.page_token());
  *shard_request->mutable_where() = request.where();
  // One more than a page: whether any shard has more says if another page follows.
  shard_request->set_limit(page_size + 1);
  return shard_request;
}

absl::Status CoordinatorService::FinishListMotions(const CallScope& scope, const v1::ListMotionsRequest& request,
                                                   std::vector<CallResult<v1::ShardListMotionsResponse>> results,
                                                   v1::ListMotionsResponse* response) {
  const int page_size = request.page_size() == 0 ? kDefaultPageSize : request.page_size();
  std::vector<v1::MotionInfo> motions;
  std::vector<std::string> errors;
  for (int s = 0; s < static_cast<int>(results.size()); ++s) {
    if (!results[s].status.ok()) {
      errors.push_back(ShardError(s, results[s].status));
      continue;
    }
    for (v1::MotionInfo& m : *results[s].response.mutable_motions()) {
      if (m.id() > request.page_token()) motions.push_back(std::move(m));
    }
  }
  if (errors.size() == results.size()) return NoShardAnswered(scope.deadlines.shards, errors);
  std::sort(motions.begin(), motions.end(), [](const v1::MotionInfo& a, const v1::MotionInfo& b) { return a.id() < b.id(); });
  const bool more = static_cast<int>(motions.size()) > page_size;
  if (more) motions.resize(page_size);
  for (v1::MotionInfo& m : motions) *response->add_motions() = std::move(m);
  response->set_next_page_token(more ? response->motions(page_size - 1).id() : "");
  response->set_partial(!errors.empty());
  if (response->partial()) observer_->OnPartialAnswer();
  return absl::OkStatus();
}

grpc::ServerUnaryReactor* CoordinatorService::GetMotion(grpc::CallbackServerContext* context,
                                                        const grpc::ByteBuffer* request, grpc::ByteBuffer* response) {
  auto* call = new GetCall(context, response);
  if (absl::Status st = rpc::ParseRequest(*request, &call->request); !st.ok()) {
    call->FinishWith(st, call->response);
    return call;
  }
  if (call->request.id().empty()) {
    call->FinishWith(absl::InvalidArgumentError("id is empty"), call->response);
    return call;
  }
  call->scope = ScopeOf(context);
  // No CPU work but the answer's serialization (a take's features may be
  // megabytes): on a worker, never refused once the call is taken.
  call->Hold();
  call->Track(StartFetchMotion(call->scope, call->request.id(), [this, call](absl::StatusOr<v1::Motion> motion) {
    workers_->Submit([this, call, motion = std::move(motion)]() mutable {
      if (motion.ok()) call->response = *std::move(motion);
      StripServerPaths(options_.shows_source_paths, *call->context(), &call->response);
      call->FinishWith(motion.status(), call->response);
    });
  }));
  call->Release();
  return call;
}

// ---- ExportMotion ----

grpc::ServerUnaryReactor* CoordinatorService::ExportMotion(grpc::CallbackServerContext* context,
                                                           const grpc::ByteBuffer* request,
                                                           grpc::ByteBuffer* response) {
  return Begin(new ExportCall(context, response), *request, &CoordinatorService::ExportStart);
}

// On a worker: the request's own faults first, then the take's info from
// its shard (GetMotion's fetch), whose answer hands the export to a worker.
void CoordinatorService::ExportStart(ExportCall* call) {
  if (call->request.motion_id().empty()) {
    call->FinishWith(absl::InvalidArgumentError("motion_id is empty"), call->response);
    return;
  }
  if (absl::StatusOr<std::optional<FrameRange>> frames = wire::FramesFromWire(call->request); !frames.ok()) {
    call->FinishWith(WithField("frames", frames.status()), call->response);
    return;
  }
  call->Hold();
  call->Track(StartFetchMotion(call->scope, call->request.motion_id(), [this, call](absl::StatusOr<v1::Motion> motion) {
    workers_->Submit([this, call, motion = std::move(motion)] {
      absl::Status st = motion.status();
      if (st.ok()) {
        st = DoExport(call->scope, ShowsPathsTo(options_.shows_source_paths, *call->context()), call->request, *motion,
                      &call->response);
      }
      StripServerPaths(options_.shows_source_paths, *call->context(), &call->response);
      call->FinishWith(st, call->response);
    });
  }));
  call->Release();
}

absl::Status CoordinatorService::DoExport(const CallScope& scope, bool shows_paths,
                                          const v1::ExportMotionRequest& request, const v1::Motion& stored,
                                          v1::ExportMotionResponse* response) {
  const MotionInfo info = wire::InfoFromWire(stored.info());
  const std::string id = QuoteForError(info.id);
  absl::StatusOr<std::optional<FrameRange>> asked = wire::FramesFromWire(request);  // checked by ExportStart
  absl::StatusOr<FrameRange> frames = ResolveFrameRange(*asked, info.num_frames, absl::StrCat("motion '", id, "'"));
  if (!frames.ok()) return AsBadRequest(frames.status());
  ImportLimits limits;
  limits.stop = &scope.stop;
  absl::StatusOr<Motion> take =
      LoadIndexedTake(info, limits, shows_paths ? SourcePathInErrors::kShown : SourcePathInErrors::kHidden);
  if (!take.ok()) return take.status();
  absl::StatusOr<TakeExport> exported = ExportTakeRange(*take, *frames, request.mirror(), options_.rig_maps);
  if (!exported.ok()) {
    return absl::Status(exported.status().code(), absl::StrCat("motion '", id, "': ", exported.status().message()));
  }
  // Writing is not polled: check the time left before the longest step.
  if (scope.stop.CheckNow()) return scope.stop.StopStatus("exporting the take");
  *response->mutable_info() = stored.info();
  response->mutable_frames()->set_begin(frames->begin);
  response->mutable_frames()->set_end(frames->end);
  response->set_mirrored(request.mirror());
  response->set_bvh(WriteBvh(exported->motion));
  for (std::string& node : exported->joint_nodes) response->add_joint_nodes(std::move(node));
  // Refused here with a message that says what to do, rather than by gRPC's
  // send limit after the work.
  const int64_t limit = int64_t{options_.max_message_mb} << 20;
  if (const int64_t bytes = static_cast<int64_t>(response->ByteSizeLong()); bytes > limit) {
    response->Clear();
    return absl::ResourceExhaustedError(absl::StrCat(
        "the BVH of motion '", id, "' frames ", frames->begin, ":", frames->end, " is ", bytes,
        " bytes, more than the server's largest message of ", options_.max_message_mb,
        " MB (--max-message-mb): export a shorter range"));
  }
  return absl::OkStatus();
}

// ---- GetClusterStatus ----

grpc::ServerUnaryReactor* CoordinatorService::GetClusterStatus(grpc::CallbackServerContext* context,
                                                               const grpc::ByteBuffer* request,
                                                               grpc::ByteBuffer* response) {
  auto* call = new StatusCall(context, response);
  if (absl::Status st = rpc::ParseRequest(*request, &call->request); !st.ok()) {
    call->FinishWith(st, call->response);
    return call;
  }
  call->scope = ScopeOf(context);
  call->Hold();
  call->Track(StartClusterStatus(call->scope, [call](v1::ClusterStatus status) {
    call->response = std::move(status);
    call->FinishWith(absl::OkStatus(), call->response);
  }));
  call->Release();
  return call;
}

bool CoordinatorService::AnyShardServing() {
  CallScope scope = ScopeOf(nullptr);
  const Clock::time_point deadline = Clock::now() + std::min<Clock::duration>(options_.attempt_timeout, std::chrono::seconds(1));
  scope.deadlines = {deadline, deadline};
  struct Wait {
    absl::Notification done;
    v1::ClusterStatus status;
  };
  auto wait = std::make_shared<Wait>();
  StartClusterStatus(scope, [wait](v1::ClusterStatus status) {
    wait->status = std::move(status);
    wait->done.Notify();
  });
  // Every attempt has the deadline above; a second more is only a guard.
  if (!wait->done.WaitForNotificationWithTimeout(absl::FromChrono(deadline - Clock::now()) + absl::Seconds(1))) {
    return false;
  }
  for (const v1::ShardStatus& shard : wait->status.shards()) {
    for (const v1::ReplicaStatus& replica : shard.replicas()) {
      if (replica.serving()) return true;
    }
  }
  return false;
}

std::shared_ptr<FanOut> CoordinatorService::StartClusterStatus(const CallScope& scope,
                                                               std::function<void(v1::ClusterStatus)> done) {
  std::shared_ptr<const ShardPool> pool = scope.pool;
  const int num_shards = pool->num_shards();
  // Every replica on its own, so that each one's state is seen.
  std::vector<std::vector<std::shared_ptr<Replica>>> orders;
  for (int s = 0; s < num_shards; ++s) {
    for (const std::shared_ptr<Replica>& r : pool->replicas(s)) orders.push_back({r});
  }
  const std::string library_id = scope.library->id();
  AcceptFn<v1::ShardInfo> same_cluster = [library_id, num_shards](const Replica& r, const v1::ShardInfo& info) {
    if (info.library_id() != library_id) {
      return absl::FailedPreconditionError(
          absl::StrCat("serves library ", info.library_id(), ", not the coordinator's ", library_id));
    }
    if (info.shard() != r.shard() || info.num_shards() != num_shards) {
      return absl::FailedPreconditionError(absl::StrCat("serves shard ", info.shard(), " of ", info.num_shards(),
                                                        ", but the topology lists it as shard ", r.shard(), " of ",
                                                        num_shards));
    }
    return absl::OkStatus();
  };
  // A short deadline: status is for launchers and people, who want it now.
  const Clock::time_point deadline = std::min(scope.deadlines.shards, Clock::now() + options_.attempt_timeout);
  CallPolicy policy = PolicyUntil(deadline);
  policy.hedge.enabled = false;  // one replica per call anyway
  return StartCallsWithFailover<v1::ShardInfoRequest, v1::ShardInfo>(
      orders, std::make_shared<v1::ShardInfoRequest>(), &StartGetInfo, policy, same_cluster,
      [pool, library_id, done = std::move(done)](std::vector<CallResult<v1::ShardInfo>> results) {
        const int num_shards = pool->num_shards();
        v1::ClusterStatus status;
        v1::ClusterStatus* response = &status;
        response->set_library_id(library_id);
        response->set_num_shards(num_shards);
        for (int n = 0; n < kNumBodyNodes; ++n) response->add_nodes(std::string(NodeName(NodeAt(n))));
        bool healthy = true;
        int motions = 0;
        size_t next = 0;
        for (int s = 0; s < num_shards; ++s) {
          v1::ShardStatus* shard = response->add_shards();
          shard->set_shard(s);
          bool counted = false;
          for (const std::shared_ptr<Replica>& r : pool->replicas(s)) {
            const CallResult<v1::ShardInfo>& result = results[next++];
            v1::ReplicaStatus* replica = shard->add_replicas();
            replica->set_address(r->address());
            replica->set_serving(result.status.ok());
            if (result.status.ok()) {
              replica->set_num_motions(result.response.num_motions());
              replica->set_generation(result.response.generation());
              if (result.response.generation() > response->generation()) {
                response->set_generation(result.response.generation());
                *response->mutable_drift() = result.response.drift();
              }
              if (!counted) motions += result.response.num_motions();
              counted = true;
            } else {
              const absl::Status& why = result.last_attempt.ok() ? result.status : result.last_attempt;
              replica->set_error(absl::StrCat(absl::StatusCodeToString(why.code()), ": ", why.message()));
            }
          }
          healthy = healthy && counted;
        }
        response->set_num_motions(motions);
        response->set_healthy(healthy);
        done(std::move(status));
      });
}

// ---- AddMotions, RemoveMotions ----

absl::Status CoordinatorService::CheckWritable(const CallScope& scope) const {
  if (options_.writer == nullptr) {
    return absl::FailedPreconditionError(
        "this coordinator serves reads only; send adds to the writer (started with --writer)");
  }
  // The wait for a worker counts against the deadline; the commit, once
  // started, is not cancelled (a durable commit is kept whatever the caller does).
  if (scope.stop.CheckNow()) return scope.stop.StopStatus("waiting to be committed");
  return absl::OkStatus();
}

grpc::ServerUnaryReactor* CoordinatorService::AddMotions(grpc::CallbackServerContext* context,
                                                         const grpc::ByteBuffer* request, grpc::ByteBuffer* response) {
  auto* call = new AddCall(context, response);
  if (options_.writer != nullptr) {
    // The parsed takes hold about the upload's bytes again, the decoded motions more: twice the message.
    absl::StatusOr<rpc::AdmissionBudget::Ticket> ticket = admission_.Reserve(2 * static_cast<int64_t>(request->Length()));
    if (!ticket.ok()) {
      observer_->OnRefused("inflight");
      call->FinishWith(ticket.status(), call->response);
      return call;
    }
    call->ticket = *std::move(ticket);
  }
  return Begin(call, *request, &CoordinatorService::AddStart);
}

template <typename Call>
absl::Status CoordinatorService::QueueCommit(Call* call, void (CoordinatorService::*commit)(Call*)) {
  if (ingest_workers_->TrySubmit([this, call, commit] { (this->*commit)(call); })) return absl::OkStatus();
  observer_->OnRefused("writer_busy");
  return absl::ResourceExhaustedError(
      absl::StrCat("the writer is busy: ", kMaxQueuedCommits, " batches wait to be committed already; retry later"));
}

// On a worker, parsed: checked, then queued for the ingestion thread.
void CoordinatorService::AddStart(AddCall* call) {
  absl::Status st = CheckWritable(call->scope);
  if (st.ok() && call->request.takes_size() == 0) {
    st = absl::InvalidArgumentError("takes: empty; give at least one take to add");
  }
  if (st.ok()) st = QueueCommit(call, &CoordinatorService::AddCommit);
  if (!st.ok()) {
    call->ticket.reset();  // before the call finishes: it may be gone once it has
    call->FinishWith(st, call->response);
  }
}

// On the ingestion thread: one commit.
void CoordinatorService::AddCommit(AddCall* call) {
  if (absl::Status st = CheckWritable(call->scope); !st.ok()) {  // the deadline, after the queue
    call->ticket.reset();
    call->FinishWith(st, call->response);
    return;
  }
  std::vector<NewTake> takes;
  takes.reserve(call->request.takes_size());
  for (const v1::AddedTake& take : call->request.takes()) takes.push_back(wire::TakeFromWire(take));
  call->request.Clear();  // the bytes now live in `takes` only
  absl::StatusOr<CommitResult> commit = options_.writer->Add(std::move(takes));
  call->ticket.reset();
  if (commit.ok()) {
    wire::ToWire(*commit, &call->response);
    if (options_.after_commit) options_.after_commit();
  }
  call->FinishWith(commit.status(), call->response);
}

grpc::ServerUnaryReactor* CoordinatorService::RemoveMotions(grpc::CallbackServerContext* context,
                                                            const grpc::ByteBuffer* request,
                                                            grpc::ByteBuffer* response) {
  return Begin(new RemoveCall(context, response), *request, &CoordinatorService::RemoveStart);
}

void CoordinatorService::RemoveStart(RemoveCall* call) {
  absl::Status st = CheckWritable(call->scope);
  if (st.ok() && call->request.ids_size() == 0) {
    st = absl::InvalidArgumentError("ids: empty; give at least one take id to remove");
  }
  if (st.ok()) st = QueueCommit(call, &CoordinatorService::RemoveCommit);
  if (!st.ok()) call->FinishWith(st, call->response);
}

void CoordinatorService::RemoveCommit(RemoveCall* call) {
  if (absl::Status st = CheckWritable(call->scope); !st.ok()) {
    call->FinishWith(st, call->response);
    return;
  }
  const std::vector<std::string> ids(call->request.ids().begin(), call->request.ids().end());
  absl::StatusOr<CommitResult> commit = options_.writer->Remove(ids);
  if (commit.ok()) {
    wire::ToWire(*commit, &call->response);
    if (options_.after_commit) options_.after_commit();
  }
  call->FinishWith(commit.status(), call->response);
}

// ---- Reindex ----

grpc::ServerUnaryReactor* CoordinatorService::Reindex(grpc::CallbackServerContext* context,
                                                      const grpc::ByteBuffer* request, grpc::ByteBuffer* response) {
  return Begin(new ReindexCall(context, response), *request, &CoordinatorService::ReindexStart);
}

void CoordinatorService::ReindexStart(ReindexCall* call) {
  absl::Status st = CheckWritable(call->scope);
  if (st.ok() && reindexing_.exchange(true)) {
    st = absl::FailedPreconditionError("a reindex is already running; its result will be the index's next library");
  }
  if (!st.ok()) {
    call->FinishWith(st, call->response);
    return;
  }
  if (!reindex_worker_->TrySubmit([this, call] { ReindexRun(call); })) {
    reindexing_ = false;
    call->FinishWith(absl::FailedPreconditionError("a reindex is already running"), call->response);
  }
}

// On the reindex thread; not cancelled once started (the commit is kept
// whatever the caller does).
void CoordinatorService::ReindexRun(ReindexCall* call) {
  absl::StatusOr<ReindexResult> reindex = options_.writer->Reindex();
  if (reindex.ok()) {
    // The shards load the generation on their next refresh, or at once
    // when a call names its library (shard/shard_service.cc).
    SetLibrary(options_.writer->library());
    wire::ToWire(*reindex, &call->response);
    absl::FPrintF(stderr, "motionsearch-coordinator: reindexed %d takes into library %s (generation %d) in %.1f s\n",
                  reindex->takes, reindex->library_id, reindex->generation, reindex->seconds);
    if (options_.after_commit) options_.after_commit();
  }
  reindexing_ = false;
  call->FinishWith(reindex.status(), call->response);
}

}  // namespace motionsearch::coordinator
