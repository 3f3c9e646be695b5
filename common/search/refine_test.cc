// Frame-level refinement: the alignment on signals whose answer is known,
// the window, the score, the query's preparation and the re-ranking.
#include "common/search/refine.h"

#include <cmath>
#include <map>
#include <optional>
#include <vector>

#include "common/body/features.h"
#include "common/search/searcher.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

constexpr int kDims = 4;
// Each dimension of the signal below has about this variance (1/2 + 1/8).
constexpr float kSignalVariance = 0.625f;
// Two unrelated frames of it differ by about 2 x 0.625 x 4 = 5 (squared).

// A smooth signal that does not repeat within thousands of frames: per
// dimension a sum of two sines whose rates are far from multiples of each
// other, sampled at time t.
std::vector<float> SignalAt(double t) {
  static constexpr double kFast[kDims] = {0.13, 0.171, 0.219, 0.097};
  static constexpr double kSlow[kDims] = {0.0371, 0.0533, 0.0291, 0.0617};
  std::vector<float> v(kDims);
  for (int d = 0; d < kDims; ++d) v[d] = static_cast<float>(std::sin(kFast[d] * t + d) + 0.5 * std::sin(kSlow[d] * t + 2.0 * d));
  return v;
}

// Frames [0, frames) at times begin, begin + step, ...
std::vector<float> Signal(double begin, double step, int frames) {
  std::vector<float> out;
  for (int f = 0; f < frames; ++f) {
    const std::vector<float> v = SignalAt(begin + f * step);
    out.insert(out.end(), v.begin(), v.end());
  }
  return out;
}

TEST(AlignSubsequenceTest, FindsAnExactCopyWhereItIs) {
  const std::vector<float> take = Signal(0, 1, 300);
  const std::vector<float> query = Signal(120, 1, 60);
  const FrameAlignment m = AlignSubsequence(query, take, kDims, 2);
  ASSERT_TRUE(m.found);
  EXPECT_EQ(m.first, 120);
  EXPECT_EQ(m.last, 179);
  EXPECT_NEAR(m.cost, 0, 1e-9);
}

TEST(AlignSubsequenceTest, FollowsTempoChangesFromHalfToTwiceOnHalfFrames) {
  // The take at half-frame resolution, as RefineCandidate aligns with: row
  // 2t is the take's frame t. Steps of 1 to 4 rows: 0.5x to 2x.
  const std::vector<float> take = HalfFrameRows(Signal(0, 1, 400), kDims);
  ASSERT_EQ(take.size(), static_cast<size_t>(799 * kDims));
  // The take's frames 100 to 220, played at 0.75x, 1.33x, 0.5x and 2x.
  for (const double speed : {0.75, 4.0 / 3.0, 0.5, 2.0}) {
    const int frames = static_cast<int>(std::lround(120 / speed));
    const std::vector<float> query = Signal(100, speed, frames);
    const FrameAlignment m = AlignSubsequence(query, take, kDims, 4);
    ASSERT_TRUE(m.found) << speed;
    EXPECT_NEAR(m.first, 200, 1) << speed;
    EXPECT_NEAR(m.last, 2 * (100 + (frames - 1) * speed), 2) << speed;
    // Two unrelated frames differ by about 5; these by a small interpolation error.
    EXPECT_LT(m.cost / frames, 0.01) << speed;
  }
}

TEST(AlignSubsequenceTest, HalfFramesMeetAQuerySampledOffTheGrid) {
  // An excerpt cut half a canonical frame off the take's grid.
  const std::vector<float> take = Signal(0, 1, 300);
  const std::vector<float> query = Signal(100.5, 1, 60);
  const FrameAlignment on_frames = AlignSubsequence(query, take, kDims, 2);
  const FrameAlignment on_half_frames = AlignSubsequence(query, HalfFrameRows(take, kDims), kDims, 4);
  ASSERT_TRUE(on_frames.found && on_half_frames.found);
  EXPECT_EQ(on_half_frames.first, 201);
  EXPECT_LT(on_half_frames.cost, 0.1 * on_frames.cost);
}

