#include <cmath>
#include <vector>

#include "common/eval/baselines.h"
#include "common/eval/metrics.h"
#include "common/util/parallel.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

TEST(MetricsTest, AveragePrecisionOfKnownRankings) {
  EXPECT_DOUBLE_EQ(AveragePrecision({true, true, false, false}, 2), 1.0);
  // Hits at ranks 1 and 3: (1/1 + 2/3) / 2.
  EXPECT_DOUBLE_EQ(AveragePrecision({true, false, true, false}, 2), (1.0 + 2.0 / 3) / 2);
  // Hits at ranks 2 and 4: (1/2 + 2/4) / 2.
  EXPECT_DOUBLE_EQ(AveragePrecision({false, true, false, true}, 2), 0.5);
  // A relevant item missing from the ranking contributes 0.
  EXPECT_DOUBLE_EQ(AveragePrecision({true, false}, 2), 0.5);
  EXPECT_DOUBLE_EQ(AveragePrecision({false, false}, 1), 0.0);
  EXPECT_TRUE(std::isnan(AveragePrecision({true}, 0)));
}

TEST(MetricsTest, TruePositiveRatioOfTheTopN) {
  const std::vector<bool> r = {true, false, true, true, false};
  EXPECT_DOUBLE_EQ(TruePositiveRatio(r, 4), 0.75);
  EXPECT_DOUBLE_EQ(TruePositiveRatio(r, 1), 1.0);
  EXPECT_DOUBLE_EQ(TruePositiveRatio(r, 5), 0.6);
  // Places past the end of a short ranking are misses.
  EXPECT_DOUBLE_EQ(TruePositiveRatio({true}, 4), 0.25);
  EXPECT_TRUE(std::isnan(TruePositiveRatio(r, 0)));
}

TEST(MetricsTest, PercentileInterpolatesBetweenRanks) {
  const std::vector<double> v = {5, 1, 4, 2, 3};
  EXPECT_DOUBLE_EQ(Percentile(v, 50), 3);
  EXPECT_DOUBLE_EQ(Percentile(v, 0), 1);
  EXPECT_DOUBLE_EQ(Percentile(v, 100), 5);
  EXPECT_NEAR(Percentile(v, 99), 4.96, 1e-12);
  EXPECT_DOUBLE_EQ(Percentile({1, 2}, 50), 1.5);
  EXPECT_DOUBLE_EQ(Percentile({7}, 99), 7);
  EXPECT_TRUE(std::isnan(Percentile({}, 50)));
}

TEST(MetricsTest, MeanAndRanking) {
  EXPECT_DOUBLE_EQ(Mean({1, 2, 6}), 3);
  EXPECT_TRUE(std::isnan(Mean({})));
  // Ties keep index order; the excluded index is left out.
  EXPECT_EQ(RankByDistance({0.5, 0.1, 0.5, 0.0}, 3), (std::vector<int>{1, 0, 2}));
  EXPECT_EQ(RankByDistance({2, 1}, -1), (std::vector<int>{1, 0}));
}

// A smooth 2-D trajectory of `frames` frames: a circle traversed `turns` times.
Eigen::MatrixXf Circle(int frames, double turns, double radius = 1) {
  Eigen::MatrixXf m(frames, 2);
  for (int i = 0; i < frames; ++i) {
    const double t = 2 * M_PI * turns * i / (frames - 1);
    m(i, 0) = static_cast<float>(radius * std::cos(t));
    m(i, 1) = static_cast<float>(radius * std::sin(t));
  }
  return m;
}

// A straight line from (-1, 0) to (1, 0).
Eigen::MatrixXf Line(int frames) {
  Eigen::MatrixXf m(frames, 2);
  for (int i = 0; i < frames; ++i) m.row(i) << -1 + 2.0f * i / (frames - 1), 0;
  return m;
}

