// Mirror search's pieces that need no index: how the two lists merge and
// how a hybrid's parts move to their mirror nodes.
#include "common/search/query.h"
#include "common/search/searcher.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

SearchHit Hit(const std::string& id, float score) {
  SearchHit h;
  h.motion_id = id;
  h.score = score;
  return h;
}

TEST(MirrorSearchTest, EachTakeKeepsItsBetterHitOnceMarkedByWhichGaveIt) {
  const std::vector<SearchHit> hits = MergeMirrorHits({Hit("a", 0.9f), Hit("b", 0.5f), Hit("c", 0.4f)},
                                                      {Hit("b", 0.8f), Hit("c", 0.4f), Hit("d", 0.3f)}, 3);
  ASSERT_EQ(hits.size(), 3u);
  EXPECT_EQ(hits[0].motion_id, "a");
  EXPECT_FALSE(hits[0].mirrored);
  EXPECT_EQ(hits[1].motion_id, "b");
  EXPECT_TRUE(hits[1].mirrored);
  EXPECT_EQ(hits[1].score, 0.8f);
  EXPECT_EQ(hits[2].motion_id, "c");
  EXPECT_FALSE(hits[2].mirrored) << "a tie keeps the query as given";
}

TEST(MirrorSearchTest, AHybridsPartsMoveToTheirMirrorNodes) {
  EncodedQuery a, b, ma, mb;
  a.lists[NodeIndex(BodyNode::kLeftArm)] = {1};
  b.lists[NodeIndex(BodyNode::kLeftLeg)] = {2};
  ma.lists[NodeIndex(BodyNode::kRightArm)] = {3};
  mb.lists[NodeIndex(BodyNode::kRightLeg)] = {4};
  const std::vector<QueryPart> parts = {{BodyNode::kLeftArmHand, a}, {BodyNode::kLowerBody, b}};
  const std::vector<QueryPart> mirrored = MirrorParts(parts, {ma, mb});
  ASSERT_EQ(mirrored.size(), 2u);
  EXPECT_EQ(mirrored[0].node, BodyNode::kRightArmHand);
  EXPECT_EQ(mirrored[0].query, ma);
  EXPECT_EQ(mirrored[1].node, BodyNode::kLowerBody);
  const EncodedQuery hybrid = HybridQuery(mirrored);
  EXPECT_EQ(hybrid.lists[NodeIndex(BodyNode::kRightArm)], std::vector<int32_t>{3});
  EXPECT_TRUE(hybrid.lists[NodeIndex(BodyNode::kLeftArm)].empty());
  EXPECT_EQ(hybrid.lists[NodeIndex(BodyNode::kRightLeg)], std::vector<int32_t>{4});
}

}  // namespace
}  // namespace motionsearch
