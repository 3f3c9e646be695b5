#include "common/segment/ppca_segmenter.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include "absl/strings/str_join.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

// ---- Synthetic streams ----

// dims x k, orthonormal columns spanning a random subspace.
Eigen::MatrixXd RandomBasis(int dims, int k, std::mt19937& rng) {
  std::normal_distribution<double> normal;
  Eigen::MatrixXd g(dims, dims);
  for (int i = 0; i < g.size(); ++i) g(i) = normal(rng);
  const Eigen::MatrixXd q = Eigen::HouseholderQR<Eigen::MatrixXd>(g).householderQ();
  return q.leftCols(k);
}

// Each piece [changes[p - 1], changes[p]) (the first from 0, the last to
// rows) is unit Gaussian noise in its own random `sub_dims`-dim subspace,
// plus isotropic noise of standard deviation `noise`.
Eigen::MatrixXf SubspaceStream(const std::vector<int>& changes, int rows, int dims, uint32_t seed,
                               int sub_dims = 2, double noise = 0.05) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixXf out(rows, dims);
  Eigen::MatrixXd basis = RandomBasis(dims, sub_dims, rng);
  size_t next = 0;
  for (int f = 0; f < rows; ++f) {
    if (next < changes.size() && f == changes[next]) {
      basis = RandomBasis(dims, sub_dims, rng);
      ++next;
    }
    Eigen::VectorXd g(sub_dims), e(dims);
    for (int i = 0; i < sub_dims; ++i) g(i) = normal(rng);
    for (int i = 0; i < dims; ++i) e(i) = noise * normal(rng);
    out.row(f) = (basis * g + e).transpose().cast<float>();
  }
  return out;
}

// Each piece is a circular motion of its own angular frequency in its own
// random plane, plus isotropic noise: a joint swinging, then swinging another way.
Eigen::MatrixXf SinusoidStream(const std::vector<int>& changes, const std::vector<double>& frequencies, int rows,
                               int dims, uint32_t seed, double noise = 0.02) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixXf out(rows, dims);
  Eigen::MatrixXd plane = RandomBasis(dims, 2, rng);
  size_t piece = 0;
  for (int f = 0; f < rows; ++f) {
    if (piece < changes.size() && f == changes[piece]) {
      plane = RandomBasis(dims, 2, rng);
      ++piece;
    }
    const double phase = frequencies[piece] * f;
    Eigen::VectorXd e(dims);
    for (int i = 0; i < dims; ++i) e(i) = noise * normal(rng);
    out.row(f) = (plane * Eigen::Vector2d(std::cos(phase), std::sin(phase)) + e).transpose().cast<float>();
  }
  return out;
}

std::vector<int> Cuts(const std::vector<int>& boundaries) {
  return std::vector<int>(boundaries.begin() + 1, boundaries.end() - 1);
}

std::string Show(const std::vector<int>& v) { return "{" + absl::StrJoin(v, ", ") + "}"; }

int Distance(int cut, const std::vector<int>& changes) {
  int best = std::numeric_limits<int>::max();
  for (int c : changes) best = std::min(best, std::abs(cut - c));
  return best;
}

// Every change has a cut within `tolerance`, and at most `false_cuts` cuts are farther from every change.
void ExpectCutsAt(const std::vector<int>& boundaries, const std::vector<int>& changes, int tolerance,
                  int false_cuts = 0) {
  const std::vector<int> cuts = Cuts(boundaries);
  for (int c : changes) EXPECT_LE(Distance(c, cuts), tolerance) << "change " << c << ", cuts " << Show(cuts);
  const int stray =
      std::count_if(cuts.begin(), cuts.end(), [&](int cut) { return Distance(cut, changes) > tolerance; });
  EXPECT_LE(stray, false_cuts) << "cuts " << Show(cuts) << ", changes " << Show(changes);
}

// The boundaries' contract: 0 first, rows last, strictly increasing, every
// segment within [min_length, max_length] but for the documented exceptions.
void ExpectWellFormed(const std::vector<int>& b, int rows, const PpcaSegmenterParams& p) {
  ASSERT_GE(b.size(), 1u);
  EXPECT_EQ(b.front(), 0);
  EXPECT_EQ(b.back(), rows);
  if (rows == 0) {
    EXPECT_EQ(b.size(), 1u);
    return;
  }
  for (size_t i = 0; i + 1 < b.size(); ++i) {
    const int length = b[i + 1] - b[i];
    EXPECT_LE(length, p.max_length) << Show(b);
    const bool last = i + 2 == b.size();
    const bool short_allowed = rows < p.min_length || (last && p.max_length < 2 * p.min_length);
    if (!short_allowed) {
      EXPECT_GE(length, p.min_length) << Show(b);
    }
    EXPECT_GT(length, 0) << Show(b);
  }
}