TEST(AlignSubsequenceTest, CannotCompressBeyondTheLongestStep) {
  // Played at 3x, the query's 40 frames span 120 take frames, but steps of
  // at most 4 half-frames cover 2 take frames per query frame: it costs.
  const std::vector<float> take = HalfFrameRows(Signal(0, 1, 400), kDims);
  const FrameAlignment fast = AlignSubsequence(Signal(100, 3, 40), take, kDims, 4);
  const FrameAlignment allowed = AlignSubsequence(Signal(100, 2, 40), take, kDims, 4);
  ASSERT_TRUE(fast.found && allowed.found);
  EXPECT_GT(fast.cost, 100 * allowed.cost + 1e-3);
}

TEST(AlignSubsequenceTest, NotFoundWhenTheTakeHasFewerRowsThanTheQueryFrames) {
  const std::vector<float> query = Signal(0, 1, 41);
  EXPECT_FALSE(AlignSubsequence(query, Signal(0, 1, 40), kDims, 4).found);
  EXPECT_TRUE(AlignSubsequence(query, Signal(0, 1, 41), kDims, 4).found);
  EXPECT_FALSE(AlignSubsequence({}, Signal(0, 1, 21), kDims, 4).found);
  EXPECT_FALSE(AlignSubsequence(query, {}, kDims, 4).found);
  EXPECT_FALSE(AlignSubsequence(query, Signal(0, 1, 41), kDims, 0).found);
}

TEST(AlignSubsequenceTest, AOneFrameQueryMatchesItsNearestFrame) {
  const std::vector<float> take = Signal(0, 1, 100);
  const FrameAlignment m = AlignSubsequence(Signal(37, 1, 1), take, kDims, 4);
  ASSERT_TRUE(m.found);
  EXPECT_EQ(m.first, 37);
  EXPECT_EQ(m.last, 37);
}

TEST(AlignmentWindowTest, PadsTheRegionAndClipsToTheTake) {
  EXPECT_EQ(AlignmentWindow({100, 200}, 50, 1000, {}), (FrameRange{50, 250}));
  EXPECT_EQ(AlignmentWindow({10, 200}, 50, 220, {}), (FrameRange{0, 220}));
  // A short take whose region is all of it: the window is the take.
  EXPECT_EQ(AlignmentWindow({0, 90}, 300, 90, {}), (FrameRange{0, 90}));
}

TEST(AlignmentWindowTest, KeepsClearOfExcludedRegions) {
  // The query's own range in the take, 300 to 400: the window stops at it.
  EXPECT_EQ(AlignmentWindow({420, 500}, 100, 1000, {{FrameRange{300, 400}}}), (FrameRange{400, 600}));
  EXPECT_EQ(AlignmentWindow({100, 280}, 100, 1000, {{FrameRange{300, 400}}}), (FrameRange{0, 300}));
  // Excluded on both sides: the part between.
  const std::vector<FrameRange> both = {{600, 700}, {100, 200}};
  EXPECT_EQ(AlignmentWindow({250, 300}, 200, 1000, both), (FrameRange{200, 500}));
  // A region inside an excluded one: the larger free overlap of the padding.
  EXPECT_EQ(AlignmentWindow({320, 380}, 50, 1000, {{FrameRange{300, 400}}}), (FrameRange{270, 300}));
  EXPECT_EQ(AlignmentWindow({0, 100}, 10, 100, {{FrameRange{0, 100}}}), (FrameRange{}));
}

