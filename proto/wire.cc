#include "proto/wire.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/search/match_defaults.h"
#include "common/util/quote.h"

namespace motionsearch::wire {
namespace {

absl::Status CheckUnitInterval(float value, absl::string_view field) {
  if (value >= 0 && value <= 1) return absl::OkStatus();  // false for NaN
  return absl::InvalidArgumentError(absl::StrCat(field, " must be from 0 to 1, found ", value));
}

// Per-node repeated fields must have one entry per body node.
absl::Status CheckNodeCount(int count, absl::string_view field) {
  if (count == kNumBodyNodes) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat(field, " must have ", kNumBodyNodes, " entries, one per body node, found ", count));
}

absl::Status CheckTopN(int top_n) {
  if (top_n >= 1 && top_n <= kMaxTopN) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat("top_n must be from 1 to ", kMaxTopN, ", found ", top_n));
}

void ListToWire(const std::vector<PatternEntry>& list, v1::PatternList* out) {
  out->mutable_entries()->Reserve(static_cast<int>(list.size()));
  for (const PatternEntry& e : list) {
    v1::PatternEntry* w = out->add_entries();
    w->set_pattern(e.pattern);
    w->set_begin(e.begin);
    w->set_end(e.end);
  }
}

void FeaturesToWire(const FrameFeatures& features, v1::FrameFeatures* out) {
  out->set_fps(features.fps);
  out->set_dims(features.dims);
  out->set_codes(reinterpret_cast<const char*>(features.codes.data()), features.codes.size());
}

// Sizes only: the library's layout and rate are CheckEncodedQuery's and the
// stored take's row count CheckMotionPatterns's.
absl::StatusOr<FrameFeatures> FeaturesFromWire(const v1::FrameFeatures& features, absl::string_view field) {
  const int dims = features.dims();
  const size_t size = features.codes().size();
  if (dims < 0 || dims > kMaxFeatureDims) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ".dims must be from 0 to ", kMaxFeatureDims, ", found ", dims));
  }
  if (dims == 0 ? size != 0 : size % dims != 0) {
    return absl::InvalidArgumentError(absl::StrCat(field, ".codes holds ", size, " bytes, not a whole number of frames of ",
                                                   dims, " values"));
  }
  if (size != 0 && !(std::isfinite(features.fps()) && features.fps() > 0)) {
    return absl::InvalidArgumentError(absl::StrCat(field, ".fps must be a positive rate, found ", features.fps()));
  }
  FrameFeatures out;
  out.fps = features.fps();
  out.dims = dims;
  out.codes.assign(features.codes().begin(), features.codes().end());
  return out;
}

}  // namespace

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  // Capped: gRPC sends the message as trailing metadata, and a message past
  // its metadata limit (about 8 KB) would reach the caller as a misleading
  // RESOURCE_EXHAUSTED instead of the real code.
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), CapErrorMessage(status.message()));
}

absl::Status FromGrpcStatus(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  const int code = static_cast<int>(status.error_code());
  // Codes are 1..16 in both; anything else a peer invents is Unknown.
  const absl::StatusCode absl_code = code >= 1 && code <= 16 ? static_cast<absl::StatusCode>(code)
                                                             : absl::StatusCode::kUnknown;
  return absl::Status(absl_code, status.error_message());
}

void FramesToWire(const std::optional<FrameRange>& range, v1::MotionSource* out) {
  if (!range) {
    out->clear_frames();
    return;
  }
  out->mutable_frames()->set_begin(range->begin);
  out->mutable_frames()->set_end(range->end < 0 ? 0 : range->end);
}

namespace {

absl::StatusOr<std::optional<FrameRange>> RangeFromWire(const v1::FrameRange& f) {
  if (f.begin() < 0 || f.end() < 0 || (f.end() != 0 && f.end() <= f.begin())) {
    return absl::InvalidArgumentError(absl::StrCat("frames ", f.begin(), ":", f.end(),
                                                   " is not a range: expected 0 <= begin < end, or end 0 for the "
                                                   "take's end"));
  }
  return std::optional<FrameRange>(FrameRange{f.begin(), f.end() == 0 ? -1 : f.end()});
}

}  // namespace

