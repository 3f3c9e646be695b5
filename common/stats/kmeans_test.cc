#include "common/stats/kmeans.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <set>
#include <vector>

#include "common/stats/kmeans_internal.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

constexpr double kNoBound = std::numeric_limits<double>::infinity();

// Test data from a fixed generator, converted by hand so it is the same with
// every standard library.
class Random {
 public:
  explicit Random(uint64_t seed) : rng_(seed) {}
  double Uniform() { return static_cast<double>(rng_() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  double Gaussian() {  // Box-Muller
    const double radius = std::sqrt(-2 * std::log(1 - Uniform()));
    return radius * std::cos(2 * std::numbers::pi * Uniform());
  }
  int Index(int n) { return std::min(n - 1, static_cast<int>(Uniform() * n)); }

 private:
  std::mt19937_64 rng_;
};

RowMatrixXf UniformPoints(int n, int d, uint64_t seed) {
  Random random(seed);
  RowMatrixXf points(n, d);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < d; ++j) points(i, j) = static_cast<float>(random.Uniform(0, 10));
  }
  return points;
}

// `blobs` Gaussian blobs of `per_blob` points each, blob b's points in rows
// [b * per_blob, (b + 1) * per_blob); blob centers drawn in [0, box)^d.
RowMatrixXf GaussianBlobs(int blobs, int per_blob, int d, double box, double sigma, uint64_t seed) {
  Random random(seed);
  RowMatrixXf points(blobs * per_blob, d);
  for (int b = 0; b < blobs; ++b) {
    std::vector<double> center(d);
    for (double& c : center) c = random.Uniform(0, box);
    for (int p = 0; p < per_blob; ++p) {
      for (int j = 0; j < d; ++j) {
        points(b * per_blob + p, j) = static_cast<float>(center[j] + sigma * random.Gaussian());
      }
    }
  }
  return points;
}

double SquaredDistance(const float* x, const float* c, int d) {
  double sum = 0;
  for (int j = 0; j < d; ++j) {
    const double t = static_cast<double>(x[j]) - c[j];
    sum += t * t;
  }
  return sum;
}

double SquaredDistance(const RowMatrixXf& points, int i, const RowMatrixXf& centers, int j) {
  return SquaredDistance(points.row(i).data(), centers.row(j).data(), static_cast<int>(points.cols()));
}

// Per cluster: RMS distance of its members to its center, recomputed here.
std::vector<double> RecomputeErrors(const RowMatrixXf& points, const Clustering& result) {
  const int k = static_cast<int>(result.centers.rows());
  std::vector<double> sum(k, 0.0);
  std::vector<int> count(k, 0);
  for (int i = 0; i < points.rows(); ++i) {
    const int c = result.assignment[i];
    sum[c] += SquaredDistance(points, i, result.centers, c);
    ++count[c];
  }
  std::vector<double> errors(k);
  for (int c = 0; c < k; ++c) errors[c] = count[c] == 0 ? 0.0 : std::sqrt(sum[c] / count[c]);
  return errors;
}

// The invariants every result must satisfy: sizes, no empty cluster, errors
// as defined, every point with its nearest center (brute force, double; the
// engine decides in float, hence the relative tolerance).
void ExpectValid(const RowMatrixXf& points, const Clustering& result) {
  const int n = static_cast<int>(points.rows());
  const int k = static_cast<int>(result.centers.rows());
  ASSERT_GE(k, 1);
  ASSERT_EQ(result.centers.cols(), points.cols());
  ASSERT_EQ(static_cast<int>(result.assignment.size()), n);
  ASSERT_EQ(static_cast<int>(result.errors.size()), k);
  std::vector<int> count(k, 0);
  for (int c : result.assignment) {
    ASSERT_GE(c, 0);
    ASSERT_LT(c, k);
    ++count[c];
  }
  for (int c = 0; c < k; ++c) EXPECT_GT(count[c], 0) << "empty cluster " << c;

  const std::vector<double> errors = RecomputeErrors(points, result);
  for (int c = 0; c < k; ++c) EXPECT_NEAR(result.errors[c], errors[c], 1e-9 * (1 + errors[c])) << c;
  EXPECT_EQ(result.max_error, *std::max_element(result.errors.begin(), result.errors.end()));

  for (int i = 0; i < n; ++i) {
    const double own = SquaredDistance(points, i, result.centers, result.assignment[i]);
    for (int c = 0; c < k; ++c) {
      ASSERT_LE(own, SquaredDistance(points, i, result.centers, c) * (1 + 1e-5) + 1e-12)
          << "point " << i << " is nearer center " << c << " than its own " << result.assignment[i];
    }
  }
}

