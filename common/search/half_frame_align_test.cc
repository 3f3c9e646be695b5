// AlignOnHalfFrames against a plain reference written here: the alignment
// docs/refinement.md describes (half-frame rows, steps 1 to 4, open begin
// and end, the sum of squared distances, shortest step and earliest end on
// a tie), in doubles, distance by distance.
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "common/search/half_frame_align.h"
#include "common/search/refine.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The reference's last program row: for every half-frame row, the least
// cost of a path ending there and where that path starts.
struct ReferenceRow {
  std::vector<double> cost;
  std::vector<int> start;
  bool gave_up = false;
};

ReferenceRow ReferenceAlign(const std::vector<float>& query, const std::vector<float>& rows, int dims,
                            double give_up_above = kInf) {
  const int n = static_cast<int>(query.size()) / dims;
  const int m = static_cast<int>(rows.size()) / dims;
  const int half_rows = 2 * m - 1;
  std::vector<double> take(static_cast<size_t>(half_rows) * dims);
  for (int k = 0; k < half_rows; ++k) {
    for (int d = 0; d < dims; ++d) {
      const double a = rows[static_cast<size_t>(k / 2) * dims + d];
      const double b = rows[static_cast<size_t>((k + 1) / 2) * dims + d];
      take[static_cast<size_t>(k) * dims + d] = 0.5 * (a + b);
    }
  }
  const auto distance = [&](int i, int k) {
    double sum = 0;
    for (int d = 0; d < dims; ++d) {
      const double diff = query[static_cast<size_t>(i) * dims + d] - take[static_cast<size_t>(k) * dims + d];
      sum += diff * diff;
    }
    return sum;
  };
  ReferenceRow previous{std::vector<double>(half_rows, kInf), std::vector<int>(half_rows, 0)};
  for (int i = 0; i < n; ++i) {
    ReferenceRow current{std::vector<double>(half_rows, kInf), std::vector<int>(half_rows, 0)};
    double least_in_row = kInf;
    for (int k = 0; k < half_rows; ++k) {
      double least = i == 0 ? 0 : kInf;
      int start = k;
      for (int step = 1; i > 0 && step <= 4 && step <= k; ++step) {
        if (previous.cost[k - step] < least) {
          least = previous.cost[k - step];
          start = previous.start[k - step];
        }
      }
      current.cost[k] = least + distance(i, k);
      current.start[k] = start;
      least_in_row = std::min(least_in_row, current.cost[k]);
    }
    if (least_in_row > give_up_above) return {{}, {}, true};
    previous = std::move(current);
  }
  return previous;
}

// The reference's best end: the cheapest, the earliest on a tie.
int BestEnd(const ReferenceRow& row) {
  int best = -1;
  for (size_t k = 0; k < row.cost.size(); ++k) {
    if (row.cost[k] < kInf && (best < 0 || row.cost[k] < row.cost[best])) best = static_cast<int>(k);
  }
  return best;
}

// The fast alignment ends where the reference's best path does, or where
// another path ends whose reference cost is within rounding of the best
// (and then starts where that path does); its cost is the reference's
// within 1e-5 of it.
void ExpectMatchesReference(const std::vector<float>& query, const std::vector<float>& rows, int dims) {
  const int n = static_cast<int>(query.size()) / dims;
  const ReferenceRow reference = ReferenceAlign(query, rows, dims);
  const FrameAlignment fast = AlignOnHalfFrames(query, rows, dims);
  const int end = BestEnd(reference);
  ASSERT_EQ(fast.found, end >= 0);
  if (!fast.found) return;
  const double best = reference.cost[end];
  const double tolerance = 1e-5 * best + 1e-12;
  EXPECT_NEAR(fast.cost, best, tolerance) << "n " << n << ", rows " << rows.size() / dims;
  ASSERT_GE(fast.last, 0);
  ASSERT_LT(fast.last, static_cast<int>(reference.cost.size()));
  if (fast.last != end) {
    EXPECT_NEAR(reference.cost[fast.last], best, 2 * tolerance) << "another end";
  }
  EXPECT_EQ(fast.first, reference.start[fast.last]);
}

