// libFuzzer entry for the wire decoders (proto/wire.h) and the coordinator's
// request cost estimate (coordinator/request_cost.h): what arrives over the
// wire must decode to a checked value or an error, never a crash, an
// out-of-bounds read or a runaway allocation. The first byte picks the
// message, the rest is its serialized form (tests/fuzz/make_wire_seeds.sh
// writes real ones as seeds). A decoded value must survive ToWire and back.
#include <cstddef>
#include <cstdint>

#include <google/protobuf/stubs/logging.h>

#include "common/util/quote.h"
#include "coordinator/request_cost.h"
#include "motionsearch/v1/motionsearch.pb.h"
#include "proto/wire.h"

namespace motionsearch {
namespace {

void Check(bool ok) {
  if (!ok) __builtin_trap();
}

void FuzzShardSearchRequest(const v1::ShardSearchRequest& request) {
  absl::StatusOr<EncodedQuery> query = wire::QueryFromWire(request.query());
  if (query.ok()) {
    v1::EncodedQuery again;
    wire::ToWire(*query, &again);
    absl::StatusOr<EncodedQuery> back = wire::QueryFromWire(again);
    Check(back.ok() && back->lists == query->lists && back->features == query->features);
  }
  absl::StatusOr<SearchOptions> options = wire::SearchOptionsFromWire(request);
  if (options.ok()) {
    v1::ShardSearchRequest again;
    wire::ToWire(*options, &again);
    absl::StatusOr<SearchOptions> back = wire::SearchOptionsFromWire(again);
    Check(back.ok() && back->filter.expressions() == options->filter.expressions());
  }
}

void FuzzSearchRequest(const v1::SearchRequest& request) {
  (void)wire::SearchOptionsFromRequest(request, MatchParams());
  (void)wire::FramesFromWire(request.query());
  for (const v1::QueryPart& part : request.parts()) (void)wire::FramesFromWire(part.source());
  // Parses the query files' headers: the coordinator runs it on every Search.
  coordinator::RequestLimits limits;
  (void)coordinator::EstimateRequestCost(request, 30, 4, limits);
}

void FuzzMotion(const v1::Motion& motion) {
  absl::StatusOr<EncodedMotion> m = wire::MotionFromWire(motion);
  if (!m.ok()) return;
  v1::Motion again;
  wire::ToWire(*m, 0, &again);
  absl::StatusOr<EncodedMotion> back = wire::MotionFromWire(again);
  Check(back.ok() && back->lists == m->lists && back->features.codes == m->features.codes);
  // Metadata a client sends to be stored: checked, and it survives the trip.
  absl::StatusOr<MotionMetadata> metadata = wire::MetadataFromWire(motion.info().metadata());
  if (metadata.ok()) {
    Check(back->info.metadata == *metadata);
    // A filter on any field holds or not; it never crashes.
    absl::StatusOr<MotionFilter> filter = ParseFilter(metadata->tags);
    if (filter.ok()) (void)filter->Matches(back->info);
  }
}

void FuzzHit(const v1::SearchHit& hit) {
  absl::StatusOr<SearchHit> h = wire::HitFromWire(hit);
  if (!h.ok()) return;
  v1::SearchHit again;
  wire::ToWire(*h, &again);
  Check(wire::HitFromWire(again).ok());
}

// What the coordinator checks of an ExportMotion request before any work.
void FuzzExportRequest(const v1::ExportMotionRequest& request) {
  absl::StatusOr<std::optional<FrameRange>> frames = wire::FramesFromWire(request);
  if (!frames.ok()) return;
  absl::StatusOr<FrameRange> resolved = ResolveFrameRange(*frames, 471, "motion");
  if (resolved.ok()) Check(resolved->begin >= 0 && resolved->begin < resolved->end && resolved->end <= 471);
}

void FuzzMatch(const v1::MatchParams& match) { (void)wire::MatchFromWire(match, MatchParams()); }

// An error message made of client bytes stays within its bounds.
void FuzzErrorText(absl::string_view bytes) {
  Check(QuoteForError(bytes).size() <= kMaxQuotedBytes * 4 + 40);
  const grpc::Status st = wire::ToGrpcStatus(absl::InvalidArgumentError(bytes));
  Check(st.error_message().size() <= kMaxErrorMessageBytes);
}

}  // namespace
}  // namespace motionsearch

// Protobuf logs a line for every string field of invalid UTF-8 it parses;
// the fuzzer makes millions of them.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace motionsearch;
  if (size == 0) return 0;
  const int kind = data[0] % 7;
  const char* bytes = reinterpret_cast<const char*>(data + 1);
  const int n = static_cast<int>(size - 1);
  switch (kind) {
    case 0: {
      v1::ShardSearchRequest m;
      if (m.ParseFromArray(bytes, n)) FuzzShardSearchRequest(m);
      break;
    }
    case 1: {
      v1::SearchRequest m;
      if (m.ParseFromArray(bytes, n)) FuzzSearchRequest(m);
      break;
    }
    case 2: {
      v1::Motion m;
      if (m.ParseFromArray(bytes, n)) FuzzMotion(m);
      break;
    }
    case 3: {
      v1::SearchHit m;
      if (m.ParseFromArray(bytes, n)) FuzzHit(m);
      break;
    }
    case 4: {
      v1::MatchParams m;
      if (m.ParseFromArray(bytes, n)) FuzzMatch(m);
      break;
    }
    case 5:
      FuzzErrorText(absl::string_view(bytes, static_cast<size_t>(n)));
      break;
    case 6: {
      v1::ExportMotionRequest m;
      if (m.ParseFromArray(bytes, n)) FuzzExportRequest(m);
      break;
    }
  }
  return 0;
}
