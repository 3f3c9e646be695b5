#include "common/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace motionsearch {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

double TruePositiveRatio(const std::vector<bool>& relevance, int n) {
  if (n < 1) return kNaN;
  const size_t first = std::min(relevance.size(), static_cast<size_t>(n));
  return static_cast<double>(std::count(relevance.begin(), relevance.begin() + first, true)) / n;
}

double AveragePrecision(const std::vector<bool>& relevance, int total_relevant) {
  if (total_relevant < 1) return kNaN;
  double sum = 0;
  int hits = 0;
  for (size_t k = 0; k < relevance.size(); ++k) {
    if (!relevance[k]) continue;
    ++hits;
    sum += static_cast<double>(hits) / (k + 1);
  }
  return sum / total_relevant;
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return kNaN;
  std::sort(values.begin(), values.end());
  const double rank = std::clamp(p, 0.0, 100.0) / 100.0 * (values.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(rank));
  const size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (rank - lo) * (values[hi] - values[lo]);
}

double Mean(const std::vector<double>& values) {
  if (values.empty()) return kNaN;
  return std::accumulate(values.begin(), values.end(), 0.0) / values.size();
}

std::vector<int> RankByDistance(const std::vector<double>& distances, int exclude) {
  std::vector<int> order;
  order.reserve(distances.size());
  for (int i = 0; i < static_cast<int>(distances.size()); ++i) {
    if (i != exclude) order.push_back(i);
  }
  // Stable on index order, so equal distances rank the lower index first.
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return distances[a] < distances[b]; });
  return order;
}

}  // namespace motionsearch
