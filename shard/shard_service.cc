#include "shard/shard_service.h"

#include <algorithm>
#include <cctype>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/index/manifest.h"
#include "common/index/shard_index.h"
#include "common/search/query_check.h"
#include "common/util/quote.h"
#include "proto/wire.h"

namespace motionsearch::shard {
namespace {

// The most motions one ListMotions call returns.
constexpr int kMaxListLimit = 100000;
// Calls that may wait for a worker; more are refused (RESOURCE_EXHAUSTED).
constexpr int kMaxQueuedCalls = 256;

}  // namespace

absl::StatusOr<LoadedShard> LoadShardFromIndex(const std::string& dir, int shard) {
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir, shard);
  if (!index.ok()) return index.status();
  return LoadedShard{*std::move(index)};
}

absl::StatusOr<int> ShardFromHostname(const std::string& hostname, int num_shards) {
  size_t digits = hostname.size();
  while (digits > 0 && std::isdigit(static_cast<unsigned char>(hostname[digits - 1]))) --digits;
  int64_t ordinal = 0;
  if (digits == hostname.size() || num_shards < 1 || !absl::SimpleAtoi(hostname.substr(digits), &ordinal)) {
    return absl::InvalidArgumentError(absl::StrCat("--shard-from-hostname: expected a host name ending in a number "
                                                   "(a StatefulSet pod such as motionsearch-shard-3), found '",
                                                   hostname, "'"));
  }
  return static_cast<int>(ordinal % num_shards);
}


template <typename Request, typename Response>
grpc::ServerUnaryReactor* ShardService::Serve(grpc::CallbackServerContext* context,
                                                  const grpc::ByteBuffer* raw_request, grpc::ByteBuffer* raw_response,
                                                  grpc::Status (ShardService::*body)(grpc::ServerContextBase*,
                                                                                         const Request*, Response*),
                                                  bool inline_body) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto request = std::make_shared<Request>();
  if (absl::Status st = rpc::ParseRequest(*raw_request, request.get()); !st.ok()) {
    reactor->Finish(wire::ToGrpcStatus(st));
    return reactor;
  }
  auto run = [this, context, reactor, request, raw_response, body] {
    Response response;
    grpc::Status st = (this->*body)(context, request.get(), &response);
    if (st.ok()) st = wire::ToGrpcStatus(rpc::SerializeResponse(response, raw_response));
    reactor->Finish(st);
  };
  if (inline_body) {
    run();
  } else if (!workers_.TrySubmit(run)) {
    reactor->Finish(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                 absl::StrCat("shard ", shard_number_, " is busy: its ", workers_.threads(),
                                              " workers and the ", kMaxQueuedCalls,
                                              " places in their queue are all taken")));
  }
  return reactor;
}

grpc::ServerUnaryReactor* ShardService::Search(grpc::CallbackServerContext* context,
                                                   const grpc::ByteBuffer* request, grpc::ByteBuffer* response) {
  return Serve(context, request, response, &ShardService::DoSearch);
}

grpc::ServerUnaryReactor* ShardService::GetMotion(grpc::CallbackServerContext* context,
                                                      const grpc::ByteBuffer* request, grpc::ByteBuffer* response) {
  return Serve(context, request, response, &ShardService::DoGetMotion);
}

grpc::ServerUnaryReactor* ShardService::ListMotions(grpc::CallbackServerContext* context,
                                                        const grpc::ByteBuffer* request, grpc::ByteBuffer* response) {
  return Serve(context, request, response, &ShardService::DoListMotions);
}

// Cheap, and what readiness and status ask: answered at once, never queued.
grpc::ServerUnaryReactor* ShardService::GetInfo(grpc::CallbackServerContext* context,
                                                    const grpc::ByteBuffer* request, grpc::ByteBuffer* response) {
  return Serve(context, request, response, &ShardService::DoGetInfo, /*inline_body=*/true);
}
int64_t EstimateShardSearchBytes(const v1::ShardSearchRequest& request, const PatternLibrary& library,
                                 int num_motions) {
  int64_t bytes = 0;
  // The query, and its mirror when there is one: each prepared and searched.
  for (const v1::EncodedQuery* query : {&request.query(), &request.mirrored()}) {
    for (int n = 0; n < std::min(query->lists_size(), kNumBodyNodes); ++n) {
      const int64_t length = query->lists(n).entries_size();
      // The table is length x patterns floats; the failure links, rewards and frames a few words per entry.
      bytes += length * library.num_patterns(NodeAt(n)) * 4 + length * 48;
    }
    // Refinement: the codes dequantized to floats, twice over (values and rows at half frames).
    bytes += static_cast<int64_t>(query->features().codes().size()) * 8;
  }
  const int64_t hits = std::max<int64_t>(request.top_n(), kRefineCandidates) * (request.has_mirrored() ? 2 : 1);
  bytes += static_cast<int64_t>(num_motions) * 16 + hits * 512;
  return bytes;
}

