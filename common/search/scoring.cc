#include "common/search/scoring.h"

#include <algorithm>
#include <array>
#include <limits>

#include "common/util/check.h"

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

// kSubsequence's maximum-subarray scan over the motion entries' gains,
// fed one entry at a time as Algorithm 2's loop finishes it. A stretch whose
// sum falls below 0 can only lower any region that keeps it, so the next
// entry starts a new one (Kadane). A sum of exactly 0 keeps the stretch: a
// run's first MinConNum - 1 matches gain 0 and belong to its region.
class BestRegion {
 public:
  // Entry `i` gained `gain`; `matched_at` is the query position its
  // quasi-match met, or -1.
  void Add(int i, double gain, int matched_at) {
    if (!open_ || sum_ < 0) {
      open_ = true;
      sum_ = 0;
      begin_ = i;
      query_begin_ = std::numeric_limits<int>::max();
      query_end_ = 0;
    }
    sum_ += gain;
    if (matched_at >= 0) {
      query_begin_ = std::min(query_begin_, matched_at);
      query_end_ = std::max(query_end_, matched_at + 1);
    }
    if (sum_ > best_) {
      best_ = sum_;
      best_region_ = {begin_, i + 1, query_begin_, query_end_};
    }
  }
  // A stretch of entries that each lost, with no match: only lowers the sum.
  void Lose(double loss) { sum_ -= loss; }
  double best() const { return best_; }
  void Fill(ListScore* out) const {
    out->region_begin = best_region_[0];
    out->region_end = best_region_[1];
    out->query_begin = best_region_[2];
    out->query_end = best_region_[3];
  }

 private:
  bool open_ = false;
  double sum_ = 0;
  int begin_ = 0, query_begin_ = 0, query_end_ = 0;
  double best_ = 0;
  std::array<int, 4> best_region_{};  // motion [begin, end), query [begin, end)
};

// Algorithm 2's loop over any lookup d(motion pattern, query position), so
// that the plain and the table-driven entry points cannot drift apart.
// `score` sums the steps as printed (kWhole); beside it, each motion entry's
// gain goes to the best-region scan (kSubsequence), in the same steps.
// `rewards` (kSubsequence only) is the gain of a rewarded match at each
// query position.
template <typename Dissimilarity>
ListScore ScoreLoop(absl::Span<const int32_t> motion, int m, absl::Span<const double> rewards,
                    absl::Span<const int> fail, const Dissimilarity& dis, float weight, const MatchParams& params) {
  ListScore out;
  if (motion.empty() || m == 0) return out;
  const int n = static_cast<int>(motion.size());
  const int needed = std::min(params.min_con_num, m);
  const bool whole = params.mode == MatchMode::kWhole;
  MS_CHECK(whole || static_cast<int>(rewards.size()) == m) << "expected one reward per query position";
  double score = 0;
  BestRegion region;
  double entry_gain = 0;  // of motion entry i, so far
  int run = 0, i = 0, j = 0;
  while (i < n) {
    if (j == 0 && needed > 0) {
      // The common case in a tight loop: at query position 0 a mismatch
      // costs its dissimilarity and moves on to the next entry, nothing else
      // (the run is broken and stays short of `needed`). Same steps, same order.
      const int start = i;
      double lost = 0;
      for (float d0; i < n && (d0 = dis(motion[i], 0)) > params.max_tolerance; ++i) {
        score -= d0;
        lost += d0;
      }
      if (i > start) {
        run = 0;
        // The entry before the stretch may have had failed steps already
        // (entry_gain), the stretch's entries none.
        region.Add(start, entry_gain - dis(motion[start], 0), -1);
        region.Lose(lost - dis(motion[start], 0));
        entry_gain = 0;
      }
      if (i == n) break;
    }
    const float d = dis(motion[i], j);
    if (d <= params.max_tolerance) {
      ++run;
      const int matched_at = j;
      ++i;
      ++j;
      if (run > out.run_end - out.run_begin) {
        out.run_begin = i - run;
        out.run_end = i;
      }
      if (j == m) j = fail[m];  // whole query matched: continue from its border
      if (run >= needed) {
        const double reward = whole ? weight : rewards[matched_at];
        score += reward;
        entry_gain += reward;
      }
      region.Add(i - 1, entry_gain, matched_at);
      entry_gain = 0;
    } else {
      run = 0;
      score -= d;
      entry_gain -= d;
      if (fail[j] < 0) {
        region.Add(i, entry_gain, -1);
        entry_gain = 0;
        ++i;
        j = 0;
      } else {
        j = fail[j];
      }
    }
  }
  if (whole) {
    out.score = static_cast<float>(score / n);
  } else {
    region.Fill(&out);
    out.score = static_cast<float>(std::min(1.0, region.best() / SelfGain(rewards, params)));
  }
  return out;
}

}  // namespace