TEST(BlendScoresTest, StaysInTheUnitRangeAndIsOneForTheQueryItself) {
  for (const ScoreBlend blend : {ScoreBlend::kProduct, ScoreBlend::kMean, ScoreBlend::kFrameWeighted}) {
    EXPECT_EQ(BlendScores(1, 1, blend), 1.0f);
    EXPECT_EQ(BlendScores(0, 0, blend), 0.0f);
    EXPECT_EQ(BlendScores(-3, 0.5f, blend), BlendScores(0, 0.5f, blend));  // whole-mode scores can be negative
    EXPECT_EQ(BlendScores(7, 1, blend), 1.0f);
    EXPECT_EQ(BlendScores(NAN, 1, blend), BlendScores(0, 1, blend));
    EXPECT_LT(BlendScores(0.9f, 0.5f, blend), BlendScores(0.9f, 0.6f, blend));
    EXPECT_LT(BlendScores(0.5f, 0.9f, blend), BlendScores(0.6f, 0.9f, blend));
  }
  EXPECT_FLOAT_EQ(BlendScores(0.5f, 0.4f, ScoreBlend::kProduct), 0.2f);
  EXPECT_FLOAT_EQ(BlendScores(0.5f, 0.4f, ScoreBlend::kMean), 0.45f);
  EXPECT_FLOAT_EQ(BlendScores(0.5f, 0.4f, ScoreBlend::kFrameWeighted), 0.3f);
}

// ---- With a library: preparation, one candidate, the re-ranking ----

// Frame PCAs whose dimensions have the signal's variance (the first 4 are kept per group).
Pca SignalPca(int in, int out) {
  Pca p;
  p.mean = Eigen::VectorXf::Zero(in);
  p.components = Eigen::MatrixXf::Identity(in, out);
  p.variances = Eigen::VectorXf::Constant(out, kSignalVariance);
  p.total_variance = p.variances.sum();
  return p;
}

PatternLibrary TestLibrary() {
  std::array<NodeModel, kNumBodyNodes> nodes;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    NodeModel& m = nodes[n];
    m.frame_pca = SignalPca(NodeColumns(NodeAt(n), IndexParams().features).count, 6);
    m.reference_length = 2;
    m.segment_pca = SignalPca(12, 1);
    m.patterns.resize(2, 1);
    m.patterns << 0, 1;
    m.pattern_counts = {1, 1};
  }
  absl::StatusOr<PatternLibrary> lib = PatternLibrary::Create(IndexParams(), std::move(nodes));
  EXPECT_TRUE(lib.ok()) << lib.status();
  return *std::move(lib);
}

// A take whose features are the test signal in every group's dims, at the
// canonical 30 fps, recorded at `fps`.
EncodedMotion SignalTake(const std::string& id, const FeatureLayout& layout, double fps, int source_frames,
                         double signal_offset) {
  EncodedMotion m;
  m.info = {id, id + ".bvh", fps, source_frames};
  const int rows = CanonicalFrameCount(source_frames, fps, 30);
  m.features = EmptyFeatures(layout, rows, 30);
  for (int r = 0; r < rows; ++r) {
    const std::vector<float> v = SignalAt(signal_offset + r);
    for (int g = 0; g < kFeatureGroups; ++g) {
      for (int d = 0; d < kDims; ++d) {
        const int c = layout.offset[g] + d;
        m.features.codes[static_cast<size_t>(r) * layout.total_dims + c] =
            static_cast<int8_t>(std::lround(std::clamp(v[d] / layout.step[c], -127.0f, 127.0f)));
      }
    }
  }
  for (auto& list : m.lists) list = {{0, 0, source_frames}};
  return m;
}

EncodedQuery QueryOf(const EncodedMotion& take, FrameRange range) {
  absl::StatusOr<EncodedQuery> q = QueryFromEncoded(take, range);
  EXPECT_TRUE(q.ok()) << q.status();
  return *q;
}

class RefineWithLibraryTest : public ::testing::Test {
 protected:
  RefineWithLibraryTest() : library_(TestLibrary()), layout_(FeatureLayoutOf(library_)) {}
  PatternLibrary library_;
  FeatureLayout layout_;
};

TEST_F(RefineWithLibraryTest, LayoutKeepsFourDimsPerGroupWithTheLibrarysSteps) {
  EXPECT_EQ(layout_.total_dims, kFeatureGroups * kFeatureDimsPerGroup);
  EXPECT_EQ(layout_.offset[2], 2 * kFeatureDimsPerGroup);
  // 4 standard deviations of each dimension in 127 steps.
  EXPECT_FLOAT_EQ(layout_.step[0], 4.0f * std::sqrt(kSignalVariance) / 127.0f);
  EXPECT_FLOAT_EQ(layout_.variance[0], kSignalVariance);
}