void ExpectIdentical(const Clustering& a, const Clustering& b) {
  ASSERT_EQ(a.centers.rows(), b.centers.rows());
  EXPECT_TRUE(a.centers == b.centers);
  EXPECT_EQ(a.assignment, b.assignment);
  EXPECT_EQ(a.errors, b.errors);
  EXPECT_EQ(a.max_error, b.max_error);
  EXPECT_EQ(a.steps, b.steps);
}

TEST(AdaptiveKMeansTest, RecoversWellSeparatedBlobs) {
  constexpr int kBlobs = 6;
  constexpr int kPerBlob = 100;
  const RowMatrixXf points = GaussianBlobs(kBlobs, kPerBlob, 3, 100, 0.5, 7);
  AdaptiveKMeansParams params;
  params.initial_k = kBlobs;
  params.max_error = 2;
  const Clustering result = AdaptiveKMeans(points, params);
  ExpectValid(points, result);
  ASSERT_EQ(result.centers.rows(), kBlobs);
  EXPECT_EQ(result.steps, 1);
  EXPECT_LE(result.max_error, params.max_error);
  std::set<int> used;
  for (int b = 0; b < kBlobs; ++b) {
    const int cluster = result.assignment[b * kPerBlob];
    used.insert(cluster);
    Eigen::RowVectorXd mean = Eigen::RowVectorXd::Zero(3);
    for (int p = 0; p < kPerBlob; ++p) {
      EXPECT_EQ(result.assignment[b * kPerBlob + p], cluster) << "blob " << b << " split";
      mean += points.row(b * kPerBlob + p).cast<double>();
    }
    mean /= kPerBlob;
    EXPECT_TRUE(result.centers.row(cluster).cast<double>().isApprox(mean, 1e-6)) << "blob " << b;
  }
  EXPECT_EQ(used.size(), static_cast<size_t>(kBlobs));
}

TEST(AdaptiveKMeansTest, GrowsUntilEveryClusterMeetsTheBound) {
  const RowMatrixXf points = GaussianBlobs(12, 150, 4, 30, 1.0, 11);
  AdaptiveKMeansParams params;
  params.initial_k = 3;
  params.max_error = 1.5;
  const Clustering result = AdaptiveKMeans(points, params);
  ExpectValid(points, result);
  EXPECT_GT(result.centers.rows(), params.initial_k);
  EXPECT_GT(result.steps, 1);
  EXPECT_LT(result.centers.rows(), params.max_k);
  for (double e : RecomputeErrors(points, result)) EXPECT_LE(e, params.max_error);
  EXPECT_LE(result.max_error, params.max_error);
}

TEST(AdaptiveKMeansTest, StopsAtMaxKWithTheBoundUnmet) {
  const RowMatrixXf points = UniformPoints(2000, 3, 5);
  AdaptiveKMeansParams params;
  params.initial_k = 2;
  params.max_error = 0.1;
  params.max_k = 7;
  const Clustering result = AdaptiveKMeans(points, params);
  ExpectValid(points, result);
  EXPECT_EQ(result.centers.rows(), 7);
  EXPECT_GT(result.max_error, params.max_error);
  EXPECT_GT(result.steps, 1);
}

