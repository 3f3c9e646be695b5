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
    m.frame_pca = IdentityPca(NodeColumns(NodeAt(n), IndexParams().features).count, 1);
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
  m.info = {"walk_03", "walk_03.bvh", 30, 9};
  for (int n = 0; n < kNumBodyNodes; ++n) m.lists[n] = {{0, 0, 5}, {1, 5, 9}};
  m.features = EmptyFeatures(FeatureLayoutOf(lib), 9, 30);
  EXPECT_TRUE(CheckMotionPatterns(m, lib).ok());
  m.lists[NodeIndex(BodyNode::kUpperBody)][1].pattern = 3;  // upper_body has 3 patterns
  absl::Status st = CheckMotionPatterns(m, lib);
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(st.message(), HasSubstr("motion walk_03 names pattern 3 of upper_body, which has 3"));
}

TEST(CheckMotionPatternsTest, NamesTheMotionWhoseFeaturesDoNotFitTheLibrary) {
  const PatternLibrary lib = SmallLibrary();  // one frame-PCA dim per node: 5 feature dims
  EncodedMotion m;
  m.info = {"run_01", "run_01.bvh", 120, 41};  // 11 frames at the canonical 30 fps
  for (int n = 0; n < kNumBodyNodes; ++n) m.lists[n] = {{0, 0, 41}};
  m.features = EmptyFeatures(FeatureLayoutOf(lib), 11, 30);
  EXPECT_TRUE(CheckMotionPatterns(m, lib).ok());
  struct Case {
    FrameFeatures features;
    std::string says;
  };
  FrameFeatures short_by_one = m.features;
  short_by_one.codes.resize(10 * 5);
  FrameFeatures wide = EmptyFeatures(FeatureLayoutOf(lib), 11, 30);
  wide.dims = 6;
  wide.codes.resize(11 * 6);
  FrameFeatures other_rate = m.features;
  other_rate.fps = 60;
  for (const Case& c : {Case{short_by_one, "hold 50 values, expected 11 frames x 5"},
                        Case{wide, "have 6 values per frame, but the library's layout has 5"},
                        Case{other_rate, "at 60 fps, but the library's canonical rate is 30"},
                        Case{{}, "are at 0 fps"}}) {
    m.features = c.features;
    const absl::Status st = CheckMotionPatterns(m, lib);
    EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss) << c.says;
    EXPECT_THAT(st.message(), HasSubstr("motion run_01 (41 frames at 120 fps)"));
    EXPECT_THAT(st.message(), HasSubstr(c.says));
  }
}

TEST(CheckEncodedQueryTest, AcceptsNoFeaturesAndRejectsFeaturesOfAnotherLayout) {
  const PatternLibrary lib = SmallLibrary();
  EncodedQuery q;
  q.lists[0] = {0, 1};
  EXPECT_TRUE(CheckEncodedQuery(q, lib).ok());
  q.features = EmptyFeatures(FeatureLayoutOf(lib), 20, 30);
  EXPECT_TRUE(CheckEncodedQuery(q, lib).ok());
  q.features.dims = 4;
  const absl::Status st = CheckEncodedQuery(q, lib);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(st.message(), HasSubstr("query features: frame features have 4 values per frame"));
}

}  // namespace
}  // namespace motionsearch