// ---- A reference: the documented rule, recomputed from scratch at every k ----

// H(k) from a d x d covariance of frames [s, k) and its full eigen-decomposition.
double ReferenceH(const Eigen::MatrixXf& x, int s, int k, const PpcaSegmenterParams& p) {
  const int d = static_cast<int>(x.cols());
  const Eigen::MatrixXd fit = x.middleRows(s, k - s).cast<double>();
  const Eigen::RowVectorXd mean = fit.colwise().mean();
  const Eigen::MatrixXd centred = fit.rowwise() - mean;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(centred.transpose() * centred / (k - s));
  const Eigen::VectorXd lambda = es.eigenvalues().reverse().cwiseMax(0.0);
  const Eigen::MatrixXd u = es.eigenvectors().rowwise().reverse();
  int r = 0;
  double kept = 0;
  while (r < d - 1 && kept < p.variance_kept * lambda.sum()) kept += lambda(r++);
  const double sigma2 = std::max(p.min_variance, (lambda.sum() - kept) / (d - r));
  double sum = 0;
  for (int j = k; j < k + p.window; ++j) {
    const Eigen::VectorXd y = (x.row(j).cast<double>() - mean).transpose();
    double explained = 0;
    for (int i = 0; i < r; ++i) {
      const double proj = u.col(i).dot(y);
      sum += proj * proj / std::max(lambda(i), p.min_variance);
      explained += proj * proj;
    }
    sum += (y.squaredNorm() - explained) / sigma2;
  }
  return sum / (p.window * d);
}

std::vector<int> ReferenceSegment(const Eigen::MatrixXf& x, const PpcaSegmenterParams& p) {
  const int rows = static_cast<int>(x.rows());
  const int m = std::max(1, p.window / (2 * p.step));
  std::vector<int> b = {0};
  for (int s = 0; s < rows;) {
    const int last_cut = std::min(s + p.max_length, rows - p.min_length);
    std::vector<int> ks;
    std::vector<double> h;
    for (int k = s + p.min_length; k + p.window <= rows && k - m * p.step <= last_cut; k += p.step) {
      ks.push_back(k);
      h.push_back(ReferenceH(x, s, k, p));
    }
    int cut = -1;
    for (size_t j = 1; j + m < h.size() && cut < 0; ++j) {
      const double valley = *std::min_element(h.begin(), h.begin() + j);
      const double later = *std::max_element(h.begin() + j + 1, h.begin() + j + m + 1);
      if (h[j] - valley > p.threshold && h[j] >= later) cut = ks[j];
    }
    if (cut < 0 && rows - s <= p.max_length) cut = rows;
    if (cut < 0) cut = std::max(s + p.min_length, std::min(s + p.max_length, rows - p.min_length));
    b.push_back(cut);
    s = cut;
  }
  return b;
}

PpcaSegmenterParams TestParams() {
  PpcaSegmenterParams p;
  p.threshold = 5;
  p.window = 6;
  p.min_length = 8;
  p.max_length = 100;
  return p;
}

// ---- Tests ----

const std::vector<int> kChanges = {37, 81, 120, 170};
constexpr int kRows = 220;

TEST(SegmentPpcaTest, FindsSubspaceChanges) {
  for (int dims : {6, 12, 24}) {
    for (uint32_t seed : {1u, 2u, 3u, 4u}) {
      SCOPED_TRACE("dims " + std::to_string(dims) + " seed " + std::to_string(seed));
      const Eigen::MatrixXf x = SubspaceStream(kChanges, kRows, dims, seed);
      const std::vector<int> b = SegmentPpca(x, TestParams());
      ExpectWellFormed(b, kRows, TestParams());
      ExpectCutsAt(b, kChanges, 2);
    }
  }
}

TEST(SegmentPpcaTest, FindsChangesOfSwingFrequencyAndPlane) {
  const std::vector<double> frequencies = {0.30, 0.55, 0.20, 0.80, 0.40};
  for (int dims : {6, 12, 24}) {
    for (uint32_t seed : {1u, 2u, 3u}) {
      SCOPED_TRACE("dims " + std::to_string(dims) + " seed " + std::to_string(seed));
      const Eigen::MatrixXf x = SinusoidStream(kChanges, frequencies, kRows, dims, seed);
      const std::vector<int> b = SegmentPpca(x, TestParams());
      ExpectWellFormed(b, kRows, TestParams());
      ExpectCutsAt(b, kChanges, 3);
    }
  }
}

