#include "common/eval/mirror_eval.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "common/body/mirror.h"
#include "common/eval/metrics.h"
#include "common/import/import.h"
#include "common/search/query.h"
#include "common/util/parallel.h"

namespace motionsearch {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The take as recorded and mirrored, each with its mirror image for mirror
// search: a mirrored query's own mirror is the recorded take again, encoded
// from the mirrored motion's features mirrored back.
struct TakeQueries {
  EncodedQuery plain, plain_mirror, mirrored, mirrored_mirror;
};

absl::StatusOr<TakeQueries> MakeTakeQueries(const EvalTake& take, const PatternLibrary& library,
                                            const std::vector<RigMap>& rig_maps) {
  absl::StatusOr<Motion> motion = LoadMotion(take.path);
  if (!motion.ok()) return motion.status();
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, rig_maps);
  if (!rig.ok()) return absl::InvalidArgumentError(absl::StrCat(take.path, ": ", rig.status().message()));
  absl::StatusOr<Motion> mirrored = MirrorMotion(*motion, *rig);
  if (!mirrored.ok()) return mirrored.status();
  TakeQueries out;
  for (auto [m, plain, mirror] : {std::tuple{&*motion, &out.plain, &out.plain_mirror},
                                  std::tuple{&*mirrored, &out.mirrored, &out.mirrored_mirror}}) {
    absl::StatusOr<EncodedQuery> q = QueryFromMotion(*m, *rig, library, std::nullopt);
    if (!q.ok()) return q.status();
    *plain = *std::move(q);
    absl::StatusOr<EncodedQuery> mq = MirroredQueryFromMotion(*m, *rig, library, std::nullopt);
    if (!mq.ok()) return mq.status();
    *mirror = *std::move(mq);
  }
  return out;
}

std::vector<SearchHit> SearchWay(const EmbeddedIndex& index, const EncodedQuery& query, const EncodedQuery& mirror,
                                 bool mirror_on, const MatchParams& match, const std::string& own, int top) {
  SearchOptions options;
  options.top_n = top;
  options.match = match;
  options.match.mirror = mirror_on;
  options.exclude_ids = {own};
  if (mirror_on) options.mirrored_query = std::make_shared<const EncodedQuery>(mirror);
  return index.Search(query, options);
}

double ShareOf(const std::vector<SearchHit>& hits, const EvalSet& set,
               const std::map<std::string, int>& take_of, const std::string& category, int n) {
  std::vector<bool> relevance;
  for (const SearchHit& h : hits) relevance.push_back(set.takes[take_of.at(h.motion_id)].category == category);
  return TruePositiveRatio(relevance, n);
}

}  // namespace

absl::StatusOr<MirrorEvalResult> RunMirrorEval(const EmbeddedIndex& index, const EvalSet& set,
                                               const std::vector<int>& queries, const std::vector<RigMap>& rig_maps,
                                               const MatchParams& match, int top, int threads,
                                               const std::string& probe) {
  const auto start = std::chrono::steady_clock::now();
  std::map<std::string, int> take_of;
  for (size_t t = 0; t < set.takes.size(); ++t) take_of[set.takes[t].id] = static_cast<int>(t);
  std::vector<MirrorFigures> figures(queries.size());
  std::vector<double> ms_off(queries.size()), ms_on(queries.size());
  absl::Status st = ParallelForStatus(static_cast<int64_t>(queries.size()), threads, [&](int64_t i) -> absl::Status {
    const EvalTake& take = set.takes[queries[i]];
    absl::StatusOr<TakeQueries> q = MakeTakeQueries(take, index.library(), rig_maps);
    if (!q.ok()) return q.status();
    const int n = std::min(top, set.category_size.at(take.category) - 1);
    // The whole ranking, as the category queries of the experiment ask
    // (RankTake), so that "plain, off" is their TP@N.
    const int whole = static_cast<int>(set.takes.size());
    auto tp = [&](const EncodedQuery& query, const EncodedQuery& mirror, bool on) {
      return ShareOf(SearchWay(index, query, mirror, on, match, take.id, whole), set, take_of, take.category, n);
    };
    auto timed = [&](bool on, double* ms) {
      const auto begin = std::chrono::steady_clock::now();
      const double v = tp(q->plain, q->plain_mirror, on);
      *ms = 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
      return v;
    };
    const double plain_off = timed(false, &ms_off[i]);
    const double plain_on = timed(true, &ms_on[i]);
    figures[i] = {plain_off, plain_on, tp(q->mirrored, q->mirrored_mirror, false),
                  tp(q->mirrored, q->mirrored_mirror, true)};
    return absl::OkStatus();
  });
  if (!st.ok()) return st;

  MirrorEvalResult out;
  out.queries = static_cast<int>(queries.size());
  out.median_ms_off = Percentile(ms_off, 50);
  out.median_ms_on = Percentile(ms_on, 50);
  std::map<std::string, std::vector<MirrorFigures>> by_category;
  for (size_t i = 0; i < queries.size(); ++i) by_category[set.takes[queries[i]].category].push_back(figures[i]);
  auto mean_of = [](const std::vector<MirrorFigures>& v) {
    MirrorFigures m;
    for (const MirrorFigures& f : v) {
      m.plain_off += f.plain_off / v.size();
      m.plain_on += f.plain_on / v.size();
      m.mirrored_off += f.mirrored_off / v.size();
      m.mirrored_on += f.mirrored_on / v.size();
    }
    return m;
  };
  std::vector<MirrorFigures> category_means;
  for (const auto& [category, v] : by_category) {
    out.per_category[category] = mean_of(v);
    category_means.push_back(out.per_category[category]);
  }
  out.mean = mean_of(category_means);

  out.probe = probe;
  out.probe_on = out.probe_off = kNaN;
  if (const auto it = take_of.find(probe); it != take_of.end() && !set.takes[it->second].category.empty()) {
    const EvalTake& take = set.takes[it->second];
    out.probe_category = take.category;
    absl::StatusOr<TakeQueries> q = MakeTakeQueries(take, index.library(), rig_maps);
    if (!q.ok()) return q.status();
    constexpr int kProbeTop = 10;
    const std::vector<SearchHit> on = SearchWay(index, q->mirrored, q->mirrored_mirror, true, match, take.id, kProbeTop);
    const std::vector<SearchHit> off = SearchWay(index, q->mirrored, q->mirrored_mirror, false, match, take.id, kProbeTop);
    out.probe_on = ShareOf(on, set, take_of, take.category, kProbeTop);
    out.probe_off = ShareOf(off, set, take_of, take.category, kProbeTop);
    const std::vector<SearchHit> plain = SearchWay(index, q->plain, q->plain_mirror, false, match, take.id, kProbeTop);
    out.probe_plain = ShareOf(plain, set, take_of, take.category, kProbeTop);
    out.probe_mirrored_hits = static_cast<int>(std::count_if(on.begin(), on.end(), [](const SearchHit& h) { return h.mirrored; }));
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace motionsearch
