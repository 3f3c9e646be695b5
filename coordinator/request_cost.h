// What a Search request will cost the coordinator, from what it declares,
// before any of its work is done: for each query file, what its reader would
// build (ImportCost: frames x joints, every joint counted), the take
// resampled to the library's canonical rate and encoded there, and the
// shards' answers of max(top_n, 16) hits each (twice with the mirror: the
// refinement candidates, docs/refinement.md). DoSearch refuses a request above the
// per-request budget or whose query is longer than the frame cap, with
// RESOURCE_EXHAUSTED naming the limit, its flag and the figure, and reserves
// the estimate against the server's in-flight budget (rpc/admission.h).
// docs/limits.md gives the model and its constants.
// Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COORDINATOR_REQUEST_COST_H_
#define MOTIONSEARCH_COORDINATOR_REQUEST_COST_H_

#include <algorithm>
#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "common/body/features.h"
#include "motionsearch/v1/motionsearch.pb.h"

namespace motionsearch::coordinator {

struct RequestLimits {
  int64_t max_request_bytes = int64_t{256} << 20;  // --max-request-mb
  // Of one query (or one part of a hybrid), after resampling to the
  // library's canonical rate: 9000 is 5 minutes at 30 fps.   --max-query-frames
  int64_t max_query_frames = 9000;
};

// Working memory per canonical frame while a query is encoded: the features
// (FeatureColumns floats of the library's kind; joint angles, the larger, are
// assumed), one node's columns and projection at a time, with room to spare.
inline constexpr int64_t kEncodeBytesPerCanonicalFrame = 2048;
static_assert(kEncodeBytesPerCanonicalFrame >=
              2 * sizeof(float) * std::max(FeatureColumns(FeatureKind::kJointAngles),
                                           FeatureColumns(FeatureKind::kBoneDirections)));
// A query of a stored take: its lists and features as fetched from a shard
// (bounded by the message limit; typical takes are far smaller).
inline constexpr int64_t kStoredSourceBytes = int64_t{4} << 20;
// One hit as a shard's answer and in the merge (proto and engine copies).
inline constexpr int64_t kHitBytes = 512;

struct RequestCost {
  int64_t bytes = 0;              // the estimate for the whole request
  int64_t longest_query_frames = 0;  // canonical frames of its longest source
};

// The request's cost with `canonical_fps` (the library's) and `num_shards`
// answering, or: RESOURCE_EXHAUSTED above `limits` ("query file x.bvh:
// 1,600,000 frames x 31 joints would need ~5.1 GB; this server allows 256 MB
// per request (--max-request-mb)"); INVALID_ARGUMENT for a file whose
// declarations are wrong (the reader's own errors), a file with no name or
// no .bvh / .amc / .fbx / .glb / .gltf extension. With `mirror` (mirror search, docs/mirror.md)
// each source is encoded twice: a file's canonical frames count their
// encoding again, a stored take another kStoredSourceBytes for its file.
absl::StatusOr<RequestCost> EstimateRequestCost(const v1::SearchRequest& request, double canonical_fps,
                                                int num_shards, const RequestLimits& limits, bool mirror = false);

// "1.6 GB", "256 MB", "12 KB": for refusals.
std::string HumanBytes(int64_t bytes);

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_REQUEST_COST_H_