// Loading a generation (reading, checking, merging the shard's takes)
// yields to the searches this replica serves: a low-priority thread.
RefreshThread::RefreshThread(LiveIndex* live, std::chrono::milliseconds interval)
    : live_(live), thread_(interval, [this] { RefreshOnce(); }, /*low_priority=*/true) {}

void RefreshThread::RefreshOnce() {
  absl::StatusOr<bool> changed = live_->Refresh();
  const std::shared_ptr<const EmbeddedIndex> now = live_->current();
  if (!changed.ok()) {
    if (now->generation() != failed_after_ || changed.status().message() != failed_message_) {
      failed_after_ = now->generation();
      failed_message_ = std::string(changed.status().message());
      absl::FPrintF(stderr, "motionsearch-shard: refresh failed, generation %d keeps serving: %s\n",
                    now->generation(), changed.status().message());
    }
  } else if (*changed) {
    absl::FPrintF(stderr, "motionsearch-shard: now serving generation %d, %d motions\n", now->generation(),
                  now->num_motions());
  }
}

ShardService::ShardService(LoadedShard shard, ShardServiceOptions options)
    : fixed_(std::move(shard.index)),
      shard_number_(fixed_->shards().front()->shard().shard),
      admission_(options.max_inflight_bytes),
      workers_(rpc::DefaultWorkerCount(), kMaxQueuedCalls) {
  rpc::InstallProtobufLogFilter();
}

ShardService::ShardService(LiveIndex* live, ShardServiceOptions options)
    : live_(live),
      shard_number_(live->current()->shards().front()->shard().shard),
      admission_(options.max_inflight_bytes),
      workers_(rpc::DefaultWorkerCount(), kMaxQueuedCalls) {
  rpc::InstallProtobufLogFilter();
}

std::shared_ptr<const EmbeddedIndex> ShardService::Snapshot() const {
  return live_ != nullptr ? live_->current() : fixed_;
}

absl::StatusOr<std::shared_ptr<const EmbeddedIndex>> ShardService::SnapshotFor(const std::string& requested) const {
  std::shared_ptr<const EmbeddedIndex> snapshot = Snapshot();
  if (requested == snapshot->library().id()) return snapshot;
  if (live_ != nullptr) {
    if (std::shared_ptr<const EmbeddedIndex> before = live_->ForLibrary(requested)) return before;
    // A coordinator that saw a reindex's generation before this shard's
    // refresh did: load it now rather than fail the call.
    // (A call that waited for another's refresh finds it done.)
    if (live_->Refresh().ok()) {
      if (std::shared_ptr<const EmbeddedIndex> after = live_->ForLibrary(requested)) return after;
    }
    snapshot = Snapshot();
  }
  return absl::FailedPreconditionError(absl::StrCat("shard ", shard_number_, " serves library ",
                                                    snapshot->library().id(), ", but the request is for library '",
                                                    QuoteForError(requested), "'"));
}