TEST_F(RefineWithLibraryTest, PreparesOnlyTheGroupsThatTakePart) {
  const EncodedMotion take = SignalTake("t", layout_, 30, 200, 0);
  std::array<float, kNumBodyNodes> weights;
  weights.fill(1);
  const RefineQuery all = PrepareRefineQuery(library_, QueryOf(take, {0, 100}), weights);
  EXPECT_TRUE(all.active());
  EXPECT_EQ(all.frames, 100);
  EXPECT_EQ(all.dims(), layout_.total_dims);
  EXPECT_EQ(all.query_frames, (FrameRange{0, 100}));

  // Arms only (the arms preset): the arm groups' columns, each group half the weight.
  weights.fill(0);
  weights[NodeIndex(BodyNode::kLeftArmHand)] = weights[NodeIndex(BodyNode::kRightArmHand)] = 1;
  const RefineQuery arms = PrepareRefineQuery(library_, QueryOf(take, {0, 100}), weights);
  ASSERT_EQ(arms.dims(), 2 * kFeatureDimsPerGroup);
  EXPECT_EQ(arms.columns.front(), layout_.offset[1]);
  EXPECT_EQ(arms.columns.back(), layout_.offset[2] + kFeatureDimsPerGroup - 1);
  EXPECT_FLOAT_EQ(arms.scale[0], layout_.step[layout_.offset[1]] * std::sqrt(0.5f));

  // Nothing to align: no features, no weighted group, a group without lists, too long.
  weights.fill(1);
  EncodedQuery bare = QueryOf(take, {0, 100});
  bare.features = {};
  EXPECT_FALSE(PrepareRefineQuery(library_, bare, weights).active());
  EncodedQuery legs_only = QueryOf(take, {0, 100});
  for (int n = 0; n < kNumBodyNodes; ++n) {
    if (n != NodeIndex(BodyNode::kLeftLegFoot)) legs_only.lists[n].clear();
  }
  EXPECT_EQ(PrepareRefineQuery(library_, legs_only, weights).dims(), kFeatureDimsPerGroup);
  std::array<float, kNumBodyNodes> off{};
  EXPECT_FALSE(PrepareRefineQuery(library_, QueryOf(take, {0, 100}), off).active());
  const EncodedMotion long_take = SignalTake("long", layout_, 30, kMaxRefineQueryFrames + 1, 0);
  EXPECT_FALSE(PrepareRefineQuery(library_, QueryOf(long_take, {0, long_take.info.num_frames}), weights).active());
}

TEST_F(RefineWithLibraryTest, FindsAnExcerptInTheTakesOwnFrames) {
  // Recorded at 120 fps: canonical row r is source frame 4r.
  const EncodedMotion take = SignalTake("t", layout_, 120, 4 * 500 + 1, 0);
  std::array<float, kNumBodyNodes> weights;
  weights.fill(1);
  const RefineQuery q = PrepareRefineQuery(library_, QueryOf(take, {800, 1200}), weights);
  ASSERT_EQ(q.frames, 100);
  // The pattern stage's region is the whole take (nothing narrower matched).
  const Refinement r = RefineCandidate(q, take, {0, take.info.num_frames}, {});
  ASSERT_TRUE(r.aligned);
  EXPECT_EQ(r.frames, (FrameRange{800, 1200}));
  EXPECT_FLOAT_EQ(r.similarity, 1.0f);
  // A coarse region beside the excerpt: the padding reaches it.
  const Refinement beside = RefineCandidate(q, take, {1200, 1400}, {});
  ASSERT_TRUE(beside.aligned);
  EXPECT_EQ(beside.frames, (FrameRange{800, 1200}));
  // The excerpt's own place excluded: it aligns elsewhere, never there, and worse.
  const FrameRange own{800, 1200};
  const Refinement elsewhere = RefineCandidate(q, take, {1200, 1400}, {&own, 1});
  ASSERT_TRUE(elsewhere.aligned);
  EXPECT_GE(elsewhere.frames.begin, 1200);
  EXPECT_LT(elsewhere.similarity, 0.9f);
}