TEST(SegmentPpcaTest, AgreesWithAReferenceRecomputedFromScratch) {
  // Low thresholds too, so that many cuts depend on small differences of H.
  for (double threshold : {0.5, 2.0, 5.0}) {
    for (int step : {1, 3}) {
      for (uint32_t seed : {5u, 6u}) {
        PpcaSegmenterParams p = TestParams();
        p.threshold = threshold;
        p.step = step;
        p.max_length = 40;
        const Eigen::MatrixXf x = SubspaceStream(kChanges, kRows, 10, seed, 3, 0.2);
        EXPECT_EQ(SegmentPpca(x, p), ReferenceSegment(x, p))
            << "threshold " << threshold << " step " << step << " seed " << seed;
      }
    }
  }
}

TEST(SegmentPpcaTest, IsInvariantToRotationOfTheFeatures) {
  std::mt19937 rng(11);
  const Eigen::MatrixXf x = SubspaceStream(kChanges, kRows, 12, 7);
  const Eigen::MatrixXf rotated = (x.cast<double>() * RandomBasis(12, 12, rng)).cast<float>();
  EXPECT_EQ(SegmentPpca(x, TestParams()), SegmentPpca(rotated, TestParams()));
}

TEST(SegmentPpcaTest, StationaryStreamIsCutOnlyAtMaxLength) {
  PpcaSegmenterParams p = TestParams();
  p.max_length = 50;
  for (uint32_t seed : {1u, 2u, 3u}) {
    const Eigen::MatrixXf x = SubspaceStream({}, 300, 12, seed);
    EXPECT_EQ(SegmentPpca(x, p), (std::vector<int>{0, 50, 100, 150, 200, 250, 300})) << "seed " << seed;
    // Shorter than max_length: one segment.
    EXPECT_EQ(SegmentPpca(x.topRows(45), p), (std::vector<int>{0, 45})) << "seed " << seed;
  }
}

TEST(SegmentPpcaTest, MaxLengthCutLeavesAtLeastMinLength) {
  PpcaSegmenterParams p = TestParams();
  p.max_length = 50;
  const Eigen::MatrixXf x = SubspaceStream({}, 103, 12, 1);
  // 50, 100 would leave 3 frames; the second cut moves back to 103 - 8.
  EXPECT_EQ(SegmentPpca(x, p), (std::vector<int>{0, 50, 95, 103}));
}

TEST(SegmentPpcaTest, EmptyAndTinyStreams) {
  const PpcaSegmenterParams p = TestParams();
  EXPECT_EQ(SegmentPpca(Eigen::MatrixXf(0, 6), p), std::vector<int>{0});
  const Eigen::MatrixXf x = SubspaceStream({}, 20, 6, 3);
  for (int rows = 1; rows <= 20; ++rows) EXPECT_EQ(SegmentPpca(x.topRows(rows), p), (std::vector<int>{0, rows}));
  // One dimension: all variance is noise (no component can be kept).
  EXPECT_EQ(SegmentPpca(x.leftCols(1), p), (std::vector<int>{0, 20}));
}

TEST(SegmentPpcaTest, BoundariesAreWellFormedForAnyParameters) {
  struct Case {
    int window, step, min_length, max_length;
    double threshold;
  };
  const std::vector<Case> cases = {{6, 1, 8, 100, 5},  {6, 1, 4, 60, 0.1}, {3, 2, 8, 20, 1},  {1, 1, 2, 2, 0},
                                   {10, 4, 5, 7, 0.5}, {2, 5, 6, 9, 0.05}, {6, 1, 1, 1, 1},   {8, 3, 12, 200, 2}};
  for (const Case& c : cases) {
    PpcaSegmenterParams p;
    p.window = c.window;
    p.step = c.step;
    p.min_length = c.min_length;
    p.max_length = c.max_length;
    p.threshold = c.threshold;
    for (int rows : {0, 1, 5, 13, 64, 221}) {
      SCOPED_TRACE("case " + std::to_string(&c - cases.data()) + " rows " + std::to_string(rows));
      const Eigen::MatrixXf x = SubspaceStream({rows / 3, rows / 2}, rows, 9, rows + 1, 3, 0.3);
      ExpectWellFormed(SegmentPpca(x, p), rows, p);
    }
  }
}

