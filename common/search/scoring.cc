#include "common/search/scoring.h"

#include <algorithm>

namespace motionsearch {

std::vector<int> QuasiFailure(absl::Span<const int32_t> query, const DissimilarityMap& map, float max_tolerance) {
  const int n = static_cast<int>(query.size());
  std::vector<int> fail(n + 1, -1);
  int k = -1;
  for (int j = 0; j < n; ++j) {
    while (k >= 0 && map.at(query[k], query[j]) > max_tolerance) k = fail[k];
    fail[j + 1] = ++k;
  }
  return fail;
}

ListScore ScoreList(absl::Span<const int32_t> motion, absl::Span<const int32_t> query, absl::Span<const int> fail,
                    const DissimilarityMap& map, float weight, const MatchParams& params) {
  ListScore out;
  if (motion.empty() || query.empty()) return out;
  const int n = static_cast<int>(motion.size()), m = static_cast<int>(query.size());
  const int needed = std::min(params.min_con_num, m);
  double score = 0;
  int run = 0, i = 0, j = 0;
  while (i < n) {
    const float d = map.at(motion[i], query[j]);
    if (d <= params.max_tolerance) {
      ++run;
      ++i;
      ++j;
      if (run > out.run_end - out.run_begin) {
        out.run_begin = i - run;
        out.run_end = i;
      }
      if (j == m) j = fail[m];  // whole query matched: continue from its border
    } else {
      run = 0;
      score -= d;
      if (fail[j] < 0) {
        ++i;
        j = 0;
      } else {
        j = fail[j];
      }
    }
    if (run >= needed) score += weight;
  }
  out.score = static_cast<float>(score / n);
  return out;
}

std::array<float, kNumBodyNodes> Propagate(const std::array<float, kNumBodyNodes>& own, float alpha) {
  std::array<float, kNumBodyNodes> out = own;
  std::array<float, kNumBodyNodes> child_sum{};
  std::array<int, kNumBodyNodes> child_count{};
  for (BodyNode n : NodesBottomUp()) {
    const int i = NodeIndex(n);
    if (child_count[i] > 0) out[i] = alpha * own[i] + (1 - alpha) * child_sum[i] / child_count[i];
    if (std::optional<BodyNode> p = NodeParent(n)) {
      child_sum[NodeIndex(*p)] += out[i];
      ++child_count[NodeIndex(*p)];
    }
  }
  return out;
}

}  // namespace motionsearch
