// MergeShardAnswers on hand-made parts: which candidates a merge may rank
// (the global best by pattern score) and how cut candidates and the mirror's
// candidates count. The end-to-end property (any shard count gives the
// 1-shard answer) is tests/shard_count_test.cc's.
#include "common/search/searcher.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

// A refined hit: its blend and the pattern stage's score.
SearchHit Refined(const std::string& id, float pattern, float blend, bool mirrored = false) {
  SearchHit h;
  h.motion_id = id;
  h.pattern_score = pattern;
  h.score = blend;
  h.frame_similarity = blend;
  h.mirrored = mirrored;
  return h;
}

SearchHit Unrefined(const std::string& id, float score) {
  SearchHit h;
  h.motion_id = id;
  h.score = score;
  return h;
}

std::vector<std::string> Ids(const std::vector<SearchHit>& hits) {
  std::vector<std::string> ids;
  for (const SearchHit& h : hits) ids.push_back(h.motion_id + (h.mirrored ? "/m" : ""));
  return ids;
}

TEST(MergeShardAnswersTest, OnlyTheGlobalBestCandidatesByPatternScoreRank) {
  // Two places: a1 and a2 (cut) are the global best two by pattern score,
  // so b1, which blends best of all but is third, is not a candidate; nor
  // is a2, whose shard gave up on it.
  ShardAnswer a{{Refined("a1", 0.9f, 0.5f)}, {{"a2", 0.8f, false}}};
  ShardAnswer b{{Refined("b1", 0.7f, 0.95f)}, {}};
  EXPECT_EQ(Ids(MergeShardAnswers({a, b}, 1, 2)), std::vector<std::string>{"a1"});
  // With three places b1 is one, and wins.
  EXPECT_EQ(Ids(MergeShardAnswers({a, b}, 1, 3)), std::vector<std::string>{"b1"});
  // The parts' order does not matter.
  EXPECT_EQ(Ids(MergeShardAnswers({b, a}, 1, 2)), std::vector<std::string>{"a1"});
}

TEST(MergeShardAnswersTest, EqualPatternScoresGiveTheLastPlaceToTheSmallerId) {
  ShardAnswer a{{Refined("x", 0.6f, 0.9f)}, {}};
  ShardAnswer b{{Refined("w", 0.6f, 0.2f)}, {}};
  ShardAnswer c{{Refined("top", 0.95f, 0.1f)}, {}};
  // Two places: "top", then "w" before "x" on the tie.
  EXPECT_EQ(Ids(MergeShardAnswers({a, b, c}, 2, 2)), (std::vector<std::string>{"w", "top"}));
}

TEST(MergeShardAnswersTest, AtLeastTopNPlacesAndTheBlendRanks) {
  ShardAnswer a{{Refined("a", 0.9f, 0.3f), Refined("b", 0.8f, 0.6f)}, {}};
  ShardAnswer c{{Refined("c", 0.7f, 0.5f)}, {}};
  // `candidates` below top_n: top_n places.
  EXPECT_EQ(Ids(MergeShardAnswers({a, c}, 3, 1)), (std::vector<std::string>{"b", "c", "a"}));
}

TEST(MergeShardAnswersTest, UnrefinedPartsMergeToTheirTopN) {
  ShardAnswer a{{Unrefined("a", 0.9f), Unrefined("c", 0.5f)}, {}};
  ShardAnswer b{{Unrefined("b", 0.7f), Unrefined("d", 0.4f)}, {}};
  EXPECT_EQ(Ids(MergeShardAnswers({a, b}, 3)), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_TRUE(MergeShardAnswers({a, b}, 0).empty());
}

TEST(MergeShardAnswersTest, TheQueryAndItsMirrorChooseTheirCandidatesApart) {
  // One place each. The query's: p (q is behind it); the mirror's: q (p's
  // mirror is behind it, though it would blend best of all). Then q's
  // mirrored 0.7 beats p's 0.4.
  ShardAnswer a{{Refined("p", 0.9f, 0.4f), Refined("p", 0.5f, 0.99f, true)}, {}};
  ShardAnswer b{{Refined("q", 0.6f, 0.8f), Refined("q", 0.7f, 0.7f, true)}, {}};
  EXPECT_EQ(Ids(MergeShardAnswers({a, b}, 1, 1)), std::vector<std::string>{"q/m"});
  // A cut mirror candidate takes its place too: the mirror's one place goes
  // to r, whose shard gave up on it, so no mirrored hit is left.
  ShardAnswer c{{}, {{"r", 0.8f, true}}};
  EXPECT_EQ(Ids(MergeShardAnswers({a, b, c}, 1, 1)), std::vector<std::string>{"p"});
}

TEST(MergeShardAnswersTest, PerTakeTheBetterOfTheQueryAndItsMirrorIsKept) {
  ShardAnswer a{{Refined("t", 0.9f, 0.4f), Refined("t", 0.9f, 0.6f, true), Refined("u", 0.8f, 0.5f)}, {}};
  const std::vector<SearchHit> hits = MergeShardAnswers({a}, 5);
  EXPECT_EQ(Ids(hits), (std::vector<std::string>{"t/m", "u"}));
  ASSERT_TRUE(hits[0].pattern_score.has_value());
  EXPECT_EQ(*hits[0].pattern_score, 0.9f);
}

}  // namespace
}  // namespace motionsearch
