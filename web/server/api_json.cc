#include "web/server/api_json.h"

#include <cmath>
#include <limits>
#include <set>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/body/hierarchy.h"
#include "common/search/match_defaults.h"
#include "common/search/weights.h"
#include "common/util/quote.h"
#include "proto/wire.h"

namespace motionsearch::web {
namespace {

using nlohmann::json;

constexpr const char* kPresets[] = {"upper-body", "lower-body", "arms", "legs"};

// JSON's name for a value's type, for messages: "expected a number, found a string".
std::string TypeOf(const json& v) { return v.type_name(); }

absl::Status Bad(absl::string_view field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

absl::Status Expected(absl::string_view field, absl::string_view expected, const json& found) {
  return Bad(field, absl::StrCat("expected ", expected, ", found ", TypeOf(found), found.is_primitive() ? " " : "",
                                 found.is_primitive() ? QuoteForError(found.dump()) : ""));
}

absl::Status OnlyKeys(const json& object, absl::string_view field, const std::set<std::string>& allowed) {
  for (const auto& [key, value] : object.items()) {
    if (allowed.count(key) == 0) {
      return Bad(field.empty() ? "body" : field,
                 absl::StrCat("unknown field '", QuoteForError(key), "' (expected ", absl::StrJoin(allowed, ", "), ")"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<int> IntIn(const json& v, absl::string_view field, int64_t lo, int64_t hi) {
  if (!v.is_number_integer()) return Expected(field, absl::StrCat("a whole number from ", lo, " to ", hi), v);
  const int64_t n = v.get<int64_t>();
  if (n < lo || n > hi) return Bad(field, absl::StrCat("expected a whole number from ", lo, " to ", hi, ", found ", n));
  return static_cast<int>(n);
}

absl::StatusOr<bool> Bool(const json& v, absl::string_view field) {
  if (!v.is_boolean()) return Expected(field, "true or false", v);
  return v.get<bool>();
}

absl::StatusOr<std::string> String(const json& v, absl::string_view field) {
  if (!v.is_string()) return Expected(field, "a string", v);
  return v.get<std::string>();
}

// [a, b]: whole numbers from 0, either null for "from the start" / "to the end".
absl::Status FramesFromJson(const json& v, absl::string_view field, v1::FrameRange* out) {
  if (!v.is_array() || v.size() != 2) return Expected(field, "[begin, end]", v);
  int bounds[2] = {0, 0};
  for (int i = 0; i < 2; ++i) {
    if (v[i].is_null()) continue;
    absl::StatusOr<int> n = IntIn(v[i], absl::StrCat(field, "[", i, "]"), 0, std::numeric_limits<int32_t>::max());
    if (!n.ok()) return n.status();
    bounds[i] = *n;
  }
  if (bounds[1] != 0 && bounds[1] <= bounds[0]) {
    return Bad(field, absl::StrCat("expected begin < end, found [", bounds[0], ", ", bounds[1], "]"));
  }
  out->set_begin(bounds[0]);
  out->set_end(bounds[1]);
  return absl::OkStatus();
}

absl::Status SourceFromJson(const json& v, absl::string_view field, const FindUploadFn& find_upload,
                            v1::MotionSource* out) {
  if (!v.is_object()) return Expected(field, "an object with motion_id or upload_id", v);
  if (absl::Status st = OnlyKeys(v, field, {"motion_id", "upload_id", "frames"}); !st.ok()) return st;
  if (v.contains("motion_id") == v.contains("upload_id")) {
    return Bad(field, "expected exactly one of motion_id and upload_id");
  }
  if (v.contains("motion_id")) {
    absl::StatusOr<std::string> id = String(v["motion_id"], absl::StrCat(field, ".motion_id"));
    if (!id.ok()) return id.status();
    out->set_motion_id(*id);
  } else {
    absl::StatusOr<std::string> id = String(v["upload_id"], absl::StrCat(field, ".upload_id"));
    if (!id.ok()) return id.status();
    std::shared_ptr<const Upload> upload = find_upload(*id);
    if (upload == nullptr) {
      return absl::NotFoundError(absl::StrCat("no upload '", QuoteForError(*id),
                                              "': uploads are kept for a while only (the most recent 16); upload the file again"));
    }
    v1::MotionFile* file = out->mutable_file();
    file->set_name(upload->name);
    file->set_content(upload->content);
    file->set_asf_content(upload->asf_content);
  }
  if (v.contains("frames")) return FramesFromJson(v["frames"], absl::StrCat(field, ".frames"), out->mutable_frames());
  return absl::OkStatus();
}

json Range(const v1::FrameRange& r) { return json::array({r.begin(), r.end()}); }

}  // namespace

int HttpStatusFor(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kOutOfRange:
      return 400;
    case absl::StatusCode::kNotFound:
      return 404;
    case absl::StatusCode::kFailedPrecondition:
      return 409;
    case absl::StatusCode::kResourceExhausted:
      return 429;
    case absl::StatusCode::kUnauthenticated:
    case absl::StatusCode::kPermissionDenied:
      return 502;
    case absl::StatusCode::kUnavailable:
      return 503;
    case absl::StatusCode::kDeadlineExceeded:
      return 504;
    default:
      return 500;
  }
}

json ErrorJson(absl::string_view status, absl::string_view message) {
  return {{"error", {{"status", std::string(status)}, {"message", std::string(message)}}}};
}

json ErrorJson(const absl::Status& st) { return ErrorJson(absl::StatusCodeToString(st.code()), st.message()); }

absl::StatusOr<v1::FrameRange> ParseFramesParam(absl::string_view param, absl::string_view text) {
  const size_t colon = text.find(':');
  const auto bad = [&] {
    return absl::InvalidArgumentError(absl::StrCat(param, ": expected A:B (frames from A to before B; either may be left out), found '",
                                                   QuoteForError(text), "'"));
  };
  if (colon == absl::string_view::npos) return bad();
  v1::FrameRange range;
  int32_t bounds[2] = {0, 0};
  const absl::string_view parts[2] = {text.substr(0, colon), text.substr(colon + 1)};
  for (int i = 0; i < 2; ++i) {
    if (parts[i].empty()) continue;
    if (!absl::SimpleAtoi(parts[i], &bounds[i]) || bounds[i] < 0 || parts[i][0] == '+') return bad();
  }
  if (!parts[1].empty() && bounds[1] <= bounds[0]) {
    return absl::InvalidArgumentError(absl::StrCat(param, ": expected A < B, found ", bounds[0], ":", bounds[1]));
  }
  range.set_begin(bounds[0]);
  range.set_end(bounds[1]);
  return range;
}

absl::StatusOr<bool> ParseBoolParam(absl::string_view param, const std::optional<std::string>& text) {
  if (!text || *text == "0" || *text == "false") return false;
  if (*text == "1" || *text == "true") return true;
  return absl::InvalidArgumentError(
      absl::StrCat(param, ": expected 1, true, 0 or false, found '", QuoteForError(*text), "'"));
}

absl::StatusOr<v1::SearchRequest> SearchRequestFromJson(const json& body, const FindUploadFn& find_upload) {
  if (!body.is_object()) return Expected("body", "a JSON object", body);
  if (absl::Status st = OnlyKeys(body, "", {"query", "parts", "top_n", "weights", "preset", "mode", "mirror",
                                            "include_self", "no_refine", "exclude_ids", "strict"});
      !st.ok()) {
    return st;
  }
  v1::SearchRequest request;
  if (body.contains("query")) {
    if (absl::Status st = SourceFromJson(body["query"], "query", find_upload, request.mutable_query()); !st.ok()) return st;
  }
  if (body.contains("parts")) {
    const json& parts = body["parts"];
    if (!parts.is_array()) return Expected("parts", "an array of {node, source}", parts);
    for (size_t i = 0; i < parts.size(); ++i) {
      const std::string field = absl::StrCat("parts[", i, "]");
      const json& p = parts[i];
      if (!p.is_object()) return Expected(field, "an object {node, source}", p);
      if (absl::Status st = OnlyKeys(p, field, {"node", "source"}); !st.ok()) return st;
      if (!p.contains("node") || !p.contains("source")) return Bad(field, "expected both node and source");
      v1::QueryPart* part = request.add_parts();
      absl::StatusOr<std::string> node = String(p["node"], field + ".node");
      if (!node.ok()) return node.status();
      part->set_node(*node);
      if (absl::Status st = SourceFromJson(p["source"], field + ".source", find_upload, part->mutable_source()); !st.ok()) {
        return st;
      }
    }
  }
  if (body.contains("top_n")) {
    absl::StatusOr<int> n = IntIn(body["top_n"], "top_n", 1, 1000);
    if (!n.ok()) return n.status();
    request.set_top_n(*n);
  }
  if (body.contains("weights")) {
    const json& w = body["weights"];
    if (!w.is_object()) return Expected("weights", "an object of node: weight", w);
    for (const auto& [node, value] : w.items()) {
      if (!value.is_number()) return Expected(absl::StrCat("weights.", node), "a number", value);
      (*request.mutable_weights())[node] = value.get<float>();
    }
  }
  if (body.contains("preset")) {
    absl::StatusOr<std::string> preset = String(body["preset"], "preset");
    if (!preset.ok()) return preset.status();
    request.set_preset(*preset);
  }
  if (body.contains("mode")) {
    absl::StatusOr<std::string> mode = String(body["mode"], "mode");
    if (!mode.ok()) return mode.status();
    if (*mode == "subsequence") {
      request.mutable_match()->set_mode(v1::MATCH_MODE_SUBSEQUENCE);
    } else if (*mode == "whole") {
      request.mutable_match()->set_mode(v1::MATCH_MODE_WHOLE);
    } else {
      return Bad("mode", absl::StrCat("expected \"subsequence\" or \"whole\", found '", QuoteForError(*mode), "'"));
    }
  }
  for (const auto& [name, set] : {std::pair<const char*, void (v1::SearchRequest::*)(bool)>{"mirror", &v1::SearchRequest::set_mirror},
                                  {"include_self", &v1::SearchRequest::set_include_self},
                                  {"no_refine", &v1::SearchRequest::set_no_refine},
                                  {"strict", &v1::SearchRequest::set_strict}}) {
    if (!body.contains(name)) continue;
    absl::StatusOr<bool> b = Bool(body[name], name);
    if (!b.ok()) return b.status();
    (request.*set)(*b);
  }
  if (body.contains("exclude_ids")) {
    const json& ids = body["exclude_ids"];
    if (!ids.is_array()) return Expected("exclude_ids", "an array of take ids", ids);
    for (size_t i = 0; i < ids.size(); ++i) {
      absl::StatusOr<std::string> id = String(ids[i], absl::StrCat("exclude_ids[", i, "]"));
      if (!id.ok()) return id.status();
      request.add_exclude_ids(*id);
    }
  }
  return request;
}

json MotionJson(const v1::MotionInfo& info) {
  return {{"id", info.id()},
          {"fps", info.fps()},
          {"num_frames", info.num_frames()},
          {"duration_s", DurationSeconds(info)},
          {"shard", info.shard()}};
}

json SearchResponseJson(const v1::SearchResponse& response, const FindMotionFn& find_motion, double elapsed_ms) {
  json hits = json::array();
  int rank = 0;
  for (const v1::SearchHit& h : response.hits()) {
    const std::optional<v1::MotionInfo> info = find_motion(h.motion_id());
    hits.push_back({{"rank", ++rank},
                    {"motion_id", h.motion_id()},
                    {"score", h.score()},
                    {"frames", Range(h.frames())},
                    {"query_frames", Range(h.query_frames())},
                    {"node_scores", std::vector<float>(h.node_scores().begin(), h.node_scores().end())},
                    {"shard", h.shard()},
                    {"frame_similarity", h.has_frame_similarity() ? json(h.frame_similarity()) : json(nullptr)},
                    {"mirrored", h.mirrored()},
                    {"fps", info ? json(info->fps()) : json(nullptr)},
                    {"num_frames", info ? json(info->num_frames()) : json(nullptr)}});
  }
  json match = json::object();
  // The constants the coordinator searched with, as it reports them.
  if (absl::StatusOr<MatchParams> m = wire::MatchFromWire(response.match(), MatchParams{}); m.ok()) {
    match = {{"max_tolerance", m->max_tolerance}, {"min_con_num", m->min_con_num}, {"alpha", m->alpha},
             {"mode", std::string(MatchModeName(m->mode))}, {"salience", m->salience}, {"mirror", m->mirror}};
  }
  return {{"hits", std::move(hits)},
          {"shards_total", response.shards_total()},
          {"shards_answered", response.shards_answered()},
          {"partial", response.partial()},
          {"shard_errors", std::vector<std::string>(response.shard_errors().begin(), response.shard_errors().end())},
          {"motions_searched", response.motions_searched()},
          {"library_id", response.library_id()},
          {"match", std::move(match)},
          {"elapsed_ms", elapsed_ms}};
}

json StatusJson(const v1::ClusterStatus& status, absl::string_view mode, absl::string_view target) {
  json nodes = json::array();
  for (int i = 0; i < kNumBodyNodes; ++i) {
    const BodyNode n = NodeAt(i);
    const std::optional<BodyNode> parent = NodeParent(n);
    nodes.push_back({{"name", std::string(NodeName(n))},
                     {"parent", parent ? json(std::string(NodeName(*parent))) : json(nullptr)},
                     {"leaf", IsLeaf(n)}});
  }
  json presets = json::object();
  for (const char* name : kPresets) {
    absl::StatusOr<NodeWeights> weights = WeightsPreset(name);
    if (!weights.ok()) continue;  // every name above is one
    json w = json::object();
    for (int i = 0; i < kNumBodyNodes; ++i) w[std::string(NodeName(NodeAt(i)))] = (*weights)[i];
    presets[name] = std::move(w);
  }
  json shards = json::array();
  for (const v1::ShardStatus& s : status.shards()) {
    json replicas = json::array();
    for (const v1::ReplicaStatus& r : s.replicas()) {
      replicas.push_back(
          {{"address", r.address()}, {"serving", r.serving()}, {"error", r.error()}, {"num_motions", r.num_motions()}});
    }
    shards.push_back({{"shard", s.shard()}, {"replicas", std::move(replicas)}});
  }
  return {{"library_id", status.library_id()},
          {"num_shards", status.num_shards()},
          {"num_motions", status.num_motions()},
          {"healthy", status.healthy()},
          {"backend", {{"mode", std::string(mode)}, {"target", std::string(target)}}},
          {"nodes", std::move(nodes)},
          {"presets", std::move(presets)},
          {"shards", std::move(shards)}};
}

}  // namespace motionsearch::web
