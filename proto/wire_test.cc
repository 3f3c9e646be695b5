#include "proto/wire.h"

#include <bit>
#include <cmath>
#include <functional>
#include <limits>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch::wire {
namespace {

using ::testing::HasSubstr;

// Floats that a text or rounding detour would change.
constexpr float kOddFloats[] = {0.1f, 1.0f / 3.0f, std::numeric_limits<float>::denorm_min(), 0.0f, -0.0f, 123456.789f};

bool SameBits(float a, float b) { return std::bit_cast<uint32_t>(a) == std::bit_cast<uint32_t>(b); }

SearchHit SampleHit() {
  SearchHit h;
  h.motion_id = "walk_01";
  h.source_path = "/data/walk_01.bvh";
  h.score = 1.0f / 3.0f;
  h.frames = {12, 345};
  h.query_frames = {7, 99};
  for (int n = 0; n < kNumBodyNodes; ++n) h.node_scores[n] = kOddFloats[n % std::size(kOddFloats)] * (n + 1);
  h.shard = 3;
  return h;
}

TEST(WireStatusTest, CodesAndMessagesSurviveBothWays) {
  for (int code = 0; code <= 16; ++code) {
    const absl::Status st(static_cast<absl::StatusCode>(code), code == 0 ? "" : "why it failed");
    const grpc::Status g = ToGrpcStatus(st);
    EXPECT_EQ(static_cast<int>(g.error_code()), code);
    EXPECT_EQ(FromGrpcStatus(g), st);
  }
  EXPECT_EQ(ToGrpcStatus(absl::FailedPreconditionError("library a, not b")).error_message(), "library a, not b");
  EXPECT_EQ(FromGrpcStatus(grpc::Status(static_cast<grpc::StatusCode>(99), "odd")).code(), absl::StatusCode::kUnknown);
}

TEST(WireHitTest, RoundTripIsBitExact) {
  const SearchHit h = SampleHit();
  v1::SearchHit w;
  ToWire(h, &w);
  // Through bytes too, as the wire carries it.
  v1::SearchHit parsed;
  ASSERT_TRUE(parsed.ParseFromString(w.SerializeAsString()));
  absl::StatusOr<SearchHit> back = HitFromWire(parsed);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->motion_id, h.motion_id);
  EXPECT_EQ(back->source_path, h.source_path);
  EXPECT_TRUE(SameBits(back->score, h.score));
  EXPECT_EQ(back->frames.begin, 12);
  EXPECT_EQ(back->frames.end, 345);
  EXPECT_EQ(back->query_frames, h.query_frames);
  EXPECT_EQ(back->shard, 3);
  for (int n = 0; n < kNumBodyNodes; ++n) EXPECT_TRUE(SameBits(back->node_scores[n], h.node_scores[n])) << n;
}