// A smooth random motion in `dims` dimensions: per dimension a sum of three
// sines of random rates and phases, at time t.
struct SmoothMotion {
  std::vector<double> rate, phase, amplitude;
  SmoothMotion(int dims, std::mt19937* random) {
    std::uniform_real_distribution<double> uniform(0, 1);
    for (int v = 0; v < 3 * dims; ++v) {
      rate.push_back(0.02 + 0.3 * uniform(*random));
      phase.push_back(6.3 * uniform(*random));
      amplitude.push_back(0.2 + uniform(*random));
    }
  }
  // Frames at times begin, begin + step, ..., quantized as frame features
  // are (features.h): codes of 1/40 unit, so near-identical frames cost
  // about what a re-encoded excerpt's do.
  std::vector<float> Frames(int dims, double begin, double step, int frames) const {
    std::vector<float> out;
    for (int f = 0; f < frames; ++f) {
      const double t = begin + f * step;
      for (int d = 0; d < dims; ++d) {
        double v = 0;
        for (int s = 0; s < 3; ++s) v += amplitude[3 * d + s] * std::sin(rate[3 * d + s] * t + phase[3 * d + s]);
        out.push_back(static_cast<float>(std::round(v * 40) / 40));
      }
    }
    return out;
  }
};

TEST(AlignOnHalfFramesTest, MatchesTheReferenceOnRandomRows) {
  std::mt19937 random(15);
  std::normal_distribution<float> normal(0, 1);
  for (int trial = 0; trial < 30; ++trial) {
    const int dims = 1 + trial % 20;
    const int n = 1 + static_cast<int>(random() % 60);
    const int m = 1 + static_cast<int>(random() % 150);
    std::vector<float> query(static_cast<size_t>(n) * dims), rows(static_cast<size_t>(m) * dims);
    for (float& v : query) v = normal(random);
    for (float& v : rows) v = 3 + normal(random);  // off the origin: the centring matters
    ExpectMatchesReference(query, rows, dims);
  }
}

TEST(AlignOnHalfFramesTest, MatchesTheReferenceOnExcerptsOfSmoothMotion) {
  // The case refinement exists for: an excerpt of the take itself, at
  // another tempo and off the take's frame grid, whose costs are near zero
  // (where rounding relative to the rows' norms, as a cost from dot
  // products would have, would exceed 1e-5 of the cost).
  std::mt19937 random(1715);
  constexpr int kDims = 20;
  for (int trial = 0; trial < 8; ++trial) {
    const SmoothMotion motion(kDims, &random);
    const double speed = std::vector<double>{1.0, 0.75, 1.33, 0.5, 2.0, 1.1, 0.9, 1.0}[trial];
    const double offset = trial % 2 == 0 ? 0.5 : 0.0;
    const std::vector<float> take = motion.Frames(kDims, 0, 1, 700);
    const std::vector<float> query = motion.Frames(kDims, 250 + offset, speed, 100);
    ExpectMatchesReference(query, take, kDims);
    const FrameAlignment fast = AlignOnHalfFrames(query, take, kDims);
    ASSERT_TRUE(fast.found);
    // Half-frame rows: 2 x the take frame where the excerpt starts.
    EXPECT_NEAR(fast.first, 2 * (250 + offset), 1.0) << "speed " << speed;
    // And another motion's frames: costs far from zero.
    const SmoothMotion other(kDims, &random);
    ExpectMatchesReference(query, other.Frames(kDims, 0, 1, 400), kDims);
  }
}

