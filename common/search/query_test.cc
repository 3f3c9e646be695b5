// Tests of the query forms that need no motion file: frame ranges, queries
// from a stored take, and hybrids.
#include "common/search/query.h"

#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/body/hierarchy.h"
#include "common/index/encoded_motion.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

void ExpectRange(const absl::StatusOr<FrameRange>& r, int begin, int end) {
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->begin, begin);
  EXPECT_EQ(r->end, end);
}

TEST(ParseFrameRangeTest, ParsesBothEnds) { ExpectRange(ParseFrameRange("10:20"), 10, 20); }

TEST(ParseFrameRangeTest, EmptySidesAreOpen) {
  // An open end is -1 until ResolveFrameRange knows the take's length.
  ExpectRange(ParseFrameRange(":20"), 0, 20);
  ExpectRange(ParseFrameRange("10:"), 10, -1);
  ExpectRange(ParseFrameRange(":"), 0, -1);
  ExpectRange(ParseFrameRange("0:1"), 0, 1);
}

TEST(ParseFrameRangeTest, RejectsMalformedRangesSayingWhatItExpected) {
  for (const std::string text : {"", "10", "a:5", "5:b", "5:5", "7:3", "-1:5", "5:-1", "1:2:3", "1.5:3"}) {
    const absl::StatusOr<FrameRange> r = ParseFrameRange(text);
    ASSERT_FALSE(r.ok()) << "'" << text << "' parsed as " << r->begin << ":" << r->end;
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(r.status().message(), HasSubstr("expected a frame range A:B"));
    EXPECT_THAT(r.status().message(), HasSubstr("'" + text + "'"));
  }
}

TEST(ResolveFrameRangeTest, NoRangeIsTheWholeTake) {
  ExpectRange(ResolveFrameRange(std::nullopt, 120, "take"), 0, 120);
}

TEST(ResolveFrameRangeTest, FillsTheOpenEnd) {
  ExpectRange(ResolveFrameRange(FrameRange{10, -1}, 120, "take"), 10, 120);
  ExpectRange(ResolveFrameRange(ParseFrameRange(":").value(), 120, "take"), 0, 120);
}

TEST(ResolveFrameRangeTest, AcceptsRangesInsideTheTake) {
  ExpectRange(ResolveFrameRange(FrameRange{0, 120}, 120, "take"), 0, 120);
  ExpectRange(ResolveFrameRange(FrameRange{119, 120}, 120, "take"), 119, 120);
}

TEST(ResolveFrameRangeTest, RejectsRangesOutsideTheTakeNamingIt) {
  const std::vector<FrameRange> outside = {{120, -1}, {100, 121}, {200, 300}, {-5, 10}};
  for (const FrameRange& range : outside) {
    const absl::StatusOr<FrameRange> r = ResolveFrameRange(range, 120, "walk.bvh");
    ASSERT_FALSE(r.ok()) << range.begin << ":" << range.end << " accepted as " << r->begin << ":" << r->end;
    EXPECT_EQ(r.status().code(), absl::StatusCode::kOutOfRange);
    EXPECT_THAT(r.status().message(), HasSubstr("walk.bvh"));
    EXPECT_THAT(r.status().message(), HasSubstr("which has 120 frames (0:120)"));
  }
  // The open end is shown filled in.
  EXPECT_THAT(ResolveFrameRange(FrameRange{120, -1}, 120, "walk.bvh").status().message(),
              HasSubstr("frames 120:120 are outside walk.bvh"));
  EXPECT_FALSE(ResolveFrameRange(FrameRange{0, -1}, 0, "an empty take").ok());
}

// A 100-frame take: node 0 cut at 0/30/60/100, the head at 0/10/.../100
// with patterns 0..9, every other node empty.
EncodedMotion StoredTake() {
  EncodedMotion m;
  m.info = {"take-1", "/data/take-1.bvh", 30, 100};
  m.lists[NodeIndex(BodyNode::kWholeBody)] = {{7, 0, 30}, {8, 30, 60}, {9, 60, 100}};
  for (int s = 0; s < 10; ++s) m.lists[NodeIndex(BodyNode::kHead)].push_back({s, s * 10, s * 10 + 10});
  return m;
}

using List = std::vector<int32_t>;

