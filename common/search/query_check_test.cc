#include "common/search/query_check.h"

#include "common/body/features.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

// An identity projection of the given dims: the check never applies it.
Pca IdentityPca(int in, int out) {
  Pca p;
  p.mean = Eigen::VectorXf::Zero(in);
  p.components = Eigen::MatrixXf::Identity(in, out);
  p.variances = Eigen::VectorXf::Ones(out);
  p.total_variance = in;
  return p;
}

// Node n has n + 2 patterns on a line.
PatternLibrary SmallLibrary() {
  std::array<NodeModel, kNumBodyNodes> nodes;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    NodeModel& m = nodes[n];
    m.frame_pca = IdentityPca(NodeColumns(NodeAt(n)).count, 1);
    m.reference_length = 2;
    m.segment_pca = IdentityPca(2, 1);
    m.patterns.resize(n + 2, 1);
    for (int p = 0; p < n + 2; ++p) m.patterns(p, 0) = static_cast<float>(p);
    m.pattern_counts.assign(n + 2, 1);
  }
  absl::StatusOr<PatternLibrary> lib = PatternLibrary::Create(IndexParams(), std::move(nodes));
  EXPECT_TRUE(lib.ok()) << lib.status();
  return *std::move(lib);
}

TEST(CheckEncodedQueryTest, AcceptsIdsInsideEveryNodesLibrary) {
  const PatternLibrary lib = SmallLibrary();
  EncodedQuery q;
  for (int n = 0; n < kNumBodyNodes; ++n) q.lists[n] = {0, n + 1, 0};
  EXPECT_TRUE(CheckEncodedQuery(q, lib).ok());
  EXPECT_TRUE(CheckEncodedQuery(EncodedQuery{}, lib).ok());  // empty lists score 0
}

TEST(CheckEncodedQueryTest, RejectsIdsOutsideTheLibraryNamingNodeAndPosition) {
  const PatternLibrary lib = SmallLibrary();
  EncodedQuery q;
  q.lists[NodeIndex(BodyNode::kWholeBody)] = {0, 1, 2};  // whole_body has 2 patterns
  absl::Status st = CheckEncodedQuery(q, lib);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(st.message(), HasSubstr("whole_body, position 2: pattern 2"));
  EXPECT_THAT(st.message(), HasSubstr("patterns 0 to 1"));
  q = {};
  q.lists[NodeIndex(BodyNode::kHead)] = {-1};
  EXPECT_EQ(CheckEncodedQuery(q, lib).code(), absl::StatusCode::kInvalidArgument);
}

TEST(CheckEncodedQueryTest, RejectsAQueryWhoseTablesWouldBeTooLarge) {
  const PatternLibrary lib = SmallLibrary();
  EncodedQuery q;
  // right_foot has 19 patterns: 19 x length entries.
  q.lists[NodeIndex(BodyNode::kRightFoot)].assign(kMaxQueryTableEntries / 19 + 1, 0);
  absl::Status st = CheckEncodedQuery(q, lib);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(st.message(), HasSubstr("too long"));
}

TEST(CheckMotionPatternsTest, NamesTheMotionAndNodeOfAForeignPattern) {
  const PatternLibrary lib = SmallLibrary();
  EncodedMotion m;
  m.info.id = "walk_03";
  for (int n = 0; n < kNumBodyNodes; ++n) m.lists[n] = {{0, 0, 5}, {1, 5, 9}};
  EXPECT_TRUE(CheckMotionPatterns(m, lib).ok());
  m.lists[NodeIndex(BodyNode::kUpperBody)][1].pattern = 3;  // upper_body has 3 patterns
  absl::Status st = CheckMotionPatterns(m, lib);
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(st.message(), HasSubstr("motion walk_03 names pattern 3 of upper_body, which has 3"));
}

}  // namespace
}  // namespace motionsearch