absl::StatusOr<std::optional<FrameRange>> FramesFromWire(const v1::MotionSource& source) {
  if (!source.has_frames()) return std::optional<FrameRange>();
  return RangeFromWire(source.frames());
}

absl::StatusOr<std::optional<FrameRange>> FramesFromWire(const v1::ExportMotionRequest& request) {
  if (!request.has_frames()) return std::optional<FrameRange>();
  return RangeFromWire(request.frames());
}

void ToWire(const SearchHit& hit, v1::SearchHit* out) {
  out->set_motion_id(hit.motion_id);
  out->set_source_path(hit.source_path);
  out->set_score(hit.score);
  out->mutable_frames()->set_begin(hit.frames.begin);
  out->mutable_frames()->set_end(hit.frames.end);
  out->mutable_node_scores()->Assign(hit.node_scores.begin(), hit.node_scores.end());
  out->set_shard(hit.shard);
  out->mutable_query_frames()->set_begin(hit.query_frames.begin);
  out->mutable_query_frames()->set_end(hit.query_frames.end);
  if (hit.frame_similarity) out->set_frame_similarity(*hit.frame_similarity);
  out->set_mirrored(hit.mirrored);
  if (hit.pattern_score) out->set_pattern_score(*hit.pattern_score);
}

absl::StatusOr<SearchHit> HitFromWire(const v1::SearchHit& hit) {
  if (absl::Status st = CheckNodeCount(hit.node_scores_size(), absl::StrCat("node_scores of hit ", hit.motion_id()));
      !st.ok()) {
    return st;
  }
  SearchHit out;
  out.motion_id = hit.motion_id();
  out.source_path = hit.source_path();
  out.score = hit.score();
  out.frames = {hit.frames().begin(), hit.frames().end()};
  std::copy(hit.node_scores().begin(), hit.node_scores().end(), out.node_scores.begin());
  out.shard = hit.shard();
  out.query_frames = {hit.query_frames().begin(), hit.query_frames().end()};
  if (hit.has_frame_similarity()) {
    if (absl::Status st = CheckUnitInterval(hit.frame_similarity(), absl::StrCat("frame_similarity of hit ", hit.motion_id()));
        !st.ok()) {
      return st;
    }
    out.frame_similarity = hit.frame_similarity();
  }
  out.mirrored = hit.mirrored();
  if (hit.has_pattern_score()) {
    // A NaN would leave the merge's ranking undefined.
    if (std::isnan(hit.pattern_score())) {
      return absl::InvalidArgumentError(absl::StrCat("pattern_score of hit ", hit.motion_id(), " is NaN"));
    }
    out.pattern_score = hit.pattern_score();
  }
  return out;
}

void ToWire(const ShardAnswer& part, v1::ShardSearchResponse* out) {
  out->mutable_hits()->Reserve(static_cast<int>(part.hits.size()));
  for (const SearchHit& h : part.hits) ToWire(h, out->add_hits());
  out->mutable_cut()->Reserve(static_cast<int>(part.cut.size()));
  for (const CutCandidate& c : part.cut) {
    v1::CutCandidate* w = out->add_cut();
    w->set_motion_id(c.motion_id);
    w->set_pattern_score(c.pattern_score);
    w->set_mirrored(c.mirrored);
  }
}

absl::StatusOr<ShardAnswer> AnswerFromWire(const v1::ShardSearchResponse& response) {
  ShardAnswer out;
  out.hits.reserve(response.hits_size());
  for (const v1::SearchHit& h : response.hits()) {
    absl::StatusOr<SearchHit> hit = HitFromWire(h);
    if (!hit.ok()) return hit.status();
    out.hits.push_back(*std::move(hit));
  }
  out.cut.reserve(response.cut_size());
  for (const v1::CutCandidate& c : response.cut()) {
    if (std::isnan(c.pattern_score())) {
      return absl::InvalidArgumentError(absl::StrCat("pattern_score of cut candidate ", c.motion_id(), " is NaN"));
    }
    out.cut.push_back({c.motion_id(), c.pattern_score(), c.mirrored()});
  }
  return out;
}

