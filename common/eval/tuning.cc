#include "common/eval/tuning.h"

#include <algorithm>
#include <map>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/eval/eval_set.h"
#include "common/eval/metrics.h"
#include "common/search/match_defaults.h"
#include "common/util/files.h"
#include "common/util/parallel.h"

namespace motionsearch {

absl::StatusOr<std::vector<LabelledTake>> ReadLabels(const std::string& path, const MotionSearcher& index) {
  absl::StatusOr<std::vector<TsvRow>> rows = ReadTsv(path, {"motion_id", "category"});
  if (!rows.ok()) return rows.status();
  std::vector<LabelledTake> out;
  std::set<std::string> seen;
  for (size_t r = 0; r < rows->size(); ++r) {
    const TsvRow& row = (*rows)[r];
    const std::string where = absl::StrCat(path, ":", r + 2);  // line 1 is the header
    LabelledTake t{row.at("motion_id"), row.at("category"), ""};
    if (index.FindMotion(t.id) == nullptr) {
      return absl::NotFoundError(absl::StrCat(where, ": no motion '", t.id, "' in the index"));
    }
    if (t.category.empty()) return absl::InvalidArgumentError(absl::StrCat(where, ": expected a category, found none"));
    if (!seen.insert(t.id).second) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": motion '", t.id, "' is labelled twice"));
    }
    const auto subject = row.find("subject");
    t.subject = subject != row.end() && !subject->second.empty() ? subject->second : SubjectOf(t.id);
    out.push_back(std::move(t));
  }
  return out;
}

std::vector<MatchParams> TuneGrid::Points() const {
  std::vector<MatchParams> out;
  for (float t : max_tolerance) {
    for (int m : min_con_num) {
      for (float a : alpha) out.push_back({t, m, a, mode, salience});
    }
  }
  return out;
}

TuneGrid DefaultTuneGrid(MatchMode mode) {
  // Salience as the built-in defaults have it, where the mode allows it.
  const bool salience = mode == MatchMode::kSubsequence && BuiltInMatchDefaults().salience;
  return {mode, {0.02f, 0.05f, 0.08f, 0.12f, 0.16f, 0.2f}, {1, 2, 3, 5}, {0.2f, 0.3f, 0.5f, 0.7f}, salience};
}

namespace {

// The mean over categories of the mean TP@N of `queries` (indices into
// labels) under point p.
double CategoryMean(const std::vector<LabelledTake>& labels, const std::vector<double>& tp,
                    const std::vector<int>& queries) {
  std::map<std::string, std::vector<double>> by_category;
  for (int q : queries) by_category[labels[q].category].push_back(tp[q]);
  std::vector<double> means;
  for (const auto& [category, values] : by_category) means.push_back(Mean(values));
  return means.empty() ? 0 : Mean(means);
}

int BestPoint(const std::vector<double>& scores) {
  return static_cast<int>(std::max_element(scores.begin(), scores.end()) - scores.begin());
}

}  // namespace

absl::StatusOr<TuneResult> Tune(const EmbeddedIndex& index, const std::vector<LabelledTake>& labels,
                                const TuneGrid& grid, const TuneOptions& options) {
  std::map<std::string, int> category_size;
  for (const LabelledTake& t : labels) ++category_size[t.category];
  // Queries: labelled takes whose category has another labelled take.
  std::vector<int> queries;
  for (size_t i = 0; i < labels.size(); ++i) {
    if (category_size[labels[i].category] > 1) queries.push_back(static_cast<int>(i));
  }
  std::set<std::string> subjects_set;
  for (int q : queries) subjects_set.insert(labels[q].subject);
  if (queries.empty()) return absl::InvalidArgumentError("no category has two labelled takes: nothing to rank");
  const int folds = std::min<int>(options.folds, static_cast<int>(subjects_set.size()));
  if (folds < 2) {
    return absl::InvalidArgumentError(absl::StrCat("cross-validation by subject needs labelled takes of at least 2 ",
                                                   "subjects, found ", subjects_set.size()));
  }
  std::map<std::string, int> label_of;
  for (size_t i = 0; i < labels.size(); ++i) label_of[labels[i].id] = static_cast<int>(i);

  TuneResult out;
  out.points = grid.Points();
  out.queries = static_cast<int>(queries.size());
  std::set<std::string> categories;
  for (int q : queries) categories.insert(labels[q].category);
  out.categories = static_cast<int>(categories.size());
  // tp[p][label]: TP@N of labelled take `label` as a query under point p.
  std::vector<std::vector<double>> tp(out.points.size(), std::vector<double>(labels.size(), 0));
  const int num_points = static_cast<int>(out.points.size());
  ParallelFor(static_cast<int64_t>(num_points) * queries.size(), options.threads, [&](int64_t job) {
    const int p = static_cast<int>(job / queries.size());
    const int q = queries[job % queries.size()];
    const LabelledTake& query = labels[q];
    const int n = std::min(options.top, category_size[query.category] - 1);
    SearchOptions search;
    search.top_n = n;
    search.match = out.points[p];
    search.exclude_ids = {query.id};
    // The constants are the pattern stage's; refining every query of every
    // grid point would cost a hundred times more (docs/refinement.md).
    search.refine = false;
    const std::vector<SearchHit> hits =
        index.Search(QueryFromEncoded(*index.FindMotion(query.id), std::nullopt).value(), search);
    std::vector<bool> relevant;
    for (const SearchHit& h : hits) {
      const auto l = label_of.find(h.motion_id);
      relevant.push_back(l != label_of.end() && labels[l->second].category == query.category);
    }
    tp[p][q] = TruePositiveRatio(relevant, n);
  });
  for (int p = 0; p < num_points; ++p) out.scores.push_back(CategoryMean(labels, tp[p], queries));
  out.best = BestPoint(out.scores);

  // Folds: subjects by decreasing query count (then name), each to the fold
  // with the fewest queries so far, so that folds are about even in size
  // even when a few performers hold most of the takes.
  std::map<std::string, int> queries_of;
  for (int q : queries) ++queries_of[labels[q].subject];
  std::vector<std::string> subjects(subjects_set.begin(), subjects_set.end());
  std::stable_sort(subjects.begin(), subjects.end(),
                   [&](const std::string& a, const std::string& b) { return queries_of[a] > queries_of[b]; });
  out.folds.resize(folds);
  std::vector<int> fold_size(folds, 0);
  std::map<std::string, int> fold_of;
  for (const std::string& subject : subjects) {
    const int f = static_cast<int>(std::min_element(fold_size.begin(), fold_size.end()) - fold_size.begin());
    fold_of[subject] = f;
    fold_size[f] += queries_of[subject];
    out.folds[f].subjects.push_back(subject);
  }
  double held_out_sum = 0;
  for (int f = 0; f < folds; ++f) {
    std::vector<int> train, test;
    for (int q : queries) (fold_of[labels[q].subject] == f ? test : train).push_back(q);
    std::vector<double> train_scores;
    for (int p = 0; p < num_points; ++p) train_scores.push_back(CategoryMean(labels, tp[p], train));
    FoldResult& fold = out.folds[f];
    fold.queries = static_cast<int>(test.size());
    fold.chosen = BestPoint(train_scores);
    fold.train_score = train_scores[fold.chosen];
    fold.held_out_score = CategoryMean(labels, tp[fold.chosen], test);
    held_out_sum += fold.held_out_score;
  }
  out.held_out_mean = held_out_sum / folds;
  return out;
}

}  // namespace motionsearch
