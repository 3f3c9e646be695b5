#include "common/library/salience.h"

#include <cmath>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace motionsearch {
namespace {

double SegmentMean(const std::vector<uint32_t>& counts, const std::vector<double>& salience) {
  double total = 0, sum = 0;
  for (size_t p = 0; p < counts.size(); ++p) {
    total += counts[p];
    sum += counts[p] * salience[p];
  }
  return sum / total;
}

TEST(PatternSalienceTest, RarerPatternsWeighMoreAndTheSegmentMeanIsOne) {
  const std::vector<uint32_t> counts = {900, 90, 9, 1};
  const std::vector<double> s = PatternSalience(counts);
  ASSERT_EQ(s.size(), counts.size());
  for (size_t p = 1; p < s.size(); ++p) EXPECT_GT(s[p], s[p - 1]) << p;
  EXPECT_LT(s[0], 1.0);  // the common pattern counts for less than an average segment
  EXPECT_NEAR(SegmentMean(counts, s), 1.0, 1e-12);
  // The formula itself, before scaling: log(1 + total / count).
  EXPECT_NEAR(s[3] / s[0], std::log1p(1000.0 / 1) / std::log1p(1000.0 / 900), 1e-12);
}

TEST(PatternSalienceTest, EqualCountsGiveWeightOne) {
  for (const std::vector<uint32_t>& counts : {std::vector<uint32_t>{7}, std::vector<uint32_t>{3, 3, 3}}) {
    for (double s : PatternSalience(counts)) EXPECT_DOUBLE_EQ(s, 1.0);
  }
}

TEST(PatternSalienceTest, DependsOnlyOnTheCountsProportions) {
  // Twice the repository with the same mix: the same weights (up to rounding).
  const std::vector<double> a = PatternSalience(std::vector<uint32_t>{5, 20, 75});
  const std::vector<double> b = PatternSalience(std::vector<uint32_t>{10, 40, 150});
  for (size_t p = 0; p < a.size(); ++p) EXPECT_NEAR(a[p], b[p], 1e-12);
}

}  // namespace
}  // namespace motionsearch