void ToWire(const MotionInfo& info, int shard, v1::MotionInfo* out) {
  out->set_id(info.id);
  out->set_source_path(info.source_path);
  out->set_fps(info.fps);
  out->set_num_frames(info.num_frames);
  out->set_shard(shard);
  ToWire(info.metadata, out->mutable_metadata());
  out->set_duration_seconds(info.duration_seconds());
}

namespace {

MotionMetadata MetadataOf(const v1::MotionMetadata& m) {
  MotionMetadata out;
  out.description = m.description();
  out.category = m.category();
  out.performer = m.performer();
  out.tags.assign(m.tags().begin(), m.tags().end());
  out.attributes.insert(m.attributes().begin(), m.attributes().end());
  return out;
}

}  // namespace

MotionInfo InfoFromWire(const v1::MotionInfo& info) {
  MotionInfo out;
  out.id = info.id();
  out.source_path = info.source_path();
  out.fps = info.fps();
  out.num_frames = info.num_frames();
  out.metadata = MetadataOf(info.metadata());
  return out;
}

void ToWire(const MotionMetadata& metadata, v1::MotionMetadata* out) {
  out->set_description(metadata.description);
  out->set_category(metadata.category);
  out->set_performer(metadata.performer);
  out->mutable_tags()->Assign(metadata.tags.begin(), metadata.tags.end());
  out->mutable_attributes()->clear();
  for (const auto& [key, value] : metadata.attributes) (*out->mutable_attributes())[key] = value;
}

absl::StatusOr<MotionMetadata> MetadataFromWire(const v1::MotionMetadata& metadata) {
  MotionMetadata out = MetadataOf(metadata);
  if (absl::Status st = ValidateMetadata(out); !st.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("metadata: ", st.message()));
  }
  return out;
}

absl::StatusOr<MotionFilter> FilterFromWire(const google::protobuf::RepeatedPtrField<std::string>& where) {
  absl::StatusOr<MotionFilter> filter = ParseFilter(std::vector<std::string>(where.begin(), where.end()));
  if (!filter.ok()) return absl::InvalidArgumentError(absl::StrCat("where: ", filter.status().message()));
  return filter;
}

void ToWire(const EncodedMotion& motion, int shard, v1::Motion* out) {
  ToWire(motion.info, shard, out->mutable_info());
  out->clear_lists();
  for (const std::vector<PatternEntry>& list : motion.lists) ListToWire(list, out->add_lists());
  FeaturesToWire(motion.features, out->mutable_features());
}

absl::StatusOr<EncodedMotion> MotionFromWire(const v1::Motion& motion) {
  if (absl::Status st = CheckNodeCount(motion.lists_size(), absl::StrCat("lists of motion ", motion.info().id()));
      !st.ok()) {
    return st;
  }
  EncodedMotion out;
  out.info = InfoFromWire(motion.info());
  for (int n = 0; n < kNumBodyNodes; ++n) {
    std::vector<PatternEntry>& list = out.lists[n];
    list.reserve(motion.lists(n).entries_size());
    for (const v1::PatternEntry& e : motion.lists(n).entries()) list.push_back({e.pattern(), e.begin(), e.end()});
  }
  absl::StatusOr<FrameFeatures> features =
      FeaturesFromWire(motion.features(), absl::StrCat("features of motion ", motion.info().id()));
  if (!features.ok()) return features.status();
  out.features = *std::move(features);
  return out;
}

