#include "common/eval/experiment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <set>

#include "absl/strings/str_cat.h"
#include "common/eval/metrics.h"
#include "common/import/import.h"
#include "common/util/parallel.h"

namespace motionsearch {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// The paper's five categories, reported in its order before any other.
const std::vector<std::string> kPaperCategories = {"walk", "run", "jump", "kick", "basketball"};
}  // namespace

std::string ExcerptWayName(ExcerptWay way) {
  switch (way) {
    case ExcerptWay::kByRange:
      return "id+range";
    case ExcerptWay::kByFile:
      return "file";
    case ExcerptWay::kSlower:
      return "file@0.75x";
    case ExcerptWay::kFaster:
      return "file@1.33x";
  }
  return "?";
}

double ExcerptWayTempo(ExcerptWay way) {
  switch (way) {
    case ExcerptWay::kSlower:
      return 0.75;
    case ExcerptWay::kFaster:
      return 1.33;
    default:
      return 1.0;
  }
}

bool IsTempoWay(ExcerptWay way) { return ExcerptWayTempo(way) != 1.0; }

namespace {

// The queries of the excerpts of one source take, `first` .. `last` - 1 of `excerpts`.
absl::Status PrepareTake(const EvalSet& set, const std::vector<Excerpt>& excerpts, size_t first, size_t last,
                         const EmbeddedIndex& index, const std::vector<RigMap>& rig_maps,
                         const BaselineSpace* baselines, std::vector<ExcerptQueries>& out) {
  const EvalTake& take = set.takes[excerpts[first].take];
  const EncodedMotion* stored = index.FindMotion(take.id);
  if (stored == nullptr) return absl::NotFoundError(absl::StrCat(take.id, " is not in the index"));
  absl::StatusOr<Motion> motion = LoadMotion(take.path);
  if (!motion.ok()) return motion.status();
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, rig_maps);
  if (!rig.ok()) return absl::InvalidArgumentError(absl::StrCat(take.path, ": ", rig.status().message()));
  for (size_t e = first; e < last; ++e) {
    const Excerpt& excerpt = excerpts[e];
    if (excerpt.frames.begin < 0 || excerpt.frames.end > motion->num_frames ||
        excerpt.frames.end - excerpt.frames.begin < 2) {
      return absl::InvalidArgumentError(absl::StrCat(take.path, ": excerpt ", excerpt.frames.begin, ":",
                                                     excerpt.frames.end, " does not fit its ", motion->num_frames,
                                                     " frames (is the index built from this file?)"));
    }
    ExcerptQueries& q = out[e];
    q.excerpt = excerpt;
    MethodQuery& by_range = q.ways[static_cast<int>(ExcerptWay::kByRange)];
    absl::StatusOr<EncodedQuery> encoded = QueryFromEncoded(*stored, excerpt.frames);
    if (!encoded.ok()) return encoded.status();
    by_range.encoded = *std::move(encoded);
    if (baselines != nullptr) by_range.frames = baselines->TakeRows(excerpt.take, excerpt.frames);
    const Motion cut = SliceFrames(*motion, excerpt.frames.begin, excerpt.frames.end);
    for (ExcerptWay way : {ExcerptWay::kByFile, ExcerptWay::kSlower, ExcerptWay::kFaster}) {
      const double tempo = ExcerptWayTempo(way);
      const Motion played = tempo == 1.0 ? cut : ChangeTempo(cut, tempo);
      const auto start = std::chrono::steady_clock::now();
      absl::StatusOr<EncodedQuery> encoded = QueryFromMotion(played, *rig, index.library(), std::nullopt);
      if (way == ExcerptWay::kByFile) {
        q.file_encode_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      }
      if (!encoded.ok()) {
        return absl::Status(encoded.status().code(), absl::StrCat(take.path, ": ", encoded.status().message()));
      }
      MethodQuery& file = q.ways[static_cast<int>(way)];
      file.encoded = *std::move(encoded);
      if (baselines != nullptr) file.frames = baselines->Project(played, *rig);
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<ExcerptQueries>> PrepareExcerptQueries(const EvalSet& set,
                                                                  const std::vector<Excerpt>& excerpts,
                                                                  const EmbeddedIndex& index,
                                                                  const std::vector<RigMap>& rig_maps,
                                                                  const BaselineSpace* baselines, int threads) {
  // Runs of excerpts of one take, so that each file is read once.
  std::vector<size_t> starts;
  for (size_t e = 0; e < excerpts.size(); ++e) {
    if (e == 0 || excerpts[e].take != excerpts[e - 1].take) starts.push_back(e);
  }
  starts.push_back(excerpts.size());
  std::vector<ExcerptQueries> out(excerpts.size());
  std::vector<absl::Status> status(starts.size() - 1);
  ParallelFor(static_cast<int64_t>(status.size()), threads, [&](int64_t g) {
    status[g] = PrepareTake(set, excerpts, starts[g], starts[g + 1], index, rig_maps, baselines, out);
  });
  for (const absl::Status& s : status) {
    if (!s.ok()) return s;
  }
  return out;
}

CategoryOutcome ScoreCategoryQuery(const EvalSet& set, int query, const std::vector<int>& order, int top) {
  const EvalTake& q = set.takes[query];
  std::vector<bool> relevance, cross_relevance;
  for (int t : order) {
    const bool relevant = set.takes[t].category == q.category;
    relevance.push_back(relevant);
    if (set.takes[t].subject != q.subject) cross_relevance.push_back(relevant);
  }
  int others = 0;  // same-category takes of other subjects
  for (const EvalTake& t : set.takes) others += t.category == q.category && t.subject != q.subject;
  const int relevant = set.category_size.at(q.category) - 1;  // the query's own take is left out
  CategoryOutcome r;
  r.take = query;
  r.n = std::min(top, relevant);
  r.tp = TruePositiveRatio(relevance, r.n);
  r.ap = AveragePrecision(relevance, relevant);
  r.cross_n = std::min(top, others);
  r.cross_tp = r.cross_n > 0 ? TruePositiveRatio(cross_relevance, r.cross_n) : kNaN;
  r.top.assign(order.begin(), order.begin() + std::min<size_t>(r.n, order.size()));
  return r;
}

ExcerptOutcome ScoreExcerptQuery(const Excerpt& excerpt, const Ranking& ranking) {
  ExcerptOutcome r;
  r.seconds = ranking.seconds;
  for (size_t k = 0; k < ranking.hits.size(); ++k) {
    if (ranking.hits[k].take != excerpt.take) continue;
    r.rank = static_cast<int>(k) + 1;
    r.found = ranking.hits[k].frames;
    r.iou = FrameIou(r.found, excerpt.frames);
    break;
  }
  return r;
}

absl::StatusOr<MethodRun> RunMethod(const EvalMethod& method, const EvalSet& set, const std::vector<int>& queries,
                                    int top, const std::vector<ExcerptQueries>& excerpts, int threads,
                                    const ProgressFn& progress) {
  MethodRun run;
  run.name = method.name();
  run.settings = method.Describe();
  run.timed = method.Timed();
  const int64_t total = static_cast<int64_t>(queries.size() + excerpts.size() * kNumExcerptWays);
  std::mutex mu;
  int64_t done = 0;
  const auto tick = [&] {
    if (!progress) return;
    std::lock_guard<std::mutex> lock(mu);
    progress(run.name, ++done, total);
  };

  run.categories.resize(queries.size());
  std::vector<absl::Status> status(queries.size());
  ParallelFor(static_cast<int64_t>(queries.size()), threads, [&](int64_t i) {
    absl::StatusOr<Ranking> ranking = method.RankTake(queries[i]);
    if (!ranking.ok()) {
      status[i] = ranking.status();
    } else {
      std::vector<int> order;
      for (const RankedTake& h : ranking->hits) order.push_back(h.take);
      run.categories[i] = ScoreCategoryQuery(set, queries[i], order, top);
      run.categories[i].seconds = ranking->seconds;
    }
    tick();
  });
  for (const absl::Status& s : status) {
    if (!s.ok()) return s;
  }

  for (auto& outcomes : run.excerpts) outcomes.resize(excerpts.size());
  ParallelFor(static_cast<int64_t>(excerpts.size() * kNumExcerptWays), threads, [&](int64_t i) {
    const size_t e = static_cast<size_t>(i) / kNumExcerptWays;
    const int way = static_cast<int>(i % kNumExcerptWays);
    const Ranking ranking = method.RankExcerpt(excerpts[e].ways[way], kExcerptHits);
    run.excerpts[way][e] = ScoreExcerptQuery(excerpts[e].excerpt, ranking);
    tick();
  });
  return run;
}

namespace {

// The figures of one group of category queries.
CategoryFigures Summarize(const std::vector<const CategoryOutcome*>& group) {
  std::vector<double> tp, ap, cross;
  CategoryFigures f;
  for (const CategoryOutcome* q : group) {
    tp.push_back(q->tp);
    ap.push_back(q->ap);
    if (q->cross_n > 0) cross.push_back(q->cross_tp);
  }
  f.queries = static_cast<int>(group.size());
  f.tp = Mean(tp);
  f.map = Mean(ap);
  f.cross_queries = static_cast<int>(cross.size());
  f.cross_tp = Mean(cross);
  return f;
}

// The paper's categories, then any other that has queries, in name order.
std::vector<std::string> ReportCategories(const EvalSet& set, const MethodRun& run) {
  std::vector<std::string> out = kPaperCategories;
  std::set<std::string> others;
  for (const CategoryOutcome& q : run.categories) {
    const std::string& c = set.takes[q.take].category;
    if (std::find(out.begin(), out.end(), c) == out.end()) others.insert(c);
  }
  out.insert(out.end(), others.begin(), others.end());
  return out;
}

}  // namespace

CategoryReport SummarizeCategories(const EvalSet& set, const MethodRun& run, int top) {
  CategoryReport r;
  std::vector<double> tp, map, cross, ms;
  std::vector<const CategoryOutcome*> all;
  for (const std::string& c : ReportCategories(set, run)) {
    std::vector<const CategoryOutcome*> in;
    for (const CategoryOutcome& q : run.categories) {
      if (set.takes[q.take].category == c) in.push_back(&q);
    }
    CategoryFigures f = Summarize(in);
    f.category = c;
    f.takes = set.category_size.count(c) ? set.category_size.at(c) : 0;
    f.n = std::min(top, std::max(0, f.takes - 1));
    r.categories.push_back(f);
    if (f.queries == 0) continue;
    tp.push_back(f.tp);
    map.push_back(f.map);
    if (f.cross_queries > 0) cross.push_back(f.cross_tp);
  }
  for (const CategoryOutcome& q : run.categories) {
    all.push_back(&q);
    ms.push_back(1e3 * q.seconds);
  }
  r.mean_of_categories.category = "mean of categories";
  r.mean_of_categories.queries = static_cast<int>(tp.size());
  r.mean_of_categories.tp = Mean(tp);
  r.mean_of_categories.map = Mean(map);
  r.mean_of_categories.cross_queries = static_cast<int>(cross.size());
  r.mean_of_categories.cross_tp = Mean(cross);
  r.mean_of_queries = Summarize(all);
  r.mean_of_queries.category = "mean of queries";
  r.median_ms = Percentile(ms, 50);
  r.p99_ms = Percentile(ms, 99);
  return r;
}

ExcerptFigures SummarizeExcerpts(const std::vector<ExcerptOutcome>& outcomes) {
  ExcerptFigures f;
  f.queries = static_cast<int>(outcomes.size());
  if (outcomes.empty()) {
    f.rank1 = f.localized = f.top3 = f.top3_localized = f.mean_iou = f.median_ms = f.p99_ms = kNaN;
    return f;
  }
  std::vector<double> ious, ms;
  int rank1 = 0, localized = 0, top3 = 0, top3_localized = 0;
  for (const ExcerptOutcome& o : outcomes) {
    const bool placed = o.iou >= kLocalizedIou;
    rank1 += o.rank == 1;
    localized += o.rank == 1 && placed;
    top3 += o.rank >= 1 && o.rank <= 3;
    top3_localized += o.rank >= 1 && o.rank <= 3 && placed;
    if (o.rank > 0) ious.push_back(o.iou);
    ms.push_back(1e3 * o.seconds);
  }
  const double n = static_cast<double>(outcomes.size());
  f.rank1 = rank1 / n;
  f.localized = localized / n;
  f.top3 = top3 / n;
  f.top3_localized = top3_localized / n;
  f.mean_iou = Mean(ious);
  f.median_ms = Percentile(ms, 50);
  f.p99_ms = Percentile(ms, 99);
  return f;
}

}  // namespace motionsearch