TEST_F(RefineWithLibraryTest, SimilarityFallsWithTheMismatch) {
  const EncodedMotion take = SignalTake("t", layout_, 30, 600, 0);
  std::array<float, kNumBodyNodes> weights;
  weights.fill(1);
  const RefineQuery q = PrepareRefineQuery(library_, QueryOf(take, {100, 200}), weights);
  // Another take of the same signal, shifted by a fraction of a frame's
  // worth of phase, and one of an unrelated stretch of it.
  const EncodedMotion near = SignalTake("near", layout_, 30, 600, 0.5);
  const EncodedMotion far = SignalTake("far", layout_, 30, 100, 5000);
  const Refinement self = RefineCandidate(q, take, {100, 200}, {});
  const Refinement close = RefineCandidate(q, near, {100, 200}, {});
  const Refinement unrelated = RefineCandidate(q, far, {0, 100}, {});
  ASSERT_TRUE(self.aligned && close.aligned && unrelated.aligned);
  EXPECT_GT(self.similarity, close.similarity);
  EXPECT_GT(close.similarity, 0.9f);
  EXPECT_LT(unrelated.similarity, 0.5f);
}

// The shard's cancellation: once the token fires, no further candidate is
// aligned, and the caller (which sees CheckNow) answers the token's status.
TEST_F(RefineWithLibraryTest, AFiredStopTokenAlignsNoMoreCandidates) {
  std::map<std::string, EncodedMotion> takes;
  takes["a_source"] = SignalTake("a_source", layout_, 30, 600, 0);
  takes["b_other"] = SignalTake("b_other", layout_, 30, 600, 3000);
  std::array<float, kNumBodyNodes> weights;
  weights.fill(1);
  const RefineQuery q = PrepareRefineQuery(library_, QueryOf(takes["a_source"], {300, 420}), weights);
  std::vector<SearchHit> candidates(2);
  candidates[0].motion_id = "b_other";
  candidates[1].motion_id = "a_source";
  for (SearchHit& h : candidates) h.frames = {0, 600};
  int asked = 0;
  const auto find = [&](const std::string& id) {
    ++asked;
    return &takes.at(id);
  };
  SearchOptions options;
  options.top_n = 2;
  EXPECT_EQ(RefineAndRank(q, candidates, options, find).size(), 2u);
  EXPECT_EQ(asked, 2);
  asked = 0;
  bool cancelled = false;
  options.stop = StopToken(StopToken::Clock::time_point::max(), [&] { return cancelled; });
  cancelled = true;
  EXPECT_TRUE(RefineAndRank(q, candidates, options, find).empty());
  EXPECT_EQ(asked, 0);
  EXPECT_EQ(options.stop.StopStatus("scoring").code(), absl::StatusCode::kCancelled);
}

TEST_F(RefineWithLibraryTest, RerankingOrdersByTheBlendAndKeepsTopN) {
  std::map<std::string, EncodedMotion> takes;
  takes["a_source"] = SignalTake("a_source", layout_, 30, 600, 0);
  takes["b_other"] = SignalTake("b_other", layout_, 30, 600, 3000);
  takes["c_other"] = SignalTake("c_other", layout_, 30, 600, 7000);
  std::array<float, kNumBodyNodes> weights;
  weights.fill(1);
  const RefineQuery q = PrepareRefineQuery(library_, QueryOf(takes["a_source"], {300, 420}), weights);
  // The pattern stage ranked the source last, with a coarse range.
  std::vector<SearchHit> candidates(3);
  candidates[0].motion_id = "b_other";
  candidates[0].score = 0.9f;
  candidates[1].motion_id = "c_other";
  candidates[1].score = 0.8f;
  candidates[2].motion_id = "a_source";
  candidates[2].score = 0.7f;
  for (SearchHit& h : candidates) h.frames = {0, 600};
  SearchOptions options;
  options.top_n = 2;
  const auto find = [&](const std::string& id) { return &takes.at(id); };
  const std::vector<SearchHit> hits = RefineAndRank(q, candidates, options, find);
  ASSERT_EQ(hits.size(), 2u);
  EXPECT_EQ(hits[0].motion_id, "a_source");
  EXPECT_EQ(hits[0].frames, (FrameRange{300, 420}));
  EXPECT_EQ(hits[0].query_frames, (FrameRange{300, 420}));
  ASSERT_TRUE(hits[0].frame_similarity.has_value());
  EXPECT_FLOAT_EQ(hits[0].score, BlendScores(0.7f, *hits[0].frame_similarity, kDefaultScoreBlend));
  EXPECT_GE(hits[0].score, hits[1].score);
  // Deterministic: the same answer bit for bit.
  const std::vector<SearchHit> again = RefineAndRank(q, candidates, options, find);
  for (size_t i = 0; i < hits.size(); ++i) {
    EXPECT_EQ(again[i].motion_id, hits[i].motion_id);
    EXPECT_EQ(again[i].score, hits[i].score);
  }
}