void ToWire(const EncodedQuery& query, v1::EncodedQuery* out) {
  out->clear_lists();
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const std::vector<int32_t>& list = query.lists[n];
    const bool framed = query.frames[n].size() == list.size();
    v1::PatternList* w = out->add_lists();
    w->mutable_entries()->Reserve(static_cast<int>(list.size()));
    for (size_t i = 0; i < list.size(); ++i) {
      v1::PatternEntry* e = w->add_entries();
      e->set_pattern(list[i]);
      if (framed) {
        e->set_begin(query.frames[n][i].begin);
        e->set_end(query.frames[n][i].end);
      }
    }
  }
  if (query.features.empty()) {
    out->clear_features();
    out->clear_feature_frames();
    return;
  }
  FeaturesToWire(query.features, out->mutable_features());
  out->mutable_feature_frames()->set_begin(query.feature_frames.begin);
  out->mutable_feature_frames()->set_end(query.feature_frames.end);
}

absl::StatusOr<EncodedQuery> QueryFromWire(const v1::EncodedQuery& query) {
  if (absl::Status st = CheckNodeCount(query.lists_size(), "query lists"); !st.ok()) return st;
  EncodedQuery out;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    out.lists[n].reserve(query.lists(n).entries_size());
    bool framed = true;
    for (const v1::PatternEntry& e : query.lists(n).entries()) {
      out.lists[n].push_back(e.pattern());
      if (e.begin() < 0 || e.end() < e.begin()) {
        return absl::InvalidArgumentError(absl::StrCat("query lists[", n, "]: segment frames ", e.begin(), ":",
                                                       e.end(), " are not a range"));
      }
      framed = framed && e.end() > e.begin();
      out.frames[n].push_back({e.begin(), e.end()});
    }
    if (!framed) out.frames[n].clear();  // unknown frames travel as 0:0
  }
  absl::StatusOr<FrameFeatures> features = FeaturesFromWire(query.features(), "query features");
  if (!features.ok()) return features.status();
  out.features = *std::move(features);
  const v1::FrameRange& f = query.feature_frames();
  if (f.begin() < 0 || f.end() < f.begin()) {
    return absl::InvalidArgumentError(
        absl::StrCat("query feature_frames ", f.begin(), ":", f.end(), " is not a range: expected 0 <= begin <= end"));
  }
  out.feature_frames = {f.begin(), f.end()};
  return out;
}

v1::MatchMode ModeToWire(MatchMode mode) {
  return mode == MatchMode::kWhole ? v1::MATCH_MODE_WHOLE : v1::MATCH_MODE_SUBSEQUENCE;
}

static absl::StatusOr<MatchMode> ModeFromWire(int mode, MatchMode unspecified) {
  switch (mode) {
    case v1::MATCH_MODE_UNSPECIFIED: return unspecified;
    case v1::MATCH_MODE_SUBSEQUENCE: return MatchMode::kSubsequence;
    case v1::MATCH_MODE_WHOLE: return MatchMode::kWhole;
  }
  return absl::InvalidArgumentError(absl::StrCat("mode must be MATCH_MODE_SUBSEQUENCE or MATCH_MODE_WHOLE, found ", mode));
}

void ToWire(const MatchParams& match, v1::MatchParams* out) {
  out->set_max_tolerance(match.max_tolerance);
  out->set_min_con_num(match.min_con_num);
  out->set_alpha(match.alpha);
  out->set_mode(ModeToWire(match.mode));
  out->set_salience(match.salience);
  out->set_mirror(match.mirror);
}

absl::StatusOr<MatchParams> MatchFromWire(const v1::MatchParams& match, const MatchParams& defaults) {
  MatchParams out = defaults;
  if (match.has_max_tolerance()) out.max_tolerance = match.max_tolerance();
  if (match.has_min_con_num()) out.min_con_num = match.min_con_num();
  if (match.has_alpha()) out.alpha = match.alpha();
  absl::StatusOr<MatchMode> mode = ModeFromWire(match.mode(), defaults.mode);
  if (!mode.ok()) return absl::InvalidArgumentError(absl::StrCat("match.", mode.status().message()));
  out.mode = *mode;
  if (match.has_salience()) out.salience = match.salience();
  DropSalienceOutsideSubsequence(match.has_salience(), &out);
  if (absl::Status st = ValidateMatchParams(out); !st.ok()) return absl::InvalidArgumentError(absl::StrCat("match.", st.message()));
  return out;
}