std::vector<double> QueryRewards(absl::Span<const int32_t> query, absl::Span<const double> salience,
                                 const MatchParams& params) {
  std::vector<double> rewards(query.size(), 1.0);
  if (!params.salience) return rewards;
  for (size_t j = 0; j < query.size(); ++j) {
    MS_CHECK(query[j] >= 0 && static_cast<size_t>(query[j]) < salience.size()) << "pattern " << query[j] << " has no salience";
    rewards[j] = salience[query[j]];
  }
  return rewards;
}

ListScore ScoreList(absl::Span<const int32_t> motion, absl::Span<const int32_t> query, absl::Span<const int> fail,
                    const DissimilarityMap& map, float weight, const MatchParams& params,
                    absl::Span<const double> salience) {
  const std::vector<double> rewards = QueryRewards(query, salience, params);
  return ScoreLoop(
      motion, static_cast<int>(query.size()), rewards, fail, [&](int32_t p, int j) { return map.at(p, query[j]); },
      weight, params);
}

QueryTable MakeQueryTable(absl::Span<const int32_t> query, const DissimilarityMap& map) {
  QueryTable t;
  t.query_length = static_cast<int>(query.size());
  t.num_patterns = map.size;
  t.rows.reserve(query.size());
  for (int j = 0; j < t.query_length; ++j) t.rows.push_back(map.values + static_cast<size_t>(query[j]) * map.size);
  return t;
}

ListScore ScoreListWithTable(absl::Span<const int32_t> motion, const QueryTable& table,
                             absl::Span<const double> rewards, absl::Span<const int> fail, float weight,
                             const MatchParams& params) {
  return ScoreLoop(
      motion, table.query_length, rewards, fail, [&](int32_t p, int j) { return table.at(p, j); }, weight, params);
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

std::array<float, kNumBodyNodes> PropagateSimilarity(const std::array<float, kNumBodyNodes>& similarity,
                                                     const std::array<float, kNumBodyNodes>& weights, float alpha) {
  std::array<float, kNumBodyNodes> weighted;
  for (int n = 0; n < kNumBodyNodes; ++n) weighted[n] = weights[n] * similarity[n];
  const std::array<float, kNumBodyNodes> reached = Propagate(weighted, alpha);
  const std::array<float, kNumBodyNodes> perfect = Propagate(weights, alpha);
  std::array<float, kNumBodyNodes> out{};
  for (int n = 0; n < kNumBodyNodes; ++n) {
    if (perfect[n] > 0) out[n] = std::min(1.0f, reached[n] / perfect[n]);
  }
  return out;
}

double SelfGain(absl::Span<const double> rewards, const MatchParams& params) {
  const int m = static_cast<int>(rewards.size());
  if (m == 0) return 1;
  // From 0, in position order: the same additions as the best-region scan
  // makes over a self-match (its first needed - 1 entries gain exactly 0).
  double sum = 0;
  for (int j = std::min(params.min_con_num, m) - 1; j < m; ++j) sum += rewards[j];
  return sum;
}

}  // namespace motionsearch
