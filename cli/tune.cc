// motionsearch tune: searches the query constants on labelled takes of an
// index, cross-validated by subject, and stores the best as the index's
// defaults (query-defaults.json), which every entry point then uses.
#include <iostream>
#include <thread>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/util/flags.h"
#include "cli/verbs.h"
#include "common/eval/tuning.h"
#include "common/search/match_defaults.h"
#include "common/search/searcher.h"

namespace motionsearch::cli {
namespace {

const flags::VerbSpec kSpec = {
    "tune",
    "--index DIR --labels FILE [--match MODE] [--salience on|off] [--max-tolerance X,...]\n"
    "  [--min-con-num N,...] [--alpha A,...] [--folds K] [--top N] [--threads T] [--dry-run] [--json]",
    "Searches the query constants (MaxTolerance, MinConNum, alpha) of one match mode on labelled\n"
    "takes (docs/scoring.md). Every labelled take queries the index by id, its own take left out,\n"
    "by the pattern stage alone (these constants steer it; refinement is not run for each point);\n"
    "a grid point scores the mean over categories of TP@N (N = min(--top, labelled takes of the\n"
    "category - 1)). Cross-validation by subject: the subjects are dealt into K folds, and each\n"
    "fold is scored with the point chosen on the others, so the table shows how the choice carries\n"
    "to performers it never saw. The best point on all takes is written to DIR/query-defaults.json,\n"
    "the defaults of every query of the index (CLI, embedded, coordinator, Python client), unless\n"
    "--dry-run. FILE is tab-separated with a header: motion_id, category, and optionally subject\n"
    "(else the id up to its first '_').",
    {{"index", "DIR", "the index folder (motionsearch index --out)"},
     {"labels", "FILE", "labelled takes: motion_id<TAB>category[<TAB>subject]"},
     {"match", "MODE", "the mode to tune: subsequence (default) or whole"},
     {"salience", "on|off", "subsequence mode: with or without salience at every point (default: the "
                            "built-in default, on)"},
     {"max-tolerance", "X,...", "MaxTolerance values to try (default 0.02,0.05,0.08,0.12,0.16,0.2)"},
     {"min-con-num", "N,...", "MinConNum values to try (default 1,2,3,5)"},
     {"alpha", "A,...", "alpha values to try (default 0.2,0.3,0.5,0.7)"},
     {"folds", "K", "cross-validation folds by subject (default 3)"},
     {"top", "N", "N of TP@N, capped at category size - 1 (default 20)"},
     {"threads", "T", "worker threads (default: all cores)"},
     {"dry-run", "", "print the table, write nothing"},
     {"json", "", "print the results as JSON"}}};

int Fail(absl::string_view message, int code = 1) {
  absl::FPrintF(stderr, "motionsearch tune: %s\n", message);
  return code;
}

bool ParseNumber(absl::string_view text, int* out) { return absl::SimpleAtoi(text, out); }
bool ParseNumber(absl::string_view text, float* out) { return absl::SimpleAtof(text, out); }

// "a,b,c" of numbers each passing `ok`.
template <typename T>
absl::Status ParseList(const flags::Args& args, const char* flag, bool (*ok)(T), std::vector<T>* out) {
  std::optional<std::string> v = args.Get(flag);
  if (!v) return absl::OkStatus();
  out->clear();
  for (absl::string_view item : absl::StrSplit(*v, ',')) {
    T x;
    if (!ParseNumber(item, &x) || !ok(x)) {
      return absl::InvalidArgumentError(absl::StrCat("--", flag, ": '", item, "' is not a valid value"));
    }
    out->push_back(x);
  }
  return absl::OkStatus();
}

bool UnitValue(float x) { return x >= 0 && x <= 1; }
bool AtLeastOne(int x) { return x >= 1; }

absl::StatusOr<TuneGrid> GridFromFlags(const flags::Args& args) {
  MatchMode mode = MatchMode::kSubsequence;
  if (std::optional<std::string> v = args.Get("match")) {
    std::optional<MatchMode> m = MatchModeFromName(*v);
    if (!m) return absl::InvalidArgumentError("--match takes subsequence or whole");
    mode = *m;
  }
  TuneGrid grid = DefaultTuneGrid(mode);
  if (std::optional<std::string> v = args.Get("salience")) {
    if (*v != "on" && *v != "off") return absl::InvalidArgumentError("--salience takes on or off");
    if (*v == "on" && mode != MatchMode::kSubsequence) {
      return absl::InvalidArgumentError("--salience on applies to --match subsequence only");
    }
    grid.salience = *v == "on";
  }
  if (absl::Status st = ParseList<float>(args, "max-tolerance", UnitValue, &grid.max_tolerance); !st.ok()) return st;
  if (absl::Status st = ParseList<int>(args, "min-con-num", AtLeastOne, &grid.min_con_num); !st.ok()) return st;
  if (absl::Status st = ParseList<float>(args, "alpha", UnitValue, &grid.alpha); !st.ok()) return st;
  return grid;
}

std::string PointText(const MatchParams& p) {
  return absl::StrFormat("%s%s %.3g / %d / %.2g", MatchModeName(p.mode), p.salience ? "+salience" : "",
                         p.max_tolerance, p.min_con_num, p.alpha);
}

nlohmann::json PointJson(const MatchParams& p) {
  return {{"mode", std::string(MatchModeName(p.mode))},
          {"max_tolerance", p.max_tolerance},
          {"min_con_num", p.min_con_num},
          {"alpha", p.alpha},
          {"salience", p.salience}};
}

nlohmann::json ResultJson(const TuneResult& r, const std::string& written) {
  nlohmann::json points = nlohmann::json::array(), folds = nlohmann::json::array();
  for (size_t p = 0; p < r.points.size(); ++p) {
    nlohmann::json j = PointJson(r.points[p]);
    j["score"] = r.scores[p];
    points.push_back(j);
  }
  for (const FoldResult& f : r.folds) {
    folds.push_back({{"subjects", f.subjects},
                     {"queries", f.queries},
                     {"chosen", PointJson(r.points[f.chosen])},
                     {"train_score", f.train_score},
                     {"held_out_score", f.held_out_score}});
  }
  return {{"queries", r.queries},  {"categories", r.categories},      {"points", points},
          {"folds", folds},        {"held_out_mean", r.held_out_mean}, {"best", PointJson(r.points[r.best])},
          {"best_score", r.scores[r.best]}, {"written", written}};
}

void PrintResult(const TuneResult& r, const std::string& written) {
  absl::PrintF("%d labelled queries in %d categories, %d grid points (max-tolerance / min-con-num / alpha)\n",
               r.queries, r.categories, r.points.size());
  std::vector<int> order(r.points.size());
  for (size_t p = 0; p < order.size(); ++p) order[p] = static_cast<int>(p);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return r.scores[a] > r.scores[b]; });
  absl::PrintF("\nbest points on all queries (TP@N, mean over categories):\n");
  for (size_t i = 0; i < std::min<size_t>(10, order.size()); ++i) {
    absl::PrintF("  %-36s %.3f\n", PointText(r.points[order[i]]), r.scores[order[i]]);
  }
  absl::PrintF("\ncross-validation by subject (each fold scored with the point chosen on the others):\n");
  for (size_t f = 0; f < r.folds.size(); ++f) {
    const FoldResult& fold = r.folds[f];
    absl::PrintF("  fold %d: %3d queries of subjects %-28s chose %-32s train %.3f  held out %.3f\n", f + 1,
                 fold.queries, absl::StrJoin(fold.subjects, ","), PointText(r.points[fold.chosen]), fold.train_score,
                 fold.held_out_score);
  }
  absl::PrintF("  held-out mean %.3f\n\nchosen: %s (%.3f on all queries)\n", r.held_out_mean,
               PointText(r.points[r.best]), r.scores[r.best]);
  absl::PrintF(written.empty() ? "not written (--dry-run)\n" : "written to %s\n", written);
}

}  // namespace