TEST(AdaptiveKMeansTest, BoundHoldsOnUniformDataInManyDimensions) {
  const RowMatrixXf points = UniformPoints(3000, 20, 17);
  AdaptiveKMeansParams params;
  params.initial_k = 10;
  params.max_error = 11;
  params.threads = 2;
  const Clustering result = AdaptiveKMeans(points, params);
  ExpectValid(points, result);
  EXPECT_GT(result.centers.rows(), params.initial_k);
  EXPECT_LE(result.max_error, params.max_error);
}

TEST(AdaptiveKMeansTest, OneDimension) {
  const RowMatrixXf points = UniformPoints(1000, 1, 23);  // values in [0, 10)
  AdaptiveKMeansParams params;
  params.initial_k = 2;
  params.max_error = 0.2;
  const Clustering result = AdaptiveKMeans(points, params);
  ExpectValid(points, result);
  EXPECT_LE(result.max_error, params.max_error);
  // Uniform data: a cluster of width w has RMS error w / sqrt(12), so about
  // 10 / (0.2 * sqrt(12)) ~ 15 clusters are needed, at least.
  EXPECT_GE(result.centers.rows(), 14);
}

TEST(AdaptiveKMeansTest, DeterministicAcrossRunsAndThreadCounts) {
  const RowMatrixXf points = GaussianBlobs(40, 200, 8, 20, 1.0, 3);  // 8,000 points: several tasks
  AdaptiveKMeansParams params;
  params.initial_k = 5;
  params.max_error = 2.6;
  params.seed = 99;
  params.threads = 1;
  const Clustering one = AdaptiveKMeans(points, params);
  ExpectValid(points, one);
  EXPECT_GT(one.steps, 1);
  ExpectIdentical(one, AdaptiveKMeans(points, params));
  for (int threads : {2, 3, 8}) {
    params.threads = threads;
    SCOPED_TRACE(threads);
    ExpectIdentical(one, AdaptiveKMeans(points, params));
  }
  params.threads = 1;
  params.seed = 100;
  const Clustering other_seed = AdaptiveKMeans(points, params);
  ExpectValid(points, other_seed);
  EXPECT_FALSE(other_seed.centers.rows() == one.centers.rows() && other_seed.centers == one.centers);
}

// Fewer distinct points than initial_k: each distinct point is a center.
void ExpectEveryPointItsOwnCenter(const RowMatrixXf& points, int expected_k) {
  AdaptiveKMeansParams params;
  params.initial_k = 10;
  const Clustering result = AdaptiveKMeans(points, params);
  ExpectValid(points, result);
  EXPECT_EQ(result.centers.rows(), expected_k);
  EXPECT_EQ(result.max_error, 0);
  for (int i = 0; i < points.rows(); ++i) EXPECT_TRUE(result.centers.row(result.assignment[i]) == points.row(i)) << i;
}

TEST(AdaptiveKMeansTest, FewerPointsThanK) { ExpectEveryPointItsOwnCenter(UniformPoints(5, 3, 1), 5); }

TEST(AdaptiveKMeansTest, DuplicatesCountOnce) {
  const RowMatrixXf distinct = UniformPoints(4, 2, 2);
  RowMatrixXf points(12, 2);
  for (int i = 0; i < 12; ++i) points.row(i) = distinct.row(i % 4);
  ExpectEveryPointItsOwnCenter(points, 4);
}

TEST(AdaptiveKMeansTest, SinglePoint) {
  RowMatrixXf points(1, 4);
  points << 1, -2, 3, 0.5f;
  const Clustering result = AdaptiveKMeans(points, AdaptiveKMeansParams());
  ExpectValid(points, result);
  ASSERT_EQ(result.centers.rows(), 1);
  EXPECT_TRUE(result.centers.row(0) == points.row(0));
  EXPECT_EQ(result.assignment, std::vector<int>{0});
  EXPECT_EQ(result.max_error, 0);
}