TEST(BaselinesTest, SampleFramesPicksTheNearestFrames) {
  FeatureMatrix f(7, 1);
  for (int i = 0; i < 7; ++i) f(i, 0) = static_cast<float>(i);
  const Eigen::MatrixXf s = SampleFrames(f, 30, 10);
  ASSERT_EQ(s.rows(), 3);
  EXPECT_EQ(s(0, 0), 0);
  EXPECT_EQ(s(1, 0), 3);
  EXPECT_EQ(s(2, 0), 6);
  EXPECT_EQ(SampleFrames(f.topRows(1), 30, 10).rows(), 1);
}

TEST(BaselinesTest, ProjectTakesSharesOnePca) {
  const ProjectedTakes p = ProjectTakes({Circle(20, 1), Line(10)}, 0.95, 1);
  EXPECT_EQ(p.pca.output_dims(), 1);
  ASSERT_EQ(p.takes.size(), 2u);
  EXPECT_EQ(p.takes[0].rows(), 20);
  EXPECT_EQ(p.takes[1].rows(), 10);
  EXPECT_EQ(p.takes[1].cols(), 1);
}

TEST(BaselinesTest, DtwOfAHandWorkedPair) {
  Eigen::MatrixXf a(3, 1), b(2, 1);
  a << 0, 1, 2;
  b << 0, 2;
  // Cheapest path (0,0) (1,0) (2,1) or (0,0) (1,1) (2,1): cost 0 + 1 + 0 over 3 cells.
  EXPECT_NEAR(DtwDistance(a, b, 0.2), 1.0 / 3, 1e-9);
  EXPECT_NEAR(DtwDistance(b, a, 0.2), 1.0 / 3, 1e-9);
}

TEST(BaselinesTest, DtwPrefersATimeStretchedCopy) {
  const Eigen::MatrixXf a = Circle(40, 1);
  EXPECT_EQ(DtwDistance(a, a, 0.2), 0.0);
  const double stretched = DtwDistance(a, Circle(60, 1), 0.2);
  const double different = DtwDistance(a, Line(40), 0.2);
  EXPECT_LT(stretched, 0.1);
  EXPECT_LT(stretched, different);
}

TEST(BaselinesTest, WindowVectorsFlattenFrameByFrame) {
  Eigen::MatrixXf f(5, 2);
  for (int i = 0; i < 5; ++i) f.row(i) << i, 10 * i;
  const Eigen::MatrixXf w = WindowVectors(f, 2, 2);
  ASSERT_EQ(w.cols(), 2);  // starts 0 and 2; frame 4 starts no full window
  EXPECT_EQ(w.col(1), (Eigen::Vector4f() << 2, 20, 3, 30).finished());
  // Shorter than one window: one window, padded with the last frame.
  const Eigen::MatrixXf p = WindowVectors(f.middleRows(1, 1), 3, 2);
  ASSERT_EQ(p.cols(), 1);
  EXPECT_EQ(p.col(0), (Eigen::VectorXf(6) << 1, 10, 1, 10, 1, 10).finished());
}

TEST(BaselinesTest, WindowNnPrefersATimeStretchedCopy) {
  const WindowNnBaseline nn({Circle(40, 1), Circle(48, 1), Line(40)}, 10, 5);
  EXPECT_EQ(nn.num_takes(), 3);
  const std::vector<double> d = nn.Distances(Circle(40, 1));
  EXPECT_EQ(d[0], 0.0);
  EXPECT_LT(d[1], d[2]);
}

TEST(BaselinesTest, SubsequenceDtwOfAHandWorkedPair) {
  Eigen::MatrixXf query(2, 1), take(5, 1);
  query << 1, 2;
  take << 5, 1, 2, 2, 9;
  // (0,1) (1,2) costs 0, and so does going on to (1,3): the earliest end wins.
  SubsequenceMatch m = SubsequenceDtw(query, take);
  EXPECT_EQ(m.distance, 0.0);
  EXPECT_EQ(m.begin, 1);
  EXPECT_EQ(m.end, 3);  // the earliest of the equal ends
  // Off by one everywhere: cost 1 per query frame.
  m = SubsequenceDtw(query, (Eigen::MatrixXf(3, 1) << 0, 3, 7).finished());
  EXPECT_NEAR(m.distance, 1.0, 1e-9);
  EXPECT_EQ(m.begin, 0);
  EXPECT_EQ(m.end, 2);
  EXPECT_TRUE(std::isinf(SubsequenceDtw(query, Eigen::MatrixXf(0, 1)).distance));
}

