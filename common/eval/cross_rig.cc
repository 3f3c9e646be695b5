#include "common/eval/cross_rig.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "absl/strings/match.h"
#include "common/eval/experiment.h"
#include "common/eval/metrics.h"
#include "common/util/parallel.h"

namespace motionsearch {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int FindTake(const EvalSet& set, bool (*match)(const EvalTake&)) {
  for (size_t t = 0; t < set.takes.size(); ++t) {
    if (match(set.takes[t])) return static_cast<int>(t);
  }
  return -1;
}

using PerCategory = std::map<std::string, std::vector<double>>;

PerCategory ByCategory(const EvalSet& set, const std::vector<CategoryOutcome>& outcomes) {
  PerCategory per;
  for (const CategoryOutcome& o : outcomes) per[set.takes[o.take].category].push_back(o.tp);
  return per;
}

// Mean over the categories of `per` that `other` has too, of their mean TP@N.
double MeanOfCategories(const PerCategory& per, const PerCategory& other) {
  std::vector<double> means;
  for (const auto& [category, tps] : per) {
    if (other.count(category)) means.push_back(Mean(tps));
  }
  return means.empty() ? kNaN : Mean(means);
}

}  // namespace

absl::StatusOr<CrossRigReport> RunCrossRig(const EvalMethod& method, const EvalSet& set, int top, int threads) {
  CrossRigReport r;
  const int iclone_walk = FindTake(set, [](const EvalTake& t) { return absl::EndsWith(t.path, kCrossRigWalk); });
  const int cmu_walk = FindTake(set, [](const EvalTake& t) { return t.cmu31 && t.id == kCmuWalk; });

  // Queries: the category queries, and every other-rig take of their categories.
  std::set<std::string> categories;
  for (int q : set.queries) categories.insert(set.takes[q].category);
  std::vector<int> queries = set.queries;
  for (size_t t = 0; t < set.takes.size(); ++t) {
    const EvalTake& take = set.takes[t];
    if (!take.cmu31 && categories.count(take.category) && set.category_size.at(take.category) > 1) {
      queries.push_back(static_cast<int>(t));
      ++r.other_rig_queries;
    }
  }
  for (int extra : {iclone_walk, cmu_walk}) {
    if (extra >= 0 && std::find(queries.begin(), queries.end(), extra) == queries.end()) queries.push_back(extra);
  }
  std::vector<absl::StatusOr<Ranking>> rankings(queries.size(), Ranking{});
  ParallelFor(static_cast<int64_t>(queries.size()), threads, [&](int64_t i) { rankings[i] = method.RankTake(queries[i]); });
  std::map<int, std::vector<int>> order_of;
  for (size_t i = 0; i < queries.size(); ++i) {
    if (!rankings[i].ok()) return rankings[i].status();
    std::vector<int>& order = order_of[queries[i]];
    for (const RankedTake& h : rankings[i]->hits) order.push_back(h.take);
  }

  // (a) The two walks.
  r.walk_top10_cmu_walks = kNaN;
  if (iclone_walk >= 0) {
    const std::vector<int>& order = order_of[iclone_walk];
    int walks = 0;
    for (size_t k = 0; k < std::min<size_t>(10, order.size()); ++k) {
      const EvalTake& hit = set.takes[order[k]];
      walks += hit.cmu31 && hit.category == "walk";
    }
    r.walk_top10_cmu_walks = walks / 10.0;
  }
  if (iclone_walk >= 0 && cmu_walk >= 0) {
    const std::vector<int>& order = order_of[cmu_walk];
    r.ranked = static_cast<int>(order.size());
    const auto at = std::find(order.begin(), order.end(), iclone_walk);
    r.cmu_walk_ranks_iclone_walk = at == order.end() ? 0 : static_cast<int>(at - order.begin()) + 1;
  }

  // (b) Mixed, and CMU31 alone.
  std::vector<CategoryOutcome> mixed, alone;
  EvalSet cmu31 = set;
  cmu31.category_size.clear();
  for (const EvalTake& t : set.takes) {
    if (t.cmu31) ++cmu31.category_size[t.category];
  }
  for (int q : queries) {
    const EvalTake& take = set.takes[q];
    if (!categories.count(take.category)) continue;
    const bool category_query = std::find(set.queries.begin(), set.queries.end(), q) != set.queries.end();
    if (!category_query && take.cmu31) continue;  // the extra CMU walk is no category query
    mixed.push_back(ScoreCategoryQuery(set, q, order_of[q], top));
    if (!take.cmu31 || cmu31.category_size[take.category] < 2) continue;
    std::vector<int> order;
    for (int t : order_of[q]) {
      if (set.takes[t].cmu31) order.push_back(t);
    }
    alone.push_back(ScoreCategoryQuery(cmu31, q, order, top));
  }
  r.mixed_queries = static_cast<int>(mixed.size());
  r.cmu31_queries = static_cast<int>(alone.size());
  // Over the categories both can score (a category of one CMU31 take has no CMU31-alone query).
  const PerCategory mixed_per = ByCategory(set, mixed), alone_per = ByCategory(set, alone);
  r.mixed_tp = MeanOfCategories(mixed_per, alone_per);
  r.cmu31_tp = MeanOfCategories(alone_per, mixed_per);
  for (const auto& [category, tps] : mixed_per) r.categories += alone_per.count(category) > 0;
  return r;
}

}  // namespace motionsearch