// Many copies of few values, with K below their count: growth must stop at
// the number of distinct points without creating empty clusters.
TEST(AdaptiveKMeansTest, GrowthStopsAtDistinctPoints) {
  const RowMatrixXf values = UniformPoints(20, 3, 4);
  Random random(8);
  RowMatrixXf points(600, 3);
  for (int i = 0; i < 600; ++i) points.row(i) = values.row(random.Index(20));
  AdaptiveKMeansParams params;
  params.initial_k = 3;
  params.max_error = 0;
  const Clustering result = AdaptiveKMeans(points, params);
  ExpectValid(points, result);
  EXPECT_EQ(result.centers.rows(), 20);
  EXPECT_EQ(result.max_error, 0);
}

// With no Lloyd iterations the placement of new centers can be seen: the
// clusters over the bound, worst first, each get one at their farthest member.
TEST(AdaptiveKMeansTest, NewCentersGoToFarthestMembersOfWorstClusters) {
  const RowMatrixXf points = UniformPoints(500, 2, 6);
  AdaptiveKMeansParams params;
  params.initial_k = 2;
  params.max_error = 0.1;
  params.max_iterations = 0;
  params.max_k = 2;
  const Clustering before = AdaptiveKMeans(points, params);
  ASSERT_EQ(before.centers.rows(), 2);
  ASSERT_GT(std::min(before.errors[0], before.errors[1]), params.max_error);
  params.max_k = 4;
  params.growth = 2;
  const Clustering after = AdaptiveKMeans(points, params);
  ExpectValid(points, after);
  ASSERT_EQ(after.centers.rows(), 4);
  EXPECT_EQ(after.steps, 2);
  EXPECT_TRUE(after.centers.topRows(2) == before.centers);

  const int worst = before.errors[0] >= before.errors[1] ? 0 : 1;
  for (int turn = 0; turn < 2; ++turn) {
    const int cluster = turn == 0 ? worst : 1 - worst;
    int farthest = -1;
    double farthest_sq = -1;
    for (int i = 0; i < points.rows(); ++i) {
      if (before.assignment[i] != cluster) continue;
      const double sq = SquaredDistance(points, i, before.centers, cluster);
      if (sq > farthest_sq) {
        farthest_sq = sq;
        farthest = i;
      }
    }
    EXPECT_TRUE(after.centers.row(2 + turn) == points.row(farthest)) << "turn " << turn;
  }
}

// Plain Lloyd, written independently: nearest center by brute force (lowest
// index on ties), means summed in point order, an empty cluster's center
// moved onto the point farthest from its center (lowest index on ties;
// never a point already at its center or a copy of one chosen this round),
// iterations until the assignment stops changing, empty clusters then dropped.
class ReferenceLloyd {
 public:
  explicit ReferenceLloyd(const RowMatrixXf& points) : points_(points), d_(static_cast<int>(points.cols())) {}

  Clustering Run(RowMatrixXf centers, int max_iterations) {
    std::vector<int> assignment = Nearest(centers);
    for (int iteration = 0; iteration < max_iterations; ++iteration) {
      Update(assignment, centers);
      std::vector<int> next = Nearest(centers);
      const bool changed = next != assignment;
      assignment = std::move(next);
      if (!changed) break;
    }
    Clustering result;
    DropEmpty(assignment, centers);
    result.centers = centers;
    result.assignment = assignment;
    return result;
  }

  int reseeds() const { return reseeds_; }

 private:
  std::vector<int> Nearest(const RowMatrixXf& centers) const {
    std::vector<int> assignment(points_.rows());
    for (int i = 0; i < points_.rows(); ++i) {
      int best = 0;
      for (int c = 1; c < centers.rows(); ++c) {
        if (SquaredDistance(points_, i, centers, c) < SquaredDistance(points_, i, centers, best)) best = c;
      }
      assignment[i] = best;
    }
    return assignment;
  }

