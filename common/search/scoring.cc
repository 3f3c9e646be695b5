#include "common/search/scoring.h"

#include <algorithm>

namespace motionsearch {

std::vector<int> QuasiFailure(absl::Span<const int32_t> query, const DissimilarityMap& map, float max_tolerance) {
  // Not KMP's incremental construction: it extends borders of borders, which
  // are borders only if equality is transitive, and quasi-equality is not
  // (a~b, b~c, a!~c); it would link to prefixes that are no border at all.
  // Instead: for every shift s, follow how far the query quasi-matches itself
  // shifted by s; each matched length k gives the border q[0, k) of
  // q[0, s + k); a prefix keeps the longest it gets. O(|q| + sum of the
  // self-match lengths): near linear for most queries, quadratic at worst (a
  // query that repeats one short cycle). Once per query and node.
  const int n = static_cast<int>(query.size());
  std::vector<int> fail(n + 1, 0);
  fail[0] = -1;
  for (int s = 1; s < n; ++s) {
    for (int k = 0; s + k < n && map.at(query[k], query[s + k]) <= max_tolerance; ++k) {
      fail[s + k + 1] = std::max(fail[s + k + 1], k + 1);
    }
  }
  return fail;
}

namespace {

// Algorithm 2's loop over any lookup d(motion pattern, query position), so
// that the plain and the table-driven entry points cannot drift apart.
template <typename Dissimilarity>
ListScore ScoreLoop(absl::Span<const int32_t> motion, int m, absl::Span<const int> fail, const Dissimilarity& dis,
                    float weight, const MatchParams& params) {
  ListScore out;
  if (motion.empty() || m == 0) return out;
  const int n = static_cast<int>(motion.size());
  const int needed = std::min(params.min_con_num, m);
  double score = 0;
  int run = 0, i = 0, j = 0;
  while (i < n) {
    if (j == 0 && needed > 0) {
      // The common case in a tight loop: at query position 0 a mismatch
      // costs its dissimilarity and moves on to the next entry, nothing else
      // (the run is broken and stays short of `needed`). Same steps, same order.
      const int start = i;
      for (float d0; i < n && (d0 = dis(motion[i], 0)) > params.max_tolerance; ++i) score -= d0;
      if (i > start) run = 0;
      if (i == n) break;
    }
    const float d = dis(motion[i], j);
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

}  // namespace

ListScore ScoreList(absl::Span<const int32_t> motion, absl::Span<const int32_t> query, absl::Span<const int> fail,
                    const DissimilarityMap& map, float weight, const MatchParams& params) {
  return ScoreLoop(
      motion, static_cast<int>(query.size()), fail, [&](int32_t p, int j) { return map.at(p, query[j]); }, weight,
      params);
}

QueryTable MakeQueryTable(absl::Span<const int32_t> query, const DissimilarityMap& map) {
  QueryTable t;
  t.query_length = static_cast<int>(query.size());
  t.num_patterns = map.size;
  t.values.reserve(static_cast<size_t>(map.size) * query.size());
  for (int j = 0; j < t.query_length; ++j) {
    const float* row = map.values + static_cast<size_t>(query[j]) * map.size;
    t.values.insert(t.values.end(), row, row + map.size);
  }
  return t;
}

ListScore ScoreListWithTable(absl::Span<const int32_t> motion, const QueryTable& table, absl::Span<const int> fail,
                             float weight, const MatchParams& params) {
  return ScoreLoop(
      motion, table.query_length, fail, [&](int32_t p, int j) { return table.at(p, j); }, weight, params);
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