TEST(BaselinesTest, SubsequenceDtwFindsAStretchedPieceInsideALongerTake) {
  // A line, then a circle, then a line; the query is the circle at another speed.
  const Eigen::MatrixXf circle = Circle(30, 1);
  Eigen::MatrixXf take(90, 2);
  take << Line(30).array() + 3, circle, Line(30).array() - 3;
  const SubsequenceMatch m = SubsequenceDtw(Circle(40, 1), take);
  EXPECT_LT(m.distance, 0.1);
  EXPECT_NEAR(m.begin, 30, 1);
  EXPECT_NEAR(m.end, 60, 1);
  // Whole-take DTW of the same pair is far worse: the lines must be aligned too.
  EXPECT_GT(DtwDistance(Circle(40, 1), take, 0.2), 5 * m.distance);
  const DtwBaseline dtw({Line(20), take}, 0.2);
  const std::vector<SubsequenceMatch> all = dtw.Subsequences(Circle(40, 1));
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[1].distance, m.distance);
  EXPECT_LT(all[1].distance, all[0].distance);
}

TEST(BaselinesTest, WindowNnLocatesByTheBestWindow) {
  Eigen::MatrixXf take(60, 2);
  take << Line(20).array() + 3, Circle(20, 1), Line(20).array() - 3;
  const WindowNnBaseline nn({Line(30), take}, 10, 5);
  // The query is frames 15-39 of the take, its windows the take's from 15 on: placed at 15.
  Eigen::MatrixXf query(25, 2);
  query << take.middleRows(15, 25);
  const std::vector<SubsequenceMatch> where = nn.Locate(query);
  ASSERT_EQ(where.size(), 2u);
  EXPECT_EQ(where[1].distance, 0.0);
  EXPECT_EQ(where[1].begin, 15);
  EXPECT_EQ(where[1].end, 40);
  EXPECT_GT(where[0].distance, 0.0);
  // Clipped to the take.
  EXPECT_LE(where[0].end, 30);
  EXPECT_EQ(nn.Distances(query), (std::vector<double>{where[0].distance, where[1].distance}));
}

// Takes of different lengths and shapes, in 3 dims.
std::vector<Eigen::MatrixXf> MixedTakes() {
  std::vector<Eigen::MatrixXf> takes;
  for (int i = 0; i < 9; ++i) {
    Eigen::MatrixXf m(15 + 7 * i, 3);
    for (int f = 0; f < m.rows(); ++f) m.row(f) << std::sin(0.3 * f * (1 + i % 3)), std::cos(0.2 * f + i), 0.1f * i;
    takes.push_back(m);
  }
  return takes;
}

// Every take's distances to all takes, queries spread over `threads` threads.
template <typename Baseline>
std::vector<std::vector<double>> AllDistances(const Baseline& b, const std::vector<Eigen::MatrixXf>& takes,
                                              int threads) {
  std::vector<std::vector<double>> out(takes.size());
  ParallelFor(static_cast<int64_t>(takes.size()), threads, [&](int64_t q) { out[q] = b.Distances(takes[q]); });
  return out;
}

TEST(BaselinesTest, DistancesDoNotDependOnTheThreadCount) {
  const std::vector<Eigen::MatrixXf> takes = MixedTakes();
  const DtwBaseline dtw(takes, 0.2);
  const WindowNnBaseline nn(takes, 10, 5);
  EXPECT_EQ(AllDistances(dtw, takes, 1), AllDistances(dtw, takes, 3));
  EXPECT_EQ(AllDistances(nn, takes, 1), AllDistances(nn, takes, 3));
  for (size_t q = 0; q < takes.size(); ++q) {
    EXPECT_EQ(dtw.Distances(takes[q])[q], 0.0);
    EXPECT_EQ(nn.Distances(takes[q])[q], 0.0);
  }
}

}  // namespace
}  // namespace motionsearch
