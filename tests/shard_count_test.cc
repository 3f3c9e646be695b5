// The answer does not depend on how many shards hold the takes
// (docs/refinement.md, "Across shards"): the same synthetic takes indexed in
// one shard, then re-partitioned into 2, 3 and 7 with the same library, give
// the same answers bit for bit (ids, scores, frames, query frames, node
// scores, frame similarity, pattern score, mirrored) for refined queries of
// every kind: stored-take excerpts with their own frames left out, re-encoded
// uploads, hybrids, the mirror, filters, excluded ids, top 1 to 20.
#include <bit>
#include <memory>

#include "absl/strings/str_cat.h"
#include "common/import/bvh_reader.h"
#include "common/import/import.h"
#include "common/index/frame_features.h"
#include "common/index/index_builder.h"
#include "common/search/filter.h"
#include "common/search/match_defaults.h"
#include "common/search/searcher.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

bool SameBits(float a, float b) { return std::bit_cast<uint32_t>(a) == std::bit_cast<uint32_t>(b); }

// Everything but `shard`, which names where the take is.
void ExpectSameHits(const std::vector<SearchHit>& got, const std::vector<SearchHit>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < want.size(); ++i) {
    const SearchHit& g = got[i];
    const SearchHit& w = want[i];
    SCOPED_TRACE(absl::StrCat("rank ", i + 1, ": ", w.motion_id));
    ASSERT_EQ(g.motion_id, w.motion_id);
    EXPECT_EQ(g.source_path, w.source_path);
    EXPECT_TRUE(SameBits(g.score, w.score)) << g.score << " vs " << w.score;
    EXPECT_EQ(g.frames.begin, w.frames.begin);
    EXPECT_EQ(g.frames.end, w.frames.end);
    EXPECT_EQ(g.query_frames.begin, w.query_frames.begin);
    EXPECT_EQ(g.query_frames.end, w.query_frames.end);
    for (int n = 0; n < kNumBodyNodes; ++n) EXPECT_TRUE(SameBits(g.node_scores[n], w.node_scores[n])) << n;
    ASSERT_EQ(g.frame_similarity.has_value(), w.frame_similarity.has_value());
    if (w.frame_similarity) EXPECT_TRUE(SameBits(*g.frame_similarity, *w.frame_similarity));
    ASSERT_EQ(g.pattern_score.has_value(), w.pattern_score.has_value());
    if (w.pattern_score) EXPECT_TRUE(SameBits(*g.pattern_score, *w.pattern_score));
    EXPECT_EQ(g.mirrored, w.mirrored);
  }
}

bool SameIdsAndScores(const std::vector<SearchHit>& a, const std::vector<SearchHit>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].motion_id != b[i].motion_id || !SameBits(a[i].score, b[i].score)) return false;
  }
  return true;
}

class ShardCountTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(
        {.out_dir = dir_->File("takes"), .per_class = 6, .seed = 23, .fps = 60}, dir_->File("index"), 1);
    ASSERT_TRUE(files.ok()) << files.status();
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> one = EmbeddedIndex::Load(dir_->File("index"));
    ASSERT_TRUE(one.ok()) << one.status();
    indexes_ = new std::vector<std::unique_ptr<EmbeddedIndex>>();
    const std::vector<EncodedMotion> motions = (*one)->shards().front()->shard().motions;
    for (const int n : {2, 3, 7}) {
      LoadedGeneration split;
      split.manifest = (*one)->manifest();
      split.library = (*one)->shared_library();
      split.shards = SplitIntoShards(motions, n, split.library->id());
      absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index =
          EmbeddedIndex::FromGeneration(dir_->File("index"), std::move(split));
      ASSERT_TRUE(index.ok()) << index.status();
      ASSERT_EQ(static_cast<int>((*index)->shards().size()), n);
      indexes_->push_back(*std::move(index));
    }
    indexes_->insert(indexes_->begin(), *std::move(one));
  }
  static void TearDownTestSuite() {
    delete indexes_;
    delete dir_;
  }

  static const EmbeddedIndex& One() { return *indexes_->front(); }
  static const PatternLibrary& Library() { return One().library(); }
  static std::string Take(const std::string& id) { return dir_->File("takes/" + id + ".bvh"); }

  static EncodedQuery Stored(const std::string& id, FrameRange range) {
    absl::StatusOr<EncodedQuery> q = QueryFromEncoded(*One().FindMotion(id), range);
    EXPECT_TRUE(q.ok()) << q.status();
    return q.ok() ? *q : EncodedQuery{};
  }
  // Frames `range` of the take's file, encoded afresh as an upload is; its mirror image with `mirrored`.
  static EncodedQuery Uploaded(const std::string& id, FrameRange range, bool mirrored = false) {
    absl::StatusOr<Motion> motion = ReadBvhFile(Take(id));
    EXPECT_TRUE(motion.ok()) << motion.status();
    if (!motion.ok()) return {};
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, {});
    EXPECT_TRUE(rig.ok()) << rig.status();
    absl::StatusOr<EncodedQuery> q = mirrored ? MirroredQueryFromMotion(*motion, *rig, Library(), range)
                                              : QueryFromMotion(*motion, *rig, Library(), range);
    EXPECT_TRUE(q.ok()) << q.status();
    return q.ok() ? *q : EncodedQuery{};
  }

  struct Case {
    std::string name;
    EncodedQuery query;
    SearchOptions options;
  };
  static SearchOptions Options(int top_n) {
    SearchOptions o;
    o.match = BuiltInMatchDefaults();
    o.top_n = top_n;
    return o;
  }
  static void WithMirror(EncodedQuery mirror, SearchOptions* o) {
    o->match.mirror = true;
    o->mirrored_query = std::make_shared<const EncodedQuery>(std::move(mirror));
  }

  static std::vector<Case> Cases() {
    std::vector<Case> cases;
    const std::vector<std::string> ids = {"walk_02", "run_04", "kick_01", "punch_05", "wave_03",
                                          "squat_06", "jump_02", "walk_05", "kick_04", "wave_06"};
    const int top_ns[] = {1, 2, 3, 5, 8, 10, 13, 16, 17, 20};
    for (size_t i = 0; i < ids.size(); ++i) {
      const int frames = One().FindMotion(ids[i])->info.num_frames;
      const FrameRange range{frames / 5, frames / 5 + 120};
      {
        Case c{absl::StrCat(ids[i], " ", range.begin, ":", range.end, " by id, own frames left out"),
               Stored(ids[i], range), Options(top_ns[i])};
        c.options.exclude_regions = {OwnRegion(ids[i], range)};
        cases.push_back(c);
      }
      {
        Case c{absl::StrCat(ids[i], " ", range.begin, ":", range.end, " uploaded, mirror on"),
               Uploaded(ids[i], range), Options(top_ns[(i + 3) % 10])};
        WithMirror(Uploaded(ids[i], range, /*mirrored=*/true), &c.options);
        cases.push_back(c);
      }
      {
        Case c{absl::StrCat(ids[i], " uploaded, its take left out, a filter"), Uploaded(ids[i], range),
               Options(top_ns[(i + 6) % 10])};
        c.options.exclude_ids = {ids[i]};
        absl::StatusOr<MotionFilter> filter = ParseFilter({i % 2 == 0 ? "frames>400" : "id!=walk_01,run_02,kick_03"});
        EXPECT_TRUE(filter.ok()) << filter.status();
        if (filter.ok()) c.options.filter = *filter;
        cases.push_back(c);
      }
    }
    const FeatureLayout layout = FeatureLayoutOf(Library());
    for (const int top_n : {4, 20}) {
      Case c{absl::StrCat("hybrid of two ranges of one length, top ", top_n),
             HybridQuery({{BodyNode::kUpperBody, Stored("punch_01", {0, 120})},
                          {BodyNode::kLowerBody, Uploaded("walk_02", {40, 160})}},
                         layout),
             Options(top_n)};
      EXPECT_FALSE(c.query.features.empty()) << "the hybrid must be refined";
      cases.push_back(c);
    }
    {
      Case c{"hybrid with its mirror", HybridQuery({{BodyNode::kLeftArmHand, Uploaded("punch_02", {0, 120})},
                                                    {BodyNode::kLowerBody, Uploaded("walk_03", {40, 160})}},
                                                   layout),
             Options(12)};
      WithMirror(HybridQuery({{BodyNode::kRightArmHand, Uploaded("punch_02", {0, 120}, true)},
                              {BodyNode::kLowerBody, Uploaded("walk_03", {40, 160}, true)}},
                             layout),
                 &c.options);
      cases.push_back(c);
    }
    return cases;
  }

  static testing::TempDir* dir_;
  static std::vector<std::unique_ptr<EmbeddedIndex>>* indexes_;  // 1, 2, 3 and 7 shards
};
testing::TempDir* ShardCountTest::dir_ = nullptr;
std::vector<std::unique_ptr<EmbeddedIndex>>* ShardCountTest::indexes_ = nullptr;

TEST_F(ShardCountTest, EveryShardCountGivesTheOneShardAnswerBitForBit) {
  const std::vector<Case> cases = Cases();
  int refined = 0, mirrored = 0;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::vector<SearchHit> want = One().Search(c.query, c.options);
    ASSERT_FALSE(want.empty());
    refined += want.front().frame_similarity.has_value();
    for (const SearchHit& h : want) mirrored += h.mirrored;
    for (size_t i = 1; i < indexes_->size(); ++i) {
      const EmbeddedIndex& index = *(*indexes_)[i];
      SCOPED_TRACE(absl::StrCat(index.shards().size(), " shards"));
      ExpectSameHits(index.Search(c.query, c.options), want);
    }
  }
  // Every case is refined, and the mirror gave some hits.
  EXPECT_EQ(refined, static_cast<int>(cases.size()));
  EXPECT_GT(mirrored, 0);
}

// What the test above guards against: each shard's own refined top N,
// merged, is another answer (each shard refines its own best candidates);
// and the shards do give up on candidates, whose places the merge counts.
TEST_F(ShardCountTest, PerShardTopListsWouldDifferAndCandidatesAreCut) {
  const EmbeddedIndex& seven = *indexes_->back();
  int differ = 0, cut = 0;
  const std::vector<Case> cases = Cases();
  for (const Case& c : cases) {
    std::vector<std::vector<SearchHit>> lists;
    for (const auto& shard : seven.shards()) {
      lists.push_back(shard->Search(c.query, c.options));
      cut += static_cast<int>(shard->SearchPart(c.query, c.options).cut.size());
    }
    differ += !SameIdsAndScores(MergeHits(std::move(lists), c.options.top_n), One().Search(c.query, c.options));
  }
  std::printf("7 shards: %d of %zu per-shard merges differ from the 1-shard answer; %d candidates cut\n", differ,
              cases.size(), cut);
  EXPECT_GT(differ, 0);
  EXPECT_GT(cut, 0);
}

}  // namespace
}  // namespace motionsearch