  void Update(const std::vector<int>& assignment, RowMatrixXf& centers) {
    const int k = static_cast<int>(centers.rows());
    std::vector<std::vector<double>> sum(k, std::vector<double>(d_, 0.0));
    std::vector<int> count(k, 0);
    std::vector<std::pair<double, int>> far;  // (-distance, index): farthest first, lowest index on ties
    for (int i = 0; i < points_.rows(); ++i) {
      const int c = assignment[i];
      for (int j = 0; j < d_; ++j) sum[c][j] += points_(i, j);
      ++count[c];
      far.emplace_back(-SquaredDistance(points_, i, centers, c), i);
    }
    std::sort(far.begin(), far.end());
    std::vector<int> chosen;
    size_t next_far = 0;
    for (int c = 0; c < k; ++c) {
      if (count[c] > 0) {
        for (int j = 0; j < d_; ++j) centers(c, j) = static_cast<float>(sum[c][j] / count[c]);
        continue;
      }
      for (; next_far < far.size() && far[next_far].first < 0; ++next_far) {
        const int i = far[next_far].second;
        const bool copy =
            std::any_of(chosen.begin(), chosen.end(), [&](int p) { return points_.row(p) == points_.row(i); });
        if (copy) continue;
        chosen.push_back(i);
        centers.row(c) = points_.row(i);
        ++reseeds_;
        ++next_far;
        break;
      }
    }
  }

  static void DropEmpty(std::vector<int>& assignment, RowMatrixXf& centers) {
    std::vector<int> count(centers.rows(), 0);
    for (int c : assignment) ++count[c];
    std::vector<int> renumber(centers.rows(), -1);
    int kept = 0;
    for (int c = 0; c < centers.rows(); ++c) {
      if (count[c] == 0) continue;
      centers.row(kept) = centers.row(c);
      renumber[c] = kept++;
    }
    centers.conservativeResize(kept, Eigen::NoChange);
    for (int& c : assignment) c = renumber[c];
  }

  const RowMatrixXf& points_;
  const int d_;
  int reseeds_ = 0;
};

// The seeds come from the engine itself (max_iterations = 0); from them, the
// accelerated, chunked Lloyd must take exactly the plain one's steps.
void ExpectSameAsReferenceLloyd(const RowMatrixXf& points, int k, uint64_t seed, int threads) {
  AdaptiveKMeansParams params;
  params.initial_k = k;
  params.max_error = kNoBound;
  params.seed = seed;
  params.threads = threads;
  params.max_iterations = 0;
  const Clustering seeds = AdaptiveKMeans(points, params);
  ASSERT_EQ(seeds.centers.rows(), k);
  ReferenceLloyd reference(points);
  for (int iterations : {0, 1, 2, 5, 1000}) {
    SCOPED_TRACE(iterations);
    params.max_iterations = iterations;
    const Clustering result = AdaptiveKMeans(points, params);
    const Clustering expected = reference.Run(seeds.centers, iterations);
    ASSERT_EQ(result.centers.rows(), expected.centers.rows());
    EXPECT_TRUE(result.centers == expected.centers);
    EXPECT_EQ(result.assignment, expected.assignment);
  }
}

// From chosen centers, Lloyd must take exactly the plain one's steps, for
// every iteration count.
void ExpectLloydFromMatchesReference(const RowMatrixXf& points, const RowMatrixXf& start, int threads,
                                     ReferenceLloyd& reference) {
  AdaptiveKMeansParams params;
  params.threads = threads;
  for (int iterations : {0, 1, 2, 3, 1000}) {
    SCOPED_TRACE(iterations);
    params.max_iterations = iterations;
    const Clustering result = kmeans_internal::LloydFrom(points, start, params);
    ExpectValid(points, result);
    const Clustering expected = reference.Run(start, iterations);
    EXPECT_EQ(result.steps, 1);
    ASSERT_EQ(result.centers.rows(), expected.centers.rows());
    EXPECT_TRUE(result.centers == expected.centers);
    EXPECT_EQ(result.assignment, expected.assignment);
  }
}