TEST_F(RefineWithLibraryTest, GivingUpEarlyChangesNothingInTheTopN) {
  // Twelve takes, one of them the source; the pattern stage's order and
  // scores are arbitrary. The top 3 must equal the top 3 of refining all.
  std::map<std::string, EncodedMotion> takes;
  std::vector<SearchHit> candidates;
  for (int t = 0; t < 12; ++t) {
    const std::string id = "take_" + std::to_string(t);
    takes[id] = SignalTake(id, layout_, 30, 400, t == 7 ? 0 : 1000.0 * t + 0.3 * t);
    SearchHit h;
    h.motion_id = id;
    h.score = 0.05f * ((t * 7) % 12);
    h.frames = {0, 400};
    candidates.push_back(h);
  }
  std::array<float, kNumBodyNodes> weights;
  weights.fill(1);
  const RefineQuery q = PrepareRefineQuery(library_, QueryOf(takes["take_7"], {100, 190}), weights);
  const auto find = [&](const std::string& id) { return &takes.at(id); };
  SearchOptions all, three;
  all.top_n = 12;
  three.top_n = 3;
  for (const ScoreBlend blend : {ScoreBlend::kProduct, ScoreBlend::kMean, ScoreBlend::kFrameWeighted}) {
    const std::vector<SearchHit> full = RefineAndRank(q, candidates, all, find, blend);
    const std::vector<SearchHit> top = RefineAndRank(q, candidates, three, find, blend);
    ASSERT_EQ(full.size(), 12u);
    ASSERT_EQ(top.size(), 3u);
    for (size_t i = 0; i < top.size(); ++i) {
      EXPECT_EQ(top[i].motion_id, full[i].motion_id);
      EXPECT_EQ(top[i].score, full[i].score);
      EXPECT_EQ(top[i].frames, full[i].frames);
    }
  }
  // The bound itself: what a blend needs of the similarity.
  EXPECT_DOUBLE_EQ(LeastSimilarityFor(0.4f, 0.5f, ScoreBlend::kProduct), 0.4f / 0.5);
  EXPECT_DOUBLE_EQ(LeastSimilarityFor(0.4f, 0.5f, ScoreBlend::kMean), 2 * 0.4f - 0.5);
  EXPECT_DOUBLE_EQ(LeastSimilarityFor(0.4f, 0.5f, ScoreBlend::kFrameWeighted), 2 * 0.4f / 1.5);
  EXPECT_GT(LeastSimilarityFor(0.4f, 0.0f, ScoreBlend::kProduct), 1);
}

TEST_F(RefineWithLibraryTest, RefinesOnlyInSubsequenceModeWhenAsked) {
  const EncodedMotion take = SignalTake("t", layout_, 30, 200, 0);
  SearchOptions options;
  const RefineQuery q = PrepareRefineQuery(library_, QueryOf(take, {0, 100}), options.weights);
  EXPECT_TRUE(ShouldRefine(q, options));
  options.refine = false;
  EXPECT_FALSE(ShouldRefine(q, options));
  options.refine = true;
  options.match.mode = MatchMode::kWhole;
  EXPECT_FALSE(ShouldRefine(q, options));
  EXPECT_EQ(RefineCandidateCount(5), kRefineCandidates);
  EXPECT_EQ(RefineCandidateCount(100), 100);
}

}  // namespace
}  // namespace motionsearch