TEST(AlignOnHalfFramesTest, GivesUpWhereTheReferenceDoes) {
  std::mt19937 random(3);
  constexpr int kDims = 20;
  const SmoothMotion motion(kDims, &random), other(kDims, &random);
  const std::vector<float> query = motion.Frames(kDims, 100.5, 1.2, 80);
  const std::vector<float> take = other.Frames(kDims, 0, 1, 300);
  const ReferenceRow reference = ReferenceAlign(query, take, kDims);
  const double best = reference.cost[BestEnd(reference)];
  // Just below the best path's cost: every path costs more by the end.
  EXPECT_TRUE(ReferenceAlign(query, take, kDims, best * 0.999).gave_up);
  const FrameAlignment below = AlignOnHalfFrames(query, take, kDims, best * 0.999);
  EXPECT_TRUE(below.gave_up);
  EXPECT_FALSE(below.found);
  // Just above: the same answer as without a bound.
  const FrameAlignment above = AlignOnHalfFrames(query, take, kDims, best * 1.001);
  const FrameAlignment unbounded = AlignOnHalfFrames(query, take, kDims);
  EXPECT_FALSE(above.gave_up);
  ASSERT_TRUE(above.found);
  EXPECT_EQ(above.first, unbounded.first);
  EXPECT_EQ(above.last, unbounded.last);
  EXPECT_EQ(above.cost, unbounded.cost);
}

TEST(AlignOnHalfFramesTest, EdgesAsAlignSubsequence) {
  constexpr int kDims = 3;
  const std::vector<float> one_row = {1, 2, 3};
  // One canonical row is one half-frame row: a one-frame query only.
  FrameAlignment m = AlignOnHalfFrames({1, 2, 4}, one_row, kDims);
  ASSERT_TRUE(m.found);
  EXPECT_EQ(m.first, 0);
  EXPECT_EQ(m.last, 0);
  EXPECT_NEAR(m.cost, 1.0, 1e-6);
  // Two query frames need two half-frame rows (two canonical rows give 3).
  EXPECT_FALSE(AlignOnHalfFrames({1, 2, 3, 1, 2, 3}, one_row, kDims).found);
  EXPECT_TRUE(AlignOnHalfFrames({1, 2, 3, 1, 2, 3}, {1, 2, 3, 3, 2, 1}, kDims).found);
  EXPECT_FALSE(AlignOnHalfFrames({}, one_row, kDims).found);
  EXPECT_FALSE(AlignOnHalfFrames(one_row, {}, kDims).found);
  EXPECT_FALSE(AlignOnHalfFrames(one_row, one_row, 0).found);
  // A half-frame between two rows is their mean: a query frame there costs 0.
  m = AlignOnHalfFrames({2, 2, 2}, {1, 1, 1, 3, 3, 3}, kDims);
  ASSERT_TRUE(m.found);
  EXPECT_EQ(m.last, 1);
  EXPECT_NEAR(m.cost, 0.0, 1e-6);
}

TEST(AlignOnHalfFramesTest, TheAvx2AndBaselineBuildsAgreeBitForBit) {
  if (!CpuHasAvx2()) GTEST_SKIP() << "this CPU has no AVX2: only the baseline build runs here";
  std::mt19937 random(99);
  constexpr int kDims = 20;
  for (int trial = 0; trial < 12; ++trial) {
    const SmoothMotion motion(kDims, &random);
    const int m = 1 + static_cast<int>(random() % 900);
    const int n = 1 + static_cast<int>(random() % 200);
    const std::vector<float> take = motion.Frames(kDims, 0, 1, m);
    const std::vector<float> query = motion.Frames(kDims, 0.37 * m + 0.5, 0.8 + 0.05 * trial, n);
    for (const double bound : {kInf, 0.5 * n}) {
      const FrameAlignment a = AlignOnHalfFramesWith(AlignCode::kAvx2, query, take, kDims, bound);
      const FrameAlignment b = AlignOnHalfFramesWith(AlignCode::kBaseline, query, take, kDims, bound);
      EXPECT_EQ(a.found, b.found);
      EXPECT_EQ(a.gave_up, b.gave_up);
      EXPECT_EQ(a.first, b.first);
      EXPECT_EQ(a.last, b.last);
      EXPECT_EQ(a.cost, b.cost) << "trial " << trial;  // exactly, not near
    }
  }
}

}  // namespace
}  // namespace motionsearch