// Copies of a center and a center far from every point start empty, so they
// are re-seeded at the farthest points.
TEST(AdaptiveKMeansTest, ReseedsEmptyClustersLikePlainLloyd) {
  const RowMatrixXf points = UniformPoints(1500, 3, 41);
  RowMatrixXf start(40, 3);
  for (int c = 0; c < 36; ++c) start.row(c) = points.row(c * 37);
  start.row(36) = start.row(5);
  start.row(37) = start.row(20);
  start.row(38) = start.row(5);
  start.row(39) << 1000, 1000, 1000;
  for (int threads : {1, 3}) {
    SCOPED_TRACE(threads);
    ReferenceLloyd reference(points);
    ExpectLloydFromMatchesReference(points, start, threads, reference);
    EXPECT_GE(reference.reseeds(), 4);
  }
}

// More centers than distinct points: the ones that cannot be re-seeded (no
// point is away from its center) are dropped.
TEST(AdaptiveKMeansTest, DropsClustersThatCannotBeReseeded) {
  RowMatrixXf points(9, 2);
  points << 0, 0, 0, 0, 5, 5, 5, 5, 5, 5, 9, 0, 9, 0, 9, 0, 9, 0;
  RowMatrixXf start(5, 2);
  start << 0, 0, 5, 5, 9, 0, 5, 5, 100, 100;
  const Clustering result = kmeans_internal::LloydFrom(points, start, AdaptiveKMeansParams());
  ExpectValid(points, result);
  ASSERT_EQ(result.centers.rows(), 3);
  EXPECT_TRUE(result.centers == start.topRows(3));
  EXPECT_EQ(result.assignment, (std::vector<int>{0, 0, 1, 1, 1, 2, 2, 2, 2}));
  EXPECT_EQ(result.max_error, 0);
}

// Exact ties (integer grid, centers on grid points, no iterations, so every
// distance is exact): a point goes to the lowest-index center among the nearest.
TEST(AdaptiveKMeansTest, TiesGoToTheLowestIndex) {
  RowMatrixXf points(25, 2);
  for (int i = 0; i < 25; ++i) points.row(i) << static_cast<float>(i % 5), static_cast<float>(i / 5);
  RowMatrixXf start(5, 2);
  start << 4, 4, 0, 0, 4, 0, 0, 4, 2, 2;
  AdaptiveKMeansParams params;
  params.max_iterations = 0;
  const Clustering result = kmeans_internal::LloydFrom(points, start, params);
  for (int i = 0; i < 25; ++i) {
    int expected = 0;
    for (int c = 1; c < 5; ++c) {
      if (SquaredDistance(points, i, start, c) < SquaredDistance(points, i, start, expected)) expected = c;
    }
    EXPECT_EQ(result.assignment[i], expected) << "point " << points.row(i);
  }
  EXPECT_EQ(result.assignment[1 * 5 + 1], 1);  // (1, 1): (0, 0) and (2, 2) tie
  EXPECT_EQ(result.assignment[3 * 5 + 3], 0);  // (3, 3): (4, 4) and (2, 2) tie
  EXPECT_EQ(result.assignment[2 * 5 + 3], 4);  // (3, 2): (2, 2) alone is nearest
}

TEST(AdaptiveKMeansTest, LloydFromBlobsMatchesPlainLloyd) {
  const RowMatrixXf points = GaussianBlobs(25, 80, 16, 8, 1.0, 42);
  RowMatrixXf start(70, 16);  // more centers than one group holds
  for (int c = 0; c < 70; ++c) start.row(c) = points.row(c * 28);
  ReferenceLloyd reference(points);
  ExpectLloydFromMatchesReference(points, start, 2, reference);
}