void WeightsToWire(const NodeWeights& weights, google::protobuf::Map<std::string, float>* out) {
  out->clear();
  for (int n = 0; n < kNumBodyNodes; ++n) (*out)[std::string(NodeName(NodeAt(n)))] = weights[n];
}

void ToWire(const SearchOptions& options, v1::ShardSearchRequest* out) {
  out->set_top_n(options.top_n);
  out->mutable_weights()->Assign(options.weights.begin(), options.weights.end());
  out->set_max_tolerance(options.match.max_tolerance);
  out->set_min_con_num(options.match.min_con_num);
  out->set_alpha(options.match.alpha);
  out->set_mode(ModeToWire(options.match.mode));
  out->set_salience(options.match.salience);
  out->mutable_exclude_ids()->Assign(options.exclude_ids.begin(), options.exclude_ids.end());
  out->clear_exclude_regions();
  for (const SearchOptions::ExcludedRegion& r : options.exclude_regions) {
    v1::ExcludedRegion* w = out->add_exclude_regions();
    w->set_motion_id(r.motion_id);
    w->mutable_frames()->set_begin(r.frames.begin);
    w->mutable_frames()->set_end(r.frames.end);
  }
  out->set_refine(options.refine);
  out->mutable_where()->Assign(options.filter.expressions().begin(), options.filter.expressions().end());
  if (options.mirrored_query != nullptr) {
    ToWire(*options.mirrored_query, out->mutable_mirrored());
  } else {
    out->clear_mirrored();
  }
}

absl::StatusOr<SearchOptions> SearchOptionsFromWire(const v1::ShardSearchRequest& request) {
  SearchOptions out;
  if (absl::Status st = CheckTopN(request.top_n()); !st.ok()) return st;
  out.top_n = request.top_n();
  if (request.weights_size() != 0) {
    if (absl::Status st = CheckNodeCount(request.weights_size(), "weights"); !st.ok()) return st;
    for (int n = 0; n < kNumBodyNodes; ++n) {
      const float w = request.weights(n);
      if (!(w >= 0 && w <= kMaxNodeWeight)) {
        return absl::InvalidArgumentError(absl::StrCat("weights[", n, "] (", NodeName(NodeAt(n)), ") must be from 0 to ",
                                                       kMaxNodeWeight, ", found ", w));
      }
      out.weights[n] = w;
    }
  }
  if (absl::Status st = CheckSomeWeight(out.weights); !st.ok()) return st;
  absl::StatusOr<MatchMode> mode = ModeFromWire(request.mode(), MatchMode::kSubsequence);
  if (!mode.ok()) return mode.status();
  out.match = {request.max_tolerance(), request.min_con_num(), request.alpha(), *mode, request.salience()};
  if (absl::Status st = ValidateMatchParams(out.match); !st.ok()) return st;
  out.exclude_ids.assign(request.exclude_ids().begin(), request.exclude_ids().end());
  for (const v1::ExcludedRegion& r : request.exclude_regions()) {
    const v1::FrameRange& f = r.frames();
    if (f.begin() < 0 || f.end() <= f.begin()) {
      return absl::InvalidArgumentError(absl::StrCat("exclude_regions: frames ", f.begin(), ":", f.end(), " of '",
                                                     r.motion_id(), "' are not a range (0 <= begin < end)"));
    }
    out.exclude_regions.push_back({r.motion_id(), {f.begin(), f.end()}});
  }
  out.refine = request.refine();
  absl::StatusOr<MotionFilter> filter = FilterFromWire(request.where());
  if (!filter.ok()) return filter.status();
  out.filter = *std::move(filter);
  if (request.has_mirrored()) {
    absl::StatusOr<EncodedQuery> mirrored = QueryFromWire(request.mirrored());
    if (!mirrored.ok()) return absl::InvalidArgumentError(absl::StrCat("mirrored: ", mirrored.status().message()));
    out.mirrored_query = std::make_shared<const EncodedQuery>(*std::move(mirrored));
    out.match.mirror = true;
  }
  return out;
}

