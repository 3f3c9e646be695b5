// The JSON of docs/web.md's API, to and from the wire protocol's messages,
// and the HTTP status of each error. Pure functions; thread-safe.
#ifndef MOTIONSEARCH_WEB_SERVER_API_JSON_H_
#define MOTIONSEARCH_WEB_SERVER_API_JSON_H_

#include <functional>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "motionsearch/v1/motionsearch.pb.h"
#include "web/server/motion_list.h"
#include "web/server/uploads.h"

namespace motionsearch::web {

// docs/web.md's table: INVALID_ARGUMENT 400, NOT_FOUND 404, FAILED_PRECONDITION
// 409, RESOURCE_EXHAUSTED 429, UNAUTHENTICATED and PERMISSION_DENIED 502,
// UNAVAILABLE 503, DEADLINE_EXCEEDED 504, anything else 500.
int HttpStatusFor(absl::StatusCode code);

// {"error": {"status": STATUS, "message": MESSAGE}}.
nlohmann::json ErrorJson(absl::string_view status, absl::string_view message);
// The same for `st`, with its code's name ("NOT_FOUND").
nlohmann::json ErrorJson(const absl::Status& st);

// A query string's frame range, "A:B" with either side left out (A: from
// frame A to the end; :B from the start), as the wire's FrameRange (end 0 =
// to the end). InvalidArgument naming `param` for anything else.
absl::StatusOr<v1::FrameRange> ParseFramesParam(absl::string_view param, absl::string_view text);
// "1", "true", "0", "false" (or absent: false).
absl::StatusOr<bool> ParseBoolParam(absl::string_view param, const std::optional<std::string>& text);

// The body of POST /api/search as a SearchRequest; an upload_id is looked up
// with `find_upload` and sent as the upload's bytes. InvalidArgument naming
// the field for a wrong type or an unknown field, NotFound for an upload that
// is not (or no longer) kept.
using FindUploadFn = std::function<std::shared_ptr<const Upload>(const std::string& id)>;
absl::StatusOr<v1::SearchRequest> SearchRequestFromJson(const nlohmann::json& body, const FindUploadFn& find_upload);

// A take's entry: {"id", "fps", "num_frames", "duration_s", "shard"}.
nlohmann::json MotionJson(const v1::MotionInfo& info);

// The answer of POST /api/search; `find_motion` gives a hit's take entry
// (fps and num_frames: null when the list does not hold it).
using FindMotionFn = std::function<std::optional<v1::MotionInfo>(const std::string& id)>;
nlohmann::json SearchResponseJson(const v1::SearchResponse& response, const FindMotionFn& find_motion,
                                  double elapsed_ms);

// GET /api/status: the cluster's status, the 18 nodes with their parents, the presets.
nlohmann::json StatusJson(const v1::ClusterStatus& status, absl::string_view mode, absl::string_view target);

}  // namespace motionsearch::web

#endif  // MOTIONSEARCH_WEB_SERVER_API_JSON_H_