grpc::Status ShardService::DoSearch(grpc::ServerContextBase* context, const v1::ShardSearchRequest* request,
                                      v1::ShardSearchResponse* response) {
  // A call that waited in the queue past its deadline is not worth scoring.
  if (context->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "the caller gave up before scoring");
  // One snapshot for the whole call: its takes, its count and its generation.
  absl::StatusOr<std::shared_ptr<const EmbeddedIndex>> snapshot = SnapshotFor(request->library_id());
  if (!snapshot.ok()) return wire::ToGrpcStatus(snapshot.status());
  const EmbeddedIndex& index = **snapshot;
  const ShardSearcher& searcher = *index.shards().front();
  absl::StatusOr<EncodedQuery> query = wire::QueryFromWire(request->query());
  if (!query.ok()) return wire::ToGrpcStatus(query.status());
  if (absl::Status st = CheckEncodedQuery(*query, index.library()); !st.ok()) return wire::ToGrpcStatus(st);
  absl::StatusOr<SearchOptions> options = wire::SearchOptionsFromWire(*request);
  if (!options.ok()) return wire::ToGrpcStatus(options.status());
  if (options->mirrored_query != nullptr) {
    if (absl::Status st = CheckEncodedQuery(*options->mirrored_query, index.library()); !st.ok()) {
      return wire::ToGrpcStatus(absl::Status(st.code(), absl::StrCat("mirrored: ", st.message())));
    }
  }
  absl::StatusOr<rpc::AdmissionBudget::Ticket> ticket =
      admission_.Reserve(EstimateShardSearchBytes(*request, index.library(), searcher.num_motions()));
  if (!ticket.ok()) return wire::ToGrpcStatus(ticket.status());

  // Scoring stops at the call's deadline or when the coordinator gives up.
  options->stop = StopToken::ForSystemDeadline(context->deadline(), [context] { return context->IsCancelled(); });
  // The shard's part of the answer (its refined candidates, cut ones too),
  // which the coordinator merges as the embedded engine does.
  const ShardAnswer part = searcher.SearchPart(*query, *options);
  if (options->stop.CheckNow()) return wire::ToGrpcStatus(options->stop.StopStatus("scoring"));
  wire::ToWire(part, response);
  response->set_shard(shard_number_);
  response->set_num_shards(searcher.shard().num_shards);
  response->set_motions_searched(searcher.num_matching(options->filter));
  response->set_generation(index.generation());
  return grpc::Status::OK;
}

grpc::Status ShardService::DoGetMotion(grpc::ServerContextBase*, const v1::ShardGetMotionRequest* request,
                                         v1::Motion* response) {
  absl::StatusOr<std::shared_ptr<const EmbeddedIndex>> snapshot = SnapshotFor(request->library_id());
  if (!snapshot.ok()) return wire::ToGrpcStatus(snapshot.status());
  const ShardSearcher& searcher = *(*snapshot)->shards().front();
  const EncodedMotion* m = searcher.FindMotion(request->id());
  if (m == nullptr) {
    return grpc::Status(grpc::StatusCode::NOT_FOUND,
                        absl::StrCat("no motion '", QuoteForError(request->id()), "' in shard ", shard_number_, " of ",
                                     searcher.shard().num_shards, " (generation ", (*snapshot)->generation(), ")"));
  }
  wire::ToWire(*m, shard_number_, response);
  return grpc::Status::OK;
}

grpc::Status ShardService::DoListMotions(grpc::ServerContextBase*, const v1::ShardListMotionsRequest* request,
                                           v1::ShardListMotionsResponse* response) {
  absl::StatusOr<std::shared_ptr<const EmbeddedIndex>> snapshot = SnapshotFor(request->library_id());
  if (!snapshot.ok()) return wire::ToGrpcStatus(snapshot.status());
  if (request->limit() < 1 || request->limit() > kMaxListLimit) {
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                        absl::StrCat("limit must be from 1 to ", kMaxListLimit, ", found ", request->limit()));
  }
  absl::StatusOr<MotionFilter> filter = wire::FilterFromWire(request->where());
  if (!filter.ok()) return wire::ToGrpcStatus(filter.status());
  // The shard keeps its motions sorted by id.
  const std::vector<EncodedMotion>& motions = (*snapshot)->shards().front()->shard().motions;
  auto it = std::upper_bound(motions.begin(), motions.end(), request->after_id(),
                             [](const std::string& id, const EncodedMotion& m) { return id < m.info.id; });
  for (int n = 0; it != motions.end() && n < request->limit(); ++it) {
    if (!filter->Matches(it->info)) continue;
    wire::ToWire(it->info, shard_number_, response->add_motions());
    ++n;
  }
  return grpc::Status::OK;
}

grpc::Status ShardService::DoGetInfo(grpc::ServerContextBase*, const v1::ShardInfoRequest*, v1::ShardInfo* response) {
  const std::shared_ptr<const EmbeddedIndex> snapshot = Snapshot();
  const ShardSearcher& searcher = *snapshot->shards().front();
  response->set_library_id(snapshot->library().id());
  response->set_shard(shard_number_);
  response->set_num_shards(searcher.shard().num_shards);
  response->set_num_motions(searcher.num_motions());
  response->set_generation(snapshot->generation());
  wire::DriftToWire(snapshot->manifest(), response->mutable_drift());
  return grpc::Status::OK;
}

}  // namespace motionsearch::shard