// The centers after one growth step, by the rule, written independently:
// the clusters over the bound, worst first, take turns giving their farthest
// member not yet given (lowest index on ties, never a point at its center or
// a copy of one given).
RowMatrixXf GrownCenters(const RowMatrixXf& points, const Clustering& before, double max_error, int wanted) {
  const std::vector<double> errors = RecomputeErrors(points, before);
  std::vector<int> bad;
  for (int c = 0; c < static_cast<int>(errors.size()); ++c) {
    if (errors[c] > max_error) bad.push_back(c);
  }
  std::stable_sort(bad.begin(), bad.end(), [&](int a, int b) { return errors[a] > errors[b]; });
  std::vector<std::vector<int>> farthest(bad.size());
  for (size_t b = 0; b < bad.size(); ++b) {
    std::vector<std::pair<double, int>> members;  // (-distance, index)
    for (int i = 0; i < points.rows(); ++i) {
      const double sq = SquaredDistance(points, i, before.centers, bad[b]);
      if (before.assignment[i] == bad[b] && sq > 0) members.emplace_back(-sq, i);
    }
    std::sort(members.begin(), members.end());
    for (const auto& [negative_sq, i] : members) {
      const bool copy = std::any_of(farthest[b].begin(), farthest[b].end(),
                                    [&](int p) { return points.row(p) == points.row(i); });
      if (!copy) farthest[b].push_back(i);
    }
  }
  std::vector<int> picks;
  for (size_t round = 0; picks.size() < static_cast<size_t>(wanted); ++round) {
    const size_t picked = picks.size();
    for (size_t b = 0; b < bad.size() && picks.size() < static_cast<size_t>(wanted); ++b) {
      if (round < farthest[b].size()) picks.push_back(farthest[b][round]);
    }
    if (picks.size() == picked) break;
  }
  RowMatrixXf grown(before.centers.rows() + picks.size(), points.cols());
  grown.topRows(before.centers.rows()) = before.centers;
  for (size_t p = 0; p < picks.size(); ++p) grown.row(before.centers.rows() + p) = points.row(picks[p]);
  return grown;
}

// One growth step (60 -> 75 centers) followed by Lloyd must be the plain
// Lloyd from the grown centers; with every cluster over the bound (the worst
// 15 get a center each), and with only three (several rounds each).
TEST(AdaptiveKMeansTest, GrowthStepMatchesPlainLloyd) {
  const RowMatrixXf points = GaussianBlobs(30, 100, 6, 10, 1.0, 43);
  AdaptiveKMeansParams params;
  params.initial_k = 60;
  params.max_k = 60;
  params.threads = 2;
  const Clustering before = AdaptiveKMeans(points, params);
  ASSERT_EQ(before.centers.rows(), 60);
  std::vector<double> errors = RecomputeErrors(points, before);
  std::sort(errors.begin(), errors.end(), std::greater<>());
  ReferenceLloyd reference(points);
  for (double max_error : {0.0, errors[3]}) {
    SCOPED_TRACE(max_error);
    params.max_error = max_error;
    params.max_k = 75;
    const Clustering result = AdaptiveKMeans(points, params);
    EXPECT_EQ(result.steps, 2);
    const Clustering expected = reference.Run(GrownCenters(points, before, max_error, 15), params.max_iterations);
    ASSERT_EQ(result.centers.rows(), expected.centers.rows());
    EXPECT_TRUE(result.centers == expected.centers);
    EXPECT_EQ(result.assignment, expected.assignment);
  }
}

TEST(AdaptiveKMeansTest, MatchesPlainLloydOnUniformData) {
  ExpectSameAsReferenceLloyd(UniformPoints(3000, 5, 31), 30, 1, 1);
  ExpectSameAsReferenceLloyd(UniformPoints(2500, 2, 32), 60, 2, 2);
}

TEST(AdaptiveKMeansTest, MatchesPlainLloydOnBlobs) {
  ExpectSameAsReferenceLloyd(GaussianBlobs(20, 100, 32, 10, 1.0, 33), 25, 3, 3);
  ExpectSameAsReferenceLloyd(GaussianBlobs(30, 50, 11, 10, 1.0, 34), 40, 4, 1);
}

TEST(AdaptiveKMeansTest, MatchesPlainLloydInOneDimension) {
  ExpectSameAsReferenceLloyd(UniformPoints(2000, 1, 35), 20, 5, 2);
}

}  // namespace
}  // namespace motionsearch