TEST(SegmentPpcaTest, HigherThresholdNeverGivesMoreCuts) {
  const std::vector<double> thresholds = {0, 0.1, 0.3, 1, 3, 10, 30, 100, 1000, 1e6};
  for (uint32_t seed = 1; seed <= 8; ++seed) {
    // Noisier and fuller subspaces than above, so that low thresholds cut often.
    const Eigen::MatrixXf x = SubspaceStream(kChanges, kRows, 8, seed, 4, 0.3);
    PpcaSegmenterParams p = TestParams();
    p.max_length = 60;
    size_t previous = std::numeric_limits<size_t>::max();
    std::string counts;
    for (double threshold : thresholds) {
      p.threshold = threshold;
      const size_t cuts = SegmentPpca(x, p).size() - 2;
      counts += std::to_string(cuts) + " ";
      EXPECT_LE(cuts, previous) << "seed " << seed << ", cuts by threshold: " << counts;
      previous = cuts;
    }
  }
}

TEST(SegmentPpcaTest, ChangeNearTheEnd) {
  // A peak needs the next window / 2 evaluations of H, each a whole window:
  // a change is found if at least 1.5 windows follow it.
  const PpcaSegmenterParams p = TestParams();
  const int change = 60;
  const Eigen::MatrixXf x = SubspaceStream({change}, change + 40, 12, 9);
  ExpectCutsAt(SegmentPpca(x.topRows(change + p.window + p.window / 2 + 2), p), {change}, 2);
  // Fewer than that: the change stays inside the last segment.
  EXPECT_EQ(SegmentPpca(x.topRows(change + p.window - 1), p), (std::vector<int>{0, change + p.window - 1}));
}

TEST(SegmentPpcaTest, CutNeverLeavesAShortTail) {
  // A short window finds a change 6 frames from the end, but cutting there
  // would leave a segment shorter than min_length.
  PpcaSegmenterParams p = TestParams();
  p.window = 3;
  p.min_length = 10;
  const Eigen::MatrixXf x = SubspaceStream({60}, 80, 12, 9);
  ExpectCutsAt(SegmentPpca(x, p), {60}, 2);
  EXPECT_EQ(SegmentPpca(x.topRows(66), p), (std::vector<int>{0, 66}));
}

TEST(SegmentPpcaTest, JitterBelowMinVarianceIsNotCut) {
  // The changing stream of FindsSubspaceChanges, scaled to variances of 1e-10:
  // under the floors it is a still body part, cut only at max_length.
  const Eigen::MatrixXf x = 1e-5f * SubspaceStream(kChanges, kRows, 12, 1);
  EXPECT_EQ(SegmentPpca(x, TestParams()), (std::vector<int>{0, 100, 200, kRows}));
}

TEST(SegmentPpcaTest, StepCoarsensCutsToItsGrid) {
  PpcaSegmenterParams p = TestParams();
  p.step = 4;
  const Eigen::MatrixXf x = SubspaceStream(kChanges, kRows, 12, 2);
  const std::vector<int> b = SegmentPpca(x, p);
  ExpectWellFormed(b, kRows, p);
  ExpectCutsAt(b, kChanges, p.step + 1);
}

TEST(SegmentPpcaTest, ConstantInputGivesMaxLengthCuts) {
  PpcaSegmenterParams p = TestParams();
  p.max_length = 50;
  const Eigen::MatrixXf still = Eigen::MatrixXf::Constant(200, 24, 0.25f);
  EXPECT_EQ(SegmentPpca(still, p), (std::vector<int>{0, 50, 100, 150, 200}));
  EXPECT_EQ(SegmentPpca(Eigen::MatrixXf::Zero(200, 24), p), (std::vector<int>{0, 50, 100, 150, 200}));
}

TEST(SegmentPpcaTest, StillThenMovingIsCutWhereTheMotionStarts) {
  // A held pose (some columns exactly constant throughout), then motion.
  Eigen::MatrixXf x = SubspaceStream({}, 120, 12, 4);
  x.topRows(50).setConstant(0.5f);
  x.col(3).setConstant(-1.0f);
  const std::vector<int> b = SegmentPpca(x, TestParams());
  for (int v : b) EXPECT_GE(v, 0);
  ExpectCutsAt(b, {50}, 1);
}

TEST(SegmentPpcaTest, WideFeaturesUseTheGeneralPath) {
  // 40 dims and long fits: the span outgrows the fixed-capacity matrices.
  const Eigen::MatrixXf x = SubspaceStream(kChanges, kRows, 40, 3);
  const std::vector<int> b = SegmentPpca(x, TestParams());
  ExpectWellFormed(b, kRows, TestParams());
  ExpectCutsAt(b, kChanges, 2);
}

}  // namespace
}  // namespace motionsearch
