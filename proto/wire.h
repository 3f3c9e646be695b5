// Conversions between the engine's types (common/) and the wire protocol's
// messages (motionsearch/v1/motionsearch.proto), and between absl::Status and
// grpc::Status. The one place where they are written, so that the shard, the
// coordinator and the CLI agree on every field.
//
// ToWire never fails. The *FromWire functions check what a peer could get
// wrong — per-node arrays that are not 18 long, ranges and parameters out of
// bounds — and return InvalidArgument naming the field, so nothing that
// arrives over the wire can index out of bounds. Floats are copied as they
// are, so scores survive the wire bit for bit.
// Pure functions; thread-safe.
#ifndef MOTIONSEARCH_PROTO_WIRE_H_
#define MOTIONSEARCH_PROTO_WIRE_H_

#include <optional>
#include <string>

#include <grpcpp/support/status.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/index/encoded_motion.h"
#include "common/search/filter.h"
#include "common/index/index_writer.h"
#include "common/search/query.h"
#include "common/search/scoring.h"
#include "common/search/searcher.h"
#include "common/search/weights.h"
#include "motionsearch/v1/motionsearch.pb.h"

namespace motionsearch::wire {

// The same code and message (absl and gRPC number their codes alike); the
// message cut to kMaxErrorMessageBytes (common/util/quote.h).
grpc::Status ToGrpcStatus(const absl::Status& status);
absl::Status FromGrpcStatus(const grpc::Status& status);

// A query source's frames. Engine ranges use end -1 for "to the end of the
// take" (ParseFrameRange), the wire uses end 0.
void FramesToWire(const std::optional<FrameRange>& range, v1::MotionSource* out);
// nullopt when the source has no `frames`; InvalidArgument for begin < 0 or
// 0 < end <= begin. Ranges past the take's end are left to ResolveFrameRange.
absl::StatusOr<std::optional<FrameRange>> FramesFromWire(const v1::MotionSource& source);
// The same for an export's frames (absent: the whole take).
absl::StatusOr<std::optional<FrameRange>> FramesFromWire(const v1::ExportMotionRequest& request);

void ToWire(const SearchHit& hit, v1::SearchHit* out);
absl::StatusOr<SearchHit> HitFromWire(const v1::SearchHit& hit);
// A shard's part of an answer (ShardAnswer) in its response: hits and cut
// candidates; the rest of the response is the shard service's.
void ToWire(const ShardAnswer& part, v1::ShardSearchResponse* out);
// InvalidArgument naming the hit or candidate that is malformed.
absl::StatusOr<ShardAnswer> AnswerFromWire(const v1::ShardSearchResponse& response);

// MotionInfo carries the take's metadata and duration_seconds() along.
void ToWire(const MotionInfo& info, int shard, v1::MotionInfo* out);
// As sent, unchecked: for showing what a server answered.
MotionInfo InfoFromWire(const v1::MotionInfo& info);

void ToWire(const MotionMetadata& metadata, v1::MotionMetadata* out);
// Checked with ValidateMetadata (InvalidArgument naming the field): for
// metadata a client sends to be stored.
absl::StatusOr<MotionMetadata> MetadataFromWire(const v1::MotionMetadata& metadata);

// Per-frame features travel with a motion and a query: InvalidArgument
// naming the field for dims outside [0, kMaxFeatureDims], codes that are not
// whole frames, a rate that is not positive, or (for a query) feature_frames
// that are no range. Their layout is checked against the library by
// CheckEncodedQuery and CheckMotionPatterns (common/search/query_check.h).
void ToWire(const EncodedMotion& motion, int shard, v1::Motion* out);
absl::StatusOr<EncodedMotion> MotionFromWire(const v1::Motion& motion);

void ToWire(const EncodedQuery& query, v1::EncodedQuery* out);
absl::StatusOr<EncodedQuery> QueryFromWire(const v1::EncodedQuery& query);

v1::MatchMode ModeToWire(MatchMode mode);
void ToWire(const MatchParams& match, v1::MatchParams* out);
// Absent fields (and MATCH_MODE_UNSPECIFIED) keep `defaults`, the index's,
// but for salience, which whole mode turns off unless the request names it
// (and salience true with whole mode is InvalidArgument).
absl::StatusOr<MatchParams> MatchFromWire(const v1::MatchParams& match, const MatchParams& defaults);

// All 18 nodes by name.
void WeightsToWire(const NodeWeights& weights, google::protobuf::Map<std::string, float>* out);

// What a shard needs besides the library id and the query: top_n, the 18
// weights, the match parameters (mode included), the excluded ids and
// regions, whether to refine, the mirrored query when there is one, and the
// filter's expressions (`where`).
void ToWire(const SearchOptions& options, v1::ShardSearchRequest* out);
// Checks top_n in [1, 100000], weights 18 long (or empty: all 1) and each in
// [0, kMaxNodeWeight] and not all 0 (CheckSomeWeight), the match parameters'
// ranges, and parses `where` (ParseFilter's InvalidArgument, prefixed "where: ").
absl::StatusOr<SearchOptions> SearchOptionsFromWire(const v1::ShardSearchRequest& request);

// The options of a public SearchRequest: top_n (0 = 10), the preset, then
// the weights map, the match parameters over `defaults`, exclude_ids, where,
// no_refine and mirror (over the defaults' mirror), as `motionsearch query` reads its flags. The query's own region
// (include_self) is the caller's to add, since only it knows the query.
absl::StatusOr<SearchOptions> SearchOptionsFromRequest(const v1::SearchRequest& request,
                                                       const MatchParams& defaults);

// A request's `where`, parsed: InvalidArgument "where: filter '...': ...".
absl::StatusOr<MotionFilter> FilterFromWire(const google::protobuf::RepeatedPtrField<std::string>& where);
// Ingestion (docs/repository.md). A take of an AddMotionsRequest as the
// writer takes it: id and file bytes as they are (the writer checks them,
// naming the take).
NewTake TakeFromWire(const v1::AddedTake& take);
void ToWire(const TakeAdded& added, v1::AddedTakeResult* out);
void ToWire(const CommitResult& commit, v1::AddMotionsResponse* out);
void ToWire(const CommitResult& commit, v1::RemoveMotionsResponse* out);
void ToWire(const DriftStats& fit, v1::LibraryFit* out);
// The sums back from the mean and share the wire carries.
DriftStats DriftFromWire(const v1::LibraryFit& fit);
// The generation's library fit and drift.
void DriftToWire(const Generation& g, v1::LibraryDrift* out);
void ToWire(const ReindexResult& reindex, v1::ReindexResponse* out);

// The largest top_n on the wire, as for the CLI's --top.
inline constexpr int kMaxTopN = 100000;

}  // namespace motionsearch::wire

#endif  // MOTIONSEARCH_PROTO_WIRE_H_