int RunTune(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(kSpec, argv, &exit_code);
  if (!args) return exit_code;
  const std::optional<std::string> dir = args->Get("index"), labels_path = args->Get("labels");
  if (!dir || !labels_path) return Fail("--index DIR and --labels FILE are required (see --help)", 2);
  absl::StatusOr<TuneGrid> grid = GridFromFlags(*args);
  if (!grid.ok()) return Fail(grid.status().message(), 2);
  TuneOptions options;
  options.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  for (const auto& [flag, field, least] : {std::tuple{"folds", &options.folds, 2}, std::tuple{"top", &options.top, 1},
                                           std::tuple{"threads", &options.threads, 1}}) {
    if (std::optional<std::string> v = args->Get(flag); v && (!absl::SimpleAtoi(*v, field) || *field < least)) {
      return Fail(absl::StrCat("--", flag, " takes a whole number of at least ", least), 2);
    }
  }
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(*dir);
  if (!index.ok()) return Fail(index.status().message());
  absl::StatusOr<std::vector<LabelledTake>> labels = ReadLabels(*labels_path, **index);
  if (!labels.ok()) return Fail(labels.status().message());
  absl::StatusOr<TuneResult> result = Tune(**index, *labels, *grid, options);
  if (!result.ok()) return Fail(result.status().message());

  std::string written;
  if (!args->Has("dry-run")) {
    const std::string note = absl::StrFormat(
        "motionsearch tune on %d labelled takes of %s: TP@N %.3f (mean over %d categories), held-out %.3f over %d "
        "folds by subject",
        result->queries, *labels_path, result->scores[result->best], result->categories, result->held_out_mean,
        result->folds.size());
    if (absl::Status st = WriteMatchDefaults(*dir, result->points[result->best], note); !st.ok()) {
      return Fail(st.message());
    }
    written = MatchDefaultsPath(*dir);
  }
  if (args->Has("json")) {
    std::cout << ResultJson(*result, written).dump(2) << "\n";
  } else {
    PrintResult(*result, written);
  }
  return 0;
}

}  // namespace motionsearch::cli