absl::StatusOr<SearchOptions> SearchOptionsFromRequest(const v1::SearchRequest& request,
                                                       const MatchParams& defaults) {
  SearchOptions out;
  if (request.top_n() != 0) {
    if (absl::Status st = CheckTopN(request.top_n()); !st.ok()) return st;
    out.top_n = request.top_n();
  }
  if (!request.preset().empty()) {
    absl::StatusOr<NodeWeights> w = WeightsPreset(request.preset());
    if (!w.ok()) return absl::InvalidArgumentError(absl::StrCat("preset: ", w.status().message()));
    out.weights = *w;
  }
  for (const auto& [node, weight] : request.weights()) {
    if (absl::Status st = SetNodeWeight(node, weight, &out.weights); !st.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("weights: ", st.message()));
    }
  }
  if (absl::Status st = CheckSomeWeight(out.weights); !st.ok()) return st;
  absl::StatusOr<MatchParams> match = MatchFromWire(request.match(), defaults);
  if (!match.ok()) return match.status();
  out.match = *match;
  out.exclude_ids.assign(request.exclude_ids().begin(), request.exclude_ids().end());
  absl::StatusOr<MotionFilter> filter = FilterFromWire(request.where());
  if (!filter.ok()) return filter.status();
  out.filter = *std::move(filter);
  out.refine = !request.no_refine();
  if (request.has_mirror()) out.match.mirror = request.mirror();
  return out;
}

NewTake TakeFromWire(const v1::AddedTake& take) {
  NewTake out;
  out.id = take.id();
  out.file_name = take.file().name();
  out.content = take.file().content();
  out.asf_content = take.file().asf_content();
  out.metadata = MetadataOf(take.metadata());  // the writer validates it, naming the take
  return out;
}

void ToWire(const TakeAdded& added, v1::AddedTakeResult* out) {
  out->set_id(added.id);
  out->set_shard(added.shard);
  out->set_replaced(added.replaced);
  out->set_frames(added.frames);
  out->set_seconds(added.seconds);
  ToWire(added.fit, out->mutable_fit());
}

void ToWire(const DriftStats& fit, v1::LibraryFit* out) {
  out->set_mean_fit(fit.mean_fit());
  out->set_outlier_share(fit.outlier_share());
  out->set_segments(fit.segments);
  out->set_takes(fit.takes);
}

DriftStats DriftFromWire(const v1::LibraryFit& fit) {
  DriftStats d;
  d.takes = fit.takes();
  d.segments = fit.segments();
  d.sum_fit = fit.mean_fit() * fit.segments();
  d.outliers = static_cast<int64_t>(fit.outlier_share() * fit.segments() + 0.5);
  return d;
}

void DriftToWire(const Generation& g, v1::LibraryDrift* out) {
  ToWire(g.library_fit, out->mutable_built());
  ToWire(g.drift, out->mutable_added());
}

void ToWire(const ReindexResult& reindex, v1::ReindexResponse* out) {
  out->set_generation(reindex.generation);
  out->set_old_library_id(reindex.old_library_id);
  out->set_library_id(reindex.library_id);
  out->set_takes(reindex.takes);
  out->set_caught_up(reindex.caught_up);
  ToWire(reindex.fit_before, out->mutable_fit_before());
  ToWire(reindex.fit, out->mutable_fit());
  out->set_seconds(reindex.seconds);
}

void ToWire(const CommitResult& commit, v1::AddMotionsResponse* out) {
  out->set_generation(commit.generation);
  for (const TakeAdded& added : commit.added) ToWire(added, out->add_takes());
}

void ToWire(const CommitResult& commit, v1::RemoveMotionsResponse* out) {
  out->set_generation(commit.generation);
  for (const std::string& id : commit.removed) out->add_removed(id);
}

}  // namespace motionsearch::wire