TEST(WireHitTest, RejectsAHitWithoutEighteenNodeScores) {
  v1::SearchHit w;
  ToWire(SampleHit(), &w);
  w.mutable_node_scores()->RemoveLast();
  absl::StatusOr<SearchHit> back = HitFromWire(w);
  EXPECT_EQ(back.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(back.status().message(), HasSubstr("node_scores of hit walk_01 must have 18 entries"));
}

TEST(WireMotionTest, RoundTripKeepsEveryListAndTheShard) {
  EncodedMotion m;
  m.info = {"run_02", "takes/run_02.bvh", 119.88, 480};
  for (int n = 0; n < kNumBodyNodes; ++n) {
    for (int i = 0; i <= n % 4; ++i) m.lists[n].push_back({n + i, 10 * i, 10 * i + 10});
  }
  v1::Motion w;
  ToWire(m, 2, &w);
  EXPECT_EQ(w.info().shard(), 2);
  EXPECT_EQ(w.lists_size(), kNumBodyNodes);
  absl::StatusOr<EncodedMotion> back = MotionFromWire(w);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, m);
  w.mutable_lists()->RemoveLast();
  EXPECT_EQ(MotionFromWire(w).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(WireQueryTest, RoundTripAndListCount) {
  EncodedQuery q;
  q.lists[0] = {3, 1, 4};
  q.frames[0] = {{0, 5}, {5, 9}, {9, 20}};
  q.lists[17] = {1, 5};  // frames unknown
  v1::EncodedQuery w;
  ToWire(q, &w);
  absl::StatusOr<EncodedQuery> back = QueryFromWire(w);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(*back, q);
  v1::EncodedQuery reversed = w;
  reversed.mutable_lists(0)->mutable_entries(1)->set_begin(12);
  EXPECT_THAT(QueryFromWire(reversed).status().message(), HasSubstr("segment frames 12:9 are not a range"));
  w.add_lists();
  EXPECT_THAT(QueryFromWire(w).status().message(), HasSubstr("query lists must have 18 entries"));
}

FrameFeatures SampleFeatures(int frames, int dims) {
  FrameFeatures f;
  f.fps = 30;
  f.dims = dims;
  for (int i = 0; i < frames * dims; ++i) f.codes.push_back(static_cast<int8_t>((i * 37) % 255 - 127));
  return f;
}

TEST(WireFeaturesTest, MotionAndQueryCarryTheirFeaturesByteForByte) {
  EncodedMotion m;
  m.info = {"run_02", "takes/run_02.bvh", 120, 41};
  m.features = SampleFeatures(11, 20);
  v1::Motion wm;
  ToWire(m, 0, &wm);
  v1::Motion parsed;
  ASSERT_TRUE(parsed.ParseFromString(wm.SerializeAsString()));
  absl::StatusOr<EncodedMotion> motion = MotionFromWire(parsed);
  ASSERT_TRUE(motion.ok()) << motion.status();
  EXPECT_EQ(motion->features, m.features);

  EncodedQuery q;
  q.features = SampleFeatures(7, 20);
  q.feature_frames = {28, 56};
  v1::EncodedQuery wq;
  ToWire(q, &wq);
  absl::StatusOr<EncodedQuery> query = QueryFromWire(wq);
  ASSERT_TRUE(query.ok()) << query.status();
  EXPECT_EQ(*query, q);
  // No features: nothing on the wire, none back.
  ToWire(EncodedQuery(), &wq);
  EXPECT_FALSE(wq.has_features());
  EXPECT_TRUE(QueryFromWire(wq)->features.empty());
}

TEST(WireFeaturesTest, MalformedFeaturesAreRejectedNamingTheField) {
  EncodedQuery q;
  q.features = SampleFeatures(7, 20);
  q.feature_frames = {0, 7};
  struct Case {
    std::function<void(v1::EncodedQuery*)> damage;
    std::string says;
  };
  const std::vector<Case> cases = {
      {[](v1::EncodedQuery* w) { w->mutable_features()->mutable_codes()->pop_back(); },
       "query features.codes holds 139 bytes, not a whole number of frames of 20 values"},
      {[](v1::EncodedQuery* w) { w->mutable_features()->set_dims(-1); }, "query features.dims must be from 0 to 64"},
      {[](v1::EncodedQuery* w) { w->mutable_features()->set_dims(1000); }, "query features.dims must be from 0 to 64"},
      {[](v1::EncodedQuery* w) { w->mutable_features()->set_dims(0); }, "query features.codes holds 140 bytes"},
      {[](v1::EncodedQuery* w) { w->mutable_features()->set_fps(0); }, "query features.fps must be a positive rate"},
      {[](v1::EncodedQuery* w) { w->mutable_features()->set_fps(NAN); }, "query features.fps must be a positive rate"},
      {[](v1::EncodedQuery* w) { w->mutable_feature_frames()->set_begin(9); }, "query feature_frames 9:7 is not a range"},
  };
  for (const Case& c : cases) {
    v1::EncodedQuery w;
    ToWire(q, &w);
    c.damage(&w);
    const absl::Status st = QueryFromWire(w).status();
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << c.says;
    EXPECT_THAT(st.message(), HasSubstr(c.says));
  }
  v1::Motion wm;
  EncodedMotion m;
  m.info.id = "walk_01";
  m.features = SampleFeatures(3, 4);
  ToWire(m, 0, &wm);
  wm.mutable_features()->set_dims(5);
  EXPECT_THAT(MotionFromWire(wm).status().message(), HasSubstr("features of motion walk_01.codes holds 12 bytes"));
}

TEST(WireHitTest, FrameSimilarityTravelsWhenSetAndIsChecked) {
  SearchHit h = SampleHit();
  v1::SearchHit w;
  ToWire(h, &w);
  EXPECT_FALSE(w.has_frame_similarity());
  EXPECT_FALSE(HitFromWire(w)->frame_similarity.has_value());
  h.frame_similarity = 1.0f / 3.0f;
  ToWire(h, &w);
  absl::StatusOr<SearchHit> back = HitFromWire(w);
  ASSERT_TRUE(back.ok() && back->frame_similarity.has_value());
  EXPECT_TRUE(SameBits(*back->frame_similarity, 1.0f / 3.0f));
  w.set_frame_similarity(1.5f);
  EXPECT_THAT(HitFromWire(w).status().message(), HasSubstr("frame_similarity of hit walk_01 must be from 0 to 1"));
}

TEST(WireHitTest, AShardsPartCarriesPatternScoresAndCutCandidates) {
  ShardAnswer part;
  part.hits.push_back(SampleHit());
  part.hits.back().pattern_score = 2.0f / 3.0f;
  part.hits.push_back(SampleHit());
  part.hits.back().motion_id = "run_02";  // unrefined: no pattern score
  part.cut.push_back({"kick_03", 0.25f, true});
  v1::ShardSearchResponse w;
  ToWire(part, &w);
  v1::ShardSearchResponse parsed;
  ASSERT_TRUE(parsed.ParseFromString(w.SerializeAsString()));
  absl::StatusOr<ShardAnswer> back = AnswerFromWire(parsed);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->hits.size(), 2u);
  ASSERT_TRUE(back->hits[0].pattern_score.has_value());
  EXPECT_TRUE(SameBits(*back->hits[0].pattern_score, 2.0f / 3.0f));
  EXPECT_FALSE(back->hits[1].pattern_score.has_value());
  ASSERT_EQ(back->cut.size(), 1u);
  EXPECT_EQ(back->cut[0].motion_id, "kick_03");
  EXPECT_TRUE(SameBits(back->cut[0].pattern_score, 0.25f));
  EXPECT_TRUE(back->cut[0].mirrored);
  // A NaN would leave the merge's order undefined: refused, naming the take.
  parsed.mutable_cut(0)->set_pattern_score(std::numeric_limits<float>::quiet_NaN());
  EXPECT_THAT(AnswerFromWire(parsed).status().message(), HasSubstr("cut candidate kick_03 is NaN"));
  parsed.mutable_cut(0)->set_pattern_score(0.25f);
  parsed.mutable_hits(0)->set_pattern_score(std::numeric_limits<float>::quiet_NaN());
  EXPECT_THAT(AnswerFromWire(parsed).status().message(), HasSubstr("pattern_score of hit walk_01 is NaN"));
}

TEST(WireOptionsTest, RefineTravelsToTheShardAndNoRefineSwitchesItOff) {
  SearchOptions o;
  v1::ShardSearchRequest w;
  ToWire(o, &w);
  EXPECT_TRUE(SearchOptionsFromWire(w)->refine);
  o.refine = false;
  ToWire(o, &w);
  EXPECT_FALSE(SearchOptionsFromWire(w)->refine);
  v1::SearchRequest request;
  EXPECT_TRUE(SearchOptionsFromRequest(request, MatchParams{})->refine);  // refined unless asked not to
  request.set_no_refine(true);
  EXPECT_FALSE(SearchOptionsFromRequest(request, MatchParams{})->refine);
}

TEST(WireOptionsTest, MirrorTravelsAsTheMirroredQueryAndTheHitsFlag) {
  SearchOptions o;
  v1::ShardSearchRequest w;
  ToWire(o, &w);
  EXPECT_FALSE(w.has_mirrored());
  EXPECT_EQ(SearchOptionsFromWire(w)->mirrored_query, nullptr);
  EncodedQuery mirrored;
  mirrored.lists[NodeIndex(BodyNode::kRightArm)] = {4, 2};
  mirrored.frames[NodeIndex(BodyNode::kRightArm)] = {{0, 10}, {10, 30}};
  o.mirrored_query = std::make_shared<const EncodedQuery>(mirrored);
  ToWire(o, &w);
  absl::StatusOr<SearchOptions> back = SearchOptionsFromWire(w);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_NE(back->mirrored_query, nullptr);
  EXPECT_EQ(back->mirrored_query->lists, mirrored.lists);
  EXPECT_EQ(back->mirrored_query->frames, mirrored.frames);
  EXPECT_TRUE(back->match.mirror);
  // The public request: absent keeps the default, present overrides it.
  v1::SearchRequest request;
  MatchParams defaults;
  defaults.mirror = true;
  EXPECT_TRUE(SearchOptionsFromRequest(request, defaults)->match.mirror);
  request.set_mirror(false);
  EXPECT_FALSE(SearchOptionsFromRequest(request, defaults)->match.mirror);
  SearchHit hit;
  hit.motion_id = "walk_01";
  hit.mirrored = true;
  v1::SearchHit wire_hit;
  ToWire(hit, &wire_hit);
  EXPECT_TRUE(HitFromWire(wire_hit)->mirrored);
}

TEST(WireFramesTest, OpenEndIsZeroOnTheWire) {
  v1::MotionSource s;
  FramesToWire(FrameRange{5, -1}, &s);
  EXPECT_EQ(s.frames().begin(), 5);
  EXPECT_EQ(s.frames().end(), 0);
  absl::StatusOr<std::optional<FrameRange>> back = FramesFromWire(s);
  ASSERT_TRUE(back.ok() && back->has_value());
  EXPECT_EQ((*back)->begin, 5);
  EXPECT_EQ((*back)->end, -1);
  FramesToWire(std::nullopt, &s);
  EXPECT_FALSE(s.has_frames());
  EXPECT_FALSE(FramesFromWire(s)->has_value());
  s.mutable_frames()->set_begin(10);
  s.mutable_frames()->set_end(4);
  EXPECT_EQ(FramesFromWire(s).status().code(), absl::StatusCode::kInvalidArgument);
  s.mutable_frames()->set_begin(-1);
  s.mutable_frames()->set_end(0);
  EXPECT_EQ(FramesFromWire(s).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(WireOptionsTest, ShardRequestRoundTrip) {
  SearchOptions o;
  o.top_n = 25;
  o.weights[4] = 0;
  o.weights[9] = 2.5f;
  o.match = {0.03f, 4, 0.25f, MatchMode::kWhole};
  o.exclude_ids = {"a", "b"};
  o.exclude_regions = {{"c", {10, 20}}};
  v1::ShardSearchRequest w;
  ToWire(o, &w);
  absl::StatusOr<SearchOptions> back = SearchOptionsFromWire(w);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->top_n, 25);
  EXPECT_EQ(back->weights, o.weights);
  EXPECT_EQ(back->match.max_tolerance, 0.03f);
  EXPECT_EQ(back->match.min_con_num, 4);
  EXPECT_EQ(back->match.alpha, 0.25f);
  EXPECT_EQ(back->match.mode, MatchMode::kWhole);
  EXPECT_EQ(back->exclude_ids, o.exclude_ids);
  ASSERT_EQ(back->exclude_regions.size(), 1u);
  EXPECT_EQ(back->exclude_regions[0].motion_id, "c");
  EXPECT_EQ(back->exclude_regions[0].frames, (FrameRange{10, 20}));
}

TEST(WireOptionsTest, ShardRequestChecksEveryBound) {
  v1::ShardSearchRequest good;
  ToWire(SearchOptions(), &good);
  good.clear_weights();  // empty: all 1
  absl::StatusOr<SearchOptions> all_ones = SearchOptionsFromWire(good);
  ASSERT_TRUE(all_ones.ok());
  EXPECT_EQ(all_ones->weights, SearchOptions().weights);

  auto expect_bad = [&](auto mutate, absl::string_view what) {
    v1::ShardSearchRequest r = good;
    mutate(&r);
    absl::StatusOr<SearchOptions> o = SearchOptionsFromWire(r);
    EXPECT_EQ(o.status().code(), absl::StatusCode::kInvalidArgument) << what;
    EXPECT_THAT(o.status().message(), HasSubstr(what));
  };
  expect_bad([](v1::ShardSearchRequest* r) { r->set_top_n(0); }, "top_n");
  expect_bad([](v1::ShardSearchRequest* r) { r->set_top_n(100001); }, "top_n");
  expect_bad([](v1::ShardSearchRequest* r) { r->add_weights(1); }, "weights must have 18 entries");
  expect_bad([](v1::ShardSearchRequest* r) { r->mutable_weights()->Resize(18, -1.0f); }, "weights[0] (whole_body)");
  expect_bad([](v1::ShardSearchRequest* r) { r->mutable_weights()->Resize(18, std::nanf("")); }, "weights[0]");
  expect_bad([](v1::ShardSearchRequest* r) { r->set_min_con_num(0); }, "min_con_num");
  expect_bad([](v1::ShardSearchRequest* r) { r->set_max_tolerance(1.5f); }, "max_tolerance");
  expect_bad([](v1::ShardSearchRequest* r) { r->set_alpha(std::nanf("")); }, "alpha");
  expect_bad([](v1::ShardSearchRequest* r) { r->set_mode(static_cast<v1::MatchMode>(9)); }, "mode must be");
  expect_bad(
      [](v1::ShardSearchRequest* r) {
        v1::ExcludedRegion* e = r->add_exclude_regions();
        e->set_motion_id("x");
        e->mutable_frames()->set_begin(5);
        e->mutable_frames()->set_end(5);
      },
      "exclude_regions: frames 5:5");
}

TEST(WireOptionsTest, PublicRequestAppliesPresetThenWeightsAsTheCliDoes) {
  v1::SearchRequest r;
  // The index's defaults fill every match field the request leaves unset.
  MatchParams index_defaults;
  index_defaults.max_tolerance = 0.125f;
  index_defaults.min_con_num = 3;
  index_defaults.alpha = 0.25f;
  index_defaults.mode = MatchMode::kWhole;
  absl::StatusOr<SearchOptions> defaults = SearchOptionsFromRequest(r, index_defaults);
  ASSERT_TRUE(defaults.ok());
  EXPECT_EQ(defaults->top_n, 10);
  EXPECT_EQ(defaults->weights, SearchOptions().weights);
  EXPECT_EQ(defaults->match.max_tolerance, 0.125f);
  EXPECT_EQ(defaults->match.min_con_num, 3);
  EXPECT_EQ(defaults->match.mode, MatchMode::kWhole);

  r.set_top_n(3);
  r.set_preset("upper-body");
  (*r.mutable_weights())["head"] = 0.5f;
  (*r.mutable_weights())["left_foot"] = 2;
  r.mutable_match()->set_min_con_num(2);
  r.mutable_match()->set_mode(v1::MATCH_MODE_SUBSEQUENCE);
  absl::StatusOr<SearchOptions> o = SearchOptionsFromRequest(r, index_defaults);
  ASSERT_TRUE(o.ok()) << o.status();
  NodeWeights expected = *WeightsPreset("upper-body");
  expected[NodeIndex(BodyNode::kHead)] = 0.5f;
  expected[NodeIndex(BodyNode::kLeftFoot)] = 2;
  EXPECT_EQ(o->weights, expected);
  EXPECT_EQ(o->top_n, 3);
  EXPECT_EQ(o->match.min_con_num, 2);
  EXPECT_EQ(o->match.mode, MatchMode::kSubsequence);
  EXPECT_EQ(o->match.alpha, 0.25f);

  v1::SearchRequest bad = r;
  bad.set_preset("tail");
  EXPECT_THAT(SearchOptionsFromRequest(bad, index_defaults).status().message(), HasSubstr("preset: unknown preset 'tail'"));
  bad = r;
  (*bad.mutable_weights())["elbow"] = 1;
  EXPECT_THAT(SearchOptionsFromRequest(bad, index_defaults).status().message(), HasSubstr("weights: unknown body node 'elbow'"));
  bad = r;
  bad.set_top_n(-4);
  EXPECT_EQ(SearchOptionsFromRequest(bad, index_defaults).status().code(), absl::StatusCode::kInvalidArgument);
  bad = r;
  bad.mutable_match()->set_alpha(2);
  EXPECT_THAT(SearchOptionsFromRequest(bad, index_defaults).status().message(), HasSubstr("match.alpha must be from 0 to 1"));
  bad = r;
  bad.mutable_match()->set_mode(static_cast<v1::MatchMode>(7));
  EXPECT_THAT(SearchOptionsFromRequest(bad, index_defaults).status().message(), HasSubstr("match.mode must be"));
}

TEST(WireOptionsTest, SalienceTravelsToTheShardAndIsRefusedWithWholeMode) {
  SearchOptions o;
  o.match.salience = true;
  v1::ShardSearchRequest w;
  ToWire(o, &w);
  EXPECT_TRUE(w.salience());
  absl::StatusOr<SearchOptions> back = SearchOptionsFromWire(w);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_TRUE(back->match.salience);
  w.set_mode(v1::MATCH_MODE_WHOLE);
  absl::StatusOr<SearchOptions> whole = SearchOptionsFromWire(w);
  EXPECT_EQ(whole.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(whole.status().message(), HasSubstr("salience applies to subsequence mode only"));
}

TEST(WireOptionsTest, PublicRequestSalienceOverridesTheDefaultAndWholeModeDropsAnUnnamedOne) {
  MatchParams index_defaults;
  index_defaults.salience = true;
  v1::SearchRequest r;
  EXPECT_TRUE(SearchOptionsFromRequest(r, index_defaults)->match.salience);
  r.mutable_match()->set_salience(false);
  EXPECT_FALSE(SearchOptionsFromRequest(r, index_defaults)->match.salience);
  // Whole mode without naming salience: the default's is dropped, not refused.
  r.mutable_match()->clear_salience();
  r.mutable_match()->set_mode(v1::MATCH_MODE_WHOLE);
  absl::StatusOr<SearchOptions> whole = SearchOptionsFromRequest(r, index_defaults);
  ASSERT_TRUE(whole.ok()) << whole.status();
  EXPECT_FALSE(whole->match.salience);
  // Named with whole mode: refused.
  r.mutable_match()->set_salience(true);
  EXPECT_THAT(SearchOptionsFromRequest(r, index_defaults).status().message(),
              HasSubstr("match.salience applies to subsequence mode only"));
  // The answer's MatchParams carries it.
  v1::MatchParams answer;
  ToWire(index_defaults, &answer);
  EXPECT_TRUE(answer.has_salience() && answer.salience());
}

TEST(WireOptionsTest, WeightsMapNamesAllEighteenNodes) {
  NodeWeights w = *WeightsPreset("legs");
  v1::SearchRequest r;
  WeightsToWire(w, r.mutable_weights());
  EXPECT_EQ(r.weights_size(), kNumBodyNodes);
  absl::StatusOr<SearchOptions> o = SearchOptionsFromRequest(r, MatchParams{});
  ASSERT_TRUE(o.ok());
  EXPECT_EQ(o->weights, w);
}

TEST(WireTest, MotionInfoCarriesMetadataAndDuration) {
  MotionInfo info;
  info.id = "135_07";
  info.source_path = "cmu/135_07.bvh";
  info.fps = 120;
  info.num_frames = 600;
  info.metadata.description = "kicks";
  info.metadata.category = "kick";
  info.metadata.performer = "135";
  info.metadata.tags = {"martial_arts", "left"};
  info.metadata.attributes = {{"trial", "7"}, {"source_repo", "x@1"}};
  v1::MotionInfo w;
  ToWire(info, 3, &w);
  EXPECT_EQ(w.shard(), 3);
  EXPECT_EQ(w.duration_seconds(), 5.0);
  EXPECT_EQ(w.metadata().attributes().at("trial"), "7");
  EXPECT_EQ(InfoFromWire(w), info);
  absl::StatusOr<MotionMetadata> md = MetadataFromWire(w.metadata());
  ASSERT_TRUE(md.ok()) << md.status();
  EXPECT_EQ(*md, info.metadata);
  (*w.mutable_metadata()->mutable_attributes())["bad key"] = "v";
  EXPECT_THAT(MetadataFromWire(w.metadata()).status().message(), HasSubstr("metadata: attribute key 'bad key'"));
  w.mutable_metadata()->mutable_attributes()->erase("bad key");
  w.mutable_metadata()->set_category(std::string(5000, 'c'));
  EXPECT_EQ(MetadataFromWire(w.metadata()).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(WireTest, WhereTravelsAndIsParsedOnBothSides) {
  SearchOptions o;
  absl::StatusOr<MotionFilter> f = ParseFilter({"category=kick", "duration<5"});
  ASSERT_TRUE(f.ok());
  o.filter = *f;
  v1::ShardSearchRequest r;
  ToWire(o, &r);
  ASSERT_EQ(r.where_size(), 2);
  EXPECT_EQ(r.where(1), "duration<5");
  absl::StatusOr<SearchOptions> back = SearchOptionsFromWire(r);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->filter.expressions(), f->expressions());
  r.add_where("frames>lots");
  EXPECT_THAT(SearchOptionsFromWire(r).status().message(),
              HasSubstr("where: filter 'frames>lots': expected a number after '>'"));

  v1::SearchRequest request;
  request.add_where("tag=a,b");
  absl::StatusOr<SearchOptions> public_options = SearchOptionsFromRequest(request, MatchParams{});
  ASSERT_TRUE(public_options.ok()) << public_options.status();
  EXPECT_EQ(public_options->filter.expressions(), std::vector<std::string>{"tag=a,b"});
  request.add_where("tag");
  EXPECT_EQ(SearchOptionsFromRequest(request, MatchParams{}).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(WireIngestTest, AnAddedTakeKeepsItsBytesAndACommitItsFigures) {
  v1::AddedTake take;
  take.set_id("shoot/day1/kick_03");
  take.mutable_file()->set_name("kick_03.amc");
  take.mutable_file()->set_content(std::string("frames\0\x01", 8));
  take.mutable_file()->set_asf_content("skeleton");
  const NewTake added = TakeFromWire(take);
  EXPECT_EQ(added.id, "shoot/day1/kick_03");
  EXPECT_EQ(added.file_name, "kick_03.amc");
  EXPECT_EQ(added.content, std::string("frames\0\x01", 8));
  EXPECT_EQ(added.asf_content, "skeleton");

  CommitResult commit;
  commit.generation = 42;
  TakeAdded t;
  t.id = "kick_03";
  t.shard = 1;
  t.replaced = true;
  t.frames = 240;
  t.seconds = 2.0;
  t.fit.segments = 4;
  t.fit.sum_fit = 3.0;
  t.fit.outliers = 1;
  commit.added.push_back(t);
  commit.removed = {"a", "b"};
  v1::AddMotionsResponse add;
  ToWire(commit, &add);
  EXPECT_EQ(add.generation(), 42);
  ASSERT_EQ(add.takes_size(), 1);
  EXPECT_EQ(add.takes(0).id(), "kick_03");
  EXPECT_EQ(add.takes(0).shard(), 1);
  EXPECT_TRUE(add.takes(0).replaced());
  EXPECT_EQ(add.takes(0).frames(), 240);
  EXPECT_EQ(add.takes(0).seconds(), 2.0);
  EXPECT_EQ(add.takes(0).fit().segments(), 4);
  EXPECT_EQ(add.takes(0).fit().mean_fit(), 0.75);
  EXPECT_EQ(add.takes(0).fit().outlier_share(), 0.25);
  v1::RemoveMotionsResponse removed;
  ToWire(commit, &removed);
  EXPECT_EQ(removed.generation(), 42);
  EXPECT_THAT(removed.removed(), ::testing::ElementsAre("a", "b"));
}

}  // namespace
}  // namespace motionsearch::wire