TEST(QueryFromEncodedTest, NoRangeKeepsEverySegment) {
  const EncodedMotion m = StoredTake();
  const EncodedQuery q = QueryFromEncoded(m, std::nullopt).value();
  EXPECT_EQ(q.lists[NodeIndex(BodyNode::kWholeBody)], (List{7, 8, 9}));
  EXPECT_EQ(q.lists[NodeIndex(BodyNode::kHead)], (List{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
  EXPECT_TRUE(q.lists[NodeIndex(BodyNode::kTorso)].empty());
}

TEST(QueryFromEncodedTest, KeepsExactlyTheSegmentsOverlappingTheRange) {
  const EncodedMotion m = StoredTake();
  // [25, 61): touches [0,30), [30,60) and one frame of [60,100); the head's
  // [20,30) ... [60,70).
  EncodedQuery q = QueryFromEncoded(m, FrameRange{25, 61}).value();
  EXPECT_EQ(q.lists[NodeIndex(BodyNode::kWholeBody)], (List{7, 8, 9}));
  EXPECT_EQ(q.lists[NodeIndex(BodyNode::kHead)], (List{2, 3, 4, 5, 6}));
  // Ends are exclusive: [30, 60) is exactly one whole_body segment, and
  // leaves out [0,30) (ends at 30) and [60,100) (starts at 60).
  q = QueryFromEncoded(m, FrameRange{30, 60}).value();
  EXPECT_EQ(q.lists[NodeIndex(BodyNode::kWholeBody)], (List{8}));
  EXPECT_EQ(q.lists[NodeIndex(BodyNode::kHead)], (List{3, 4, 5}));
  // One frame inside one segment.
  q = QueryFromEncoded(m, FrameRange{45, 46}).value();
  EXPECT_EQ(q.lists[NodeIndex(BodyNode::kWholeBody)], (List{8}));
  EXPECT_EQ(q.lists[NodeIndex(BodyNode::kHead)], (List{4}));
  // An open end runs to the take's end.
  q = QueryFromEncoded(m, ParseFrameRange("95:").value()).value();
  EXPECT_EQ(q.lists[NodeIndex(BodyNode::kWholeBody)], (List{9}));
  EXPECT_EQ(q.lists[NodeIndex(BodyNode::kHead)], (List{9}));
}

TEST(QueryFromEncodedTest, RejectsARangeOutsideTheTakeNamingIt) {
  const absl::StatusOr<EncodedQuery> q = QueryFromEncoded(StoredTake(), FrameRange{90, 101});
  ASSERT_FALSE(q.ok());
  EXPECT_EQ(q.status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_THAT(q.status().message(), HasSubstr("motion take-1"));
}

// A query whose every list is {tag, node index}, so the origin of each list shows.
EncodedQuery Tagged(int tag) {
  EncodedQuery q;
  for (int n = 0; n < kNumBodyNodes; ++n) q.lists[n] = {tag, n};
  return q;
}

// Which tag each node got (-1: empty).
std::vector<int> Origins(const EncodedQuery& q) {
  std::vector<int> out;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    out.push_back(q.lists[n].empty() ? -1 : q.lists[n][0]);
    if (!q.lists[n].empty()) {
      EXPECT_EQ(q.lists[n], (List{q.lists[n][0], n})) << "node's own list";
    }
  }
  return out;
}

TEST(HybridQueryTest, UpperAndLowerBodyLeaveWholeBodyEmpty) {
  const EncodedQuery q = HybridQuery({{BodyNode::kUpperBody, Tagged(1)}, {BodyNode::kLowerBody, Tagged(2)}});
  const std::vector<int> o = Origins(q);
  EXPECT_EQ(o[NodeIndex(BodyNode::kWholeBody)], -1);
  for (int n = 1; n < kNumBodyNodes; ++n) {
    BodyNode top = NodeAt(n);
    while (NodeLevel(top) > 2) top = *NodeParent(top);
    EXPECT_EQ(o[n], top == BodyNode::kUpperBody ? 1 : 2) << NodeName(NodeAt(n));
  }
}

TEST(HybridQueryTest, TheDeepestPartWinsWhateverTheOrder) {
  const std::vector<QueryPart> parts = {
      {BodyNode::kWholeBody, Tagged(1)}, {BodyNode::kLeftArmHand, Tagged(2)}, {BodyNode::kLeftHand, Tagged(3)}};
  std::vector<int> expected(kNumBodyNodes, 1);
  expected[NodeIndex(BodyNode::kLeftArmHand)] = 2;
  expected[NodeIndex(BodyNode::kLeftArm)] = 2;
  expected[NodeIndex(BodyNode::kLeftHand)] = 3;
  EXPECT_EQ(Origins(HybridQuery(parts)), expected);
  const std::vector<QueryPart> reversed(parts.rbegin(), parts.rend());
  EXPECT_EQ(Origins(HybridQuery(reversed)), expected);
}

TEST(HybridQueryTest, NodesUnderNoPartAreEmpty) {
  const std::vector<int> o = Origins(HybridQuery({{BodyNode::kRightFoot, Tagged(4)}}));
  for (int n = 0; n < kNumBodyNodes; ++n) {
    EXPECT_EQ(o[n], NodeAt(n) == BodyNode::kRightFoot ? 4 : -1) << NodeName(NodeAt(n));
  }
  EXPECT_EQ(HybridQuery({}), EncodedQuery());
}

TEST(HybridQueryTest, AWholeBodyPartIsTheQueryItself) {
  EXPECT_EQ(HybridQuery({{BodyNode::kWholeBody, Tagged(5)}}), Tagged(5));
}

}  // namespace
}  // namespace motionsearch

namespace motionsearch {
namespace {

TEST(CheckHybridNodesTest, DisjointPartsPass) {
  EXPECT_TRUE(CheckHybridNodes({BodyNode::kUpperBody, BodyNode::kLowerBody}).ok());
  EXPECT_TRUE(CheckHybridNodes({BodyNode::kLeftArm, BodyNode::kRightHand, BodyNode::kLowerBody}).ok());
}

TEST(CheckHybridNodesTest, RepeatedOrNestedPartsAreRefused) {
  const absl::Status twice = CheckHybridNodes({BodyNode::kUpperBody, BodyNode::kUpperBody});
  EXPECT_EQ(twice.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(twice.message().find("parts[0] (upper_body) and parts[1] (upper_body) name the same node"),
            absl::string_view::npos)
      << twice;
  const absl::Status nested = CheckHybridNodes({BodyNode::kLeftHand, BodyNode::kLowerBody, BodyNode::kUpperBody}, "--part");
  EXPECT_EQ(nested.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(nested.message().find("--part[0] (left_hand) and --part[2] (upper_body) overlap: left_hand lies under "
                                  "upper_body"),
            absl::string_view::npos)
      << nested;
  EXPECT_FALSE(CheckHybridNodes({BodyNode::kWholeBody, BodyNode::kHead}).ok());
  EXPECT_FALSE(CheckHybridNodes({}).ok());
}

}  // namespace
}  // namespace motionsearch
