// motionsearch eval: the accuracy experiment (docs/evaluation.md). This file
// is the command: flags, building or loading the index, wiring the methods
// of common/eval, and the report (text or JSON). The experiment itself is
// common/eval/experiment.h.
#include <stdlib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <thread>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/util/flags.h"
#include "cli/match_flags.h"
#include "cli/progress.h"
#include "cli/verbs.h"
#include "common/eval/cross_rig.h"
#include "common/eval/eval_set.h"
#include "common/eval/excerpts.h"
#include "common/eval/experiment.h"
#include "common/eval/methods.h"
#include "common/eval/mirror_eval.h"
#include "common/eval/metrics.h"
#include "common/eval/rerig_eval.h"
#include "common/index/index_builder.h"
#include "common/search/searcher.h"
#include "common/util/scratch_dir.h"

namespace motionsearch::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const flags::VerbSpec kSpec = WithMatchFlags({
    "eval",
    "[--data DIR] [--index DIR | --params FILE] [--features KIND] [--rig-map MAP]... [--top N] [--threads T]\n"
    "  [--methods ours,ours-paper,dtw,window-nn] [--excerpts-per-take K] [--seed S] [--rerig LIST|none]\n"
    "  [--fast] [--json]",
    "The accuracy experiment (docs/evaluation.md). Category queries: every take of\n"
    "subset_5class.tsv on the CMU31 skeleton queries the index of all takes of the data folder\n"
    "(*.bvh there and in iclone_cc/), its own take left out; per category the true-positive ratio\n"
    "of the top N = min(--top, category size - 1), the mean average precision, and the cross-subject\n"
    "ratio (the query's own performer's takes removed). Excerpt queries: K excerpts of 2-5 s of every\n"
    "CMU31 take of at least 10 s, asked for by id and range, as a file, and as a file at 0.75x and\n"
    "1.33x tempo: is the source at rank 1 (top 3 for the tempo changes), and does the reported range\n"
    "overlap the excerpt (IoU >= 0.5). Cross-rig: every CMU31 take re-rigged (docs/rerig.md: other names,\n"
    "bone lengths, twist joints, rest poses) queries the index of the originals as a file: is the\n"
    "original at rank 1. Methods: ours (the default search; the match flags apply to\n"
    "it), ours-paper (Algorithm 2 over whole takes with the paper's constants), and two baselines\n"
    "over joint angles (DTW; nearest neighbours over 1 s windows), each with its latency. Without\n"
    "--index an index is built in a temporary folder. Takes whose rig cannot be mapped are left\n"
    "out with a warning (the iClone takes need --rig-map rigs/iclone_cc.rigmap).",
    {{"data", "DIR", "the CMU data folder (default: $MS_CMU_DATA, else the one beside the project, as the tests find it)"},
     {"index", "DIR", "evaluate this index instead of building one"},
     {"params", "FILE", "parameters of the index to build (docs/calibration.md); defaults otherwise"},
     {"features", "KIND", "features of the index to build: joint_angles or bone_directions (docs/features.md)"},
     {"rig-map", "MAP", "a rig map file, complete or partial; most rigs need none (docs/rig-map.md); repeatable"},
     {"top", "N", "N of the true-positive ratio, capped at category size - 1 (default 20)"},
     {"threads", "T", "worker threads (default: all cores)"},
     {"methods", "LIST", "comma-separated subset of ours, ours-paper, dtw, window-nn (default all)"},
     {"excerpts-per-take", "K", "excerpts drawn from each long take (default 2; 1 with --fast; 0: none)"},
     {"seed", "S", "the seed the excerpts are drawn with (default 1)"},
     {"rerig", "LIST", "cross-rig variants: names, bone_lengths, twist, a_pose, bones_along_y, all (default all), or none"},
     {"fast", "", "every 4th category query of each category, 1 excerpt per take, every 4th CMU31 take re-rigged (the CI run)"},
     {"no-mirror-section", "", "skip the mirror section (mirrored category queries, mirror search off and on;\n"
                               "docs/mirror.md), which runs with the ours method"},
     {"json", "", "print the results as JSON"}}});

const std::vector<std::string> kMethods = {"ours", "ours-paper", "dtw", "window-nn"};
// --fast keeps every kFastQueryStride-th category query of each category.
constexpr int kFastQueryStride = 4;

constexpr flags::Failure Fail{"motionsearch eval"};

void Warn(absl::string_view message) { absl::FPrintF(stderr, "motionsearch eval: warning: %s\n", message); }

double Since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

absl::StatusOr<std::string> ResolveDataDir(const flags::Args& args) {
  std::error_code ec;
  if (std::optional<std::string> d = args.Get("data")) {
    if (!fs::is_directory(*d, ec)) return absl::NotFoundError(absl::StrCat("--data ", *d, " is not a folder"));
    return *d;
  }
  if (const char* env = getenv("MS_CMU_DATA"); env != nullptr && *env != '\0') {
    if (!fs::is_directory(env, ec))
      return absl::NotFoundError(absl::StrCat("$MS_CMU_DATA (", env, ") is not a folder"));
    return std::string(env);
  }
  const fs::path fallback = fs::current_path(ec) / "../shared/data/cmu";
  if (fs::is_directory(fallback, ec)) return fallback.lexically_normal().string();
  return absl::NotFoundError(absl::StrCat("no data folder: $MS_CMU_DATA is not set and ", fallback.string(),
                                          " does not exist; pass --data DIR"));
}

// Every take of the data folder: *.bvh in it and in iclone_cc/. Not
// recursive, because asfamc_samples/ holds AMC copies of BVH takes.
std::vector<std::string> TakeFiles(const std::string& data_dir) {
  std::vector<std::string> files;
  for (const fs::path& dir : {fs::path(data_dir), fs::path(data_dir) / "iclone_cc"}) {
    std::error_code ec;
    for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
      if (e.is_regular_file() && e.path().extension() == ".bvh") files.push_back(e.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

// How the index came about, for the report.
struct IndexSource {
  std::string description;  // "all takes of DIR, ..." or "loaded from DIR"
  double build_seconds = 0;
  std::vector<std::string> left_out;
};

absl::StatusOr<IndexSource> BuildTemporaryIndex(const std::string& data_dir, const std::string& out,
                                                IndexBuildOptions options, const std::string& params_name) {
  const std::vector<std::string> files = TakeFiles(data_dir);
  if (files.empty()) return absl::NotFoundError(absl::StrCat("no *.bvh takes in ", data_dir));
  absl::FPrintF(stderr, "motionsearch eval: building an index of the %d takes of %s in %s (%s)\n", files.size(),
                data_dir, out, params_name);
  // Unmappable takes (iClone without its rig map) are left out, not fatal: the
  // experiment still runs on the rest, and the warnings say what is missing.
  options.skip_bad_files = true;
  ProgressBar bar(true);
  options.progress = [&bar](absl::string_view stage, int64_t done, int64_t total) { bar.Update(stage, done, total); };
  const Clock::time_point start = Clock::now();
  absl::StatusOr<IndexBuildReport> report = BuildIndex(files, out, options);
  bar.Finish();
  if (!report.ok()) return report.status();
  IndexSource source{absl::StrCat("all takes of ", data_dir, ", ", params_name), Since(start), report->skipped};
  absl::FPrintF(stderr, "motionsearch eval: index of %d takes built in %.1f s on %d threads\n", report->motions,
                source.build_seconds, options.threads);
  for (const std::string& s : report->skipped) Warn(absl::StrCat("left out of the index: ", s));
  return source;
}

// The index's takes (each shard holds its own).
std::vector<MotionInfo> IndexedTakes(const EmbeddedIndex& index) {
  std::vector<MotionInfo> takes;
  for (const auto& shard : index.shards()) {
    for (const EncodedMotion& m : shard->shard().motions) takes.push_back(m.info);
  }
  return takes;
}

absl::StatusOr<std::vector<RerigVariant>> ParseRerigVariants(const std::optional<std::string>& text) {
  const std::vector<RerigVariant> all = RerigEvalVariants();
  if (!text) return all;
  if (*text == "none") return std::vector<RerigVariant>();
  std::vector<RerigVariant> out;
  for (absl::string_view name : absl::StrSplit(*text, ',', absl::SkipEmpty())) {
    auto it = std::find_if(all.begin(), all.end(), [&](const RerigVariant& v) { return v.name == name; });
    if (it == all.end()) {
      std::vector<std::string> names;
      for (const RerigVariant& v : all) names.push_back(v.name);
      return absl::InvalidArgumentError(
          absl::StrCat("--rerig: unknown variant '", name, "' (", absl::StrJoin(names, ", "), ", or none)"));
    }
    if (std::none_of(out.begin(), out.end(), [&](const RerigVariant& v) { return v.name == name; })) out.push_back(*it);
  }
  if (out.empty()) return absl::InvalidArgumentError("--rerig names no variant (say none to skip the section)");
  return out;
}

absl::StatusOr<std::vector<std::string>> ParseMethods(const std::optional<std::string>& text) {
  if (!text) return kMethods;
  std::vector<std::string> out;
  for (absl::string_view m : absl::StrSplit(*text, ',', absl::SkipEmpty())) {
    if (std::find(kMethods.begin(), kMethods.end(), m) == kMethods.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--methods: unknown method '", m, "' (", absl::StrJoin(kMethods, ", "), ")"));
    }
    if (std::find(out.begin(), out.end(), m) == out.end()) out.push_back(std::string(m));
  }
  if (out.empty()) return absl::InvalidArgumentError("--methods names no method");
  return out;
}

// What the flags ask for, checked.
struct EvalFlags {
  int threads = 1;
  int top = 20;
  std::vector<std::string> methods;
  int excerpts_per_take = 2;
  uint64_t seed = 1;
  std::vector<RerigVariant> rerig;  // the cross-rig variants to run
  bool fast = false;
  bool json = false;
  MatchOverrides match_overrides;  // ours', over the index's defaults
  MatchParams match;               // what they come to, once the index is loaded
};

absl::StatusOr<EvalFlags> ParseFlags(const flags::Args& args) {
  EvalFlags f;
  f.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  if (std::optional<std::string> v = args.Get("threads");
      v && (!absl::SimpleAtoi(*v, &f.threads) || f.threads < 1 || f.threads > 256)) {
    return absl::InvalidArgumentError("--threads takes a whole number from 1 to 256");
  }
  if (std::optional<std::string> v = args.Get("top"); v && (!absl::SimpleAtoi(*v, &f.top) || f.top < 1 || f.top > 100000)) {
    return absl::InvalidArgumentError("--top takes a whole number from 1 to 100000");
  }
  absl::StatusOr<std::vector<std::string>> methods = ParseMethods(args.Get("methods"));
  if (!methods.ok()) return methods.status();
  f.methods = *std::move(methods);
  absl::StatusOr<std::vector<RerigVariant>> rerig = ParseRerigVariants(args.Get("rerig"));
  if (!rerig.ok()) return rerig.status();
  f.rerig = *std::move(rerig);
  f.fast = args.Has("fast");
  f.json = args.Has("json");
  if (f.fast) f.excerpts_per_take = 1;
  if (std::optional<std::string> v = args.Get("excerpts-per-take");
      v && (!absl::SimpleAtoi(*v, &f.excerpts_per_take) || f.excerpts_per_take < 0 || f.excerpts_per_take > 100)) {
    return absl::InvalidArgumentError("--excerpts-per-take takes a whole number from 0 to 100");
  }
  if (std::optional<std::string> v = args.Get("seed"); v && !absl::SimpleAtoi(*v, &f.seed)) {
    return absl::InvalidArgumentError("--seed takes a whole number from 0 to 2^64 - 1");
  }
  // ours is the default search, with the match flags given
  absl::StatusOr<MatchOverrides> match = ParseMatchFlags(args);
  if (!match.ok()) return match.status();
  f.match_overrides = *match;
  return f;
}

// Everything the report shows.
struct Run {
  std::string data_dir;
  IndexSource index;
  std::string library_id;
  IndexParams params;
  EvalFlags flags;
  EvalSet set;
  std::vector<int> queries;  // the category queries run
  ExcerptPlan plan;
  std::vector<Excerpt> excerpts;
  double excerpt_prepare_seconds = 0;
  std::vector<double> file_encode_ms;  // per excerpt: encoding the cut file for ours
  std::string baseline_frames;  // empty when no baseline ran
  double baseline_frames_seconds = 0;
  std::vector<MethodRun> methods;
  std::vector<CategoryReport> categories;                                  // per method
  std::vector<std::array<ExcerptFigures, kNumExcerptWays>> excerpt_figures;  // per method, by way
  std::optional<CrossRigReport> cross_rig;  // of ours, when it ran
  std::vector<int> rerig_takes;              // the CMU31 takes re-rigged
  std::vector<RerigVariantRun> rerig;        // per variant
  double rerig_seconds = 0;
  std::optional<MirrorEvalResult> mirror;  // the mirror section, when it ran
  double total_seconds = 0;
};

int LongTakes(const Run& run) {
  int n = 0;
  for (size_t e = 0; e < run.excerpts.size(); ++e) n += e == 0 || run.excerpts[e].take != run.excerpts[e - 1].take;
  return n;
}

std::string Figure(double v) { return std::isnan(v) ? "-" : absl::StrFormat("%.3f", v); }
std::string Ms(double v) { return std::isnan(v) ? "-" : absl::StrFormat("%.2f", v); }

void PrintHeader(const Run& run) {
  absl::PrintF("motionsearch eval%s: %d category queries (CMU31 takes of subset_5class.tsv%s) and %d excerpts "
               "(%d of each of %d CMU31 takes of >= %g s, seed %d) against %d takes of %s; threads %d\n",
               run.flags.fast ? " --fast" : "", run.queries.size(),
               run.flags.fast ? absl::StrFormat(", every %dth of each category", kFastQueryStride) : "",
               run.excerpts.size(), run.plan.per_take, LongTakes(run), run.plan.min_take_seconds, run.plan.seed,
               run.set.takes.size(), run.data_dir, run.flags.threads);
  absl::PrintF("index: %s", run.index.description);
  if (run.index.build_seconds > 0) absl::PrintF(", built in %.1f s", run.index.build_seconds);
  absl::PrintF("; library %s, %s features\n", run.library_id, FeatureKindName(run.params.features));
  if (!run.index.left_out.empty()) {
    absl::PrintF("  %d takes left out, that could not be indexed (the warnings on stderr say why)\n",
                 run.index.left_out.size());
  }
  if (!run.baseline_frames.empty()) {
    absl::PrintF("baselines' frames: %s (%.1f s)\n", run.baseline_frames, run.baseline_frames_seconds);
  }
  for (const MethodRun& m : run.methods) absl::PrintF("%-10s %s\n", m.name, m.settings);
}

const ExcerptFigures& Way(const Run& run, size_t method, ExcerptWay way) {
  return run.excerpt_figures[method][static_cast<int>(way)];
}

void PrintHeadline(const Run& run) {
  absl::PrintF(
      "\nheadline: TP@N, mAP and cross-subject TP@N' as the mean over categories; excerpts sent as files: "
      "source at rank 1 and localized (IoU >= %g); tempo-changed: source in the top 3 (0.75x / 1.33x)\n",
      kLocalizedIou);
  absl::PrintF("%-10s %7s %7s %7s %9s %9s %9s %9s\n", "method", "TP@N", "mAP", "cross", "rank-1", "localized",
               "top3@.75", "top3@1.33");
  for (size_t i = 0; i < run.methods.size(); ++i) {
    const CategoryFigures& c = run.categories[i].mean_of_categories;
    const ExcerptFigures& file = Way(run, i, ExcerptWay::kByFile);
    absl::PrintF("%-10s %7s %7s %7s %9s %9s %9s %9s\n", run.methods[i].name, Figure(c.tp), Figure(c.map),
                 Figure(c.cross_tp), Figure(file.rank1), Figure(file.localized),
                 Figure(Way(run, i, ExcerptWay::kSlower).top3), Figure(Way(run, i, ExcerptWay::kFaster).top3));
  }
}

void PrintCategoryRow(const std::string& method, const CategoryFigures& f, bool per_category) {
  absl::PrintF("%-10s %-20s %7d %6s %4s %7s %7s %7d %7s\n", method, f.category, f.queries,
               per_category ? absl::StrCat(f.takes) : "", per_category ? absl::StrCat(f.n) : "", Figure(f.tp),
               Figure(f.map), f.cross_queries, Figure(f.cross_tp));
}

void PrintCategories(const Run& run) {
  absl::PrintF(
      "\ncategory queries: N = min(%d, category size - 1), the query's own take left out; cross: the query's "
      "subject's takes removed, N' = min(%d, same-category takes of other subjects), queries with N' = 0 skipped\n",
      run.flags.top, run.flags.top);
  absl::PrintF("%-10s %-20s %7s %6s %4s %7s %7s %7s %7s\n", "method", "category", "queries", "takes", "N", "TP@N",
               "mAP", "x-quer", "x-TP@N'");
  for (size_t i = 0; i < run.methods.size(); ++i) {
    const CategoryReport& r = run.categories[i];
    for (const CategoryFigures& f : r.categories) PrintCategoryRow(run.methods[i].name, f, true);
    PrintCategoryRow(run.methods[i].name, r.mean_of_categories, false);
    PrintCategoryRow(run.methods[i].name, r.mean_of_queries, false);
    absl::PrintF("\n");
  }
}

void PrintExcerpts(const Run& run) {
  absl::PrintF(
      "excerpt queries: %d excerpts, asked for by id + range (the stored take's pattern lists, the source not "
      "left out) and as files (cut and encoded afresh; also at 0.75x and 1.33x tempo); localized: IoU of the "
      "source's reported range with the excerpt's frames >= %g\n",
      run.excerpts.size(), kLocalizedIou);
  absl::PrintF("%-10s %-11s %7s %7s %9s %7s %9s %8s %9s %9s\n", "method", "way", "queries", "rank-1", "localized",
               "top-3", "top3+IoU", "mean IoU", "median ms", "p99 ms");
  for (size_t i = 0; i < run.methods.size(); ++i) {
    for (ExcerptWay way : kExcerptWays) {
      const ExcerptFigures& f = Way(run, i, way);
      absl::PrintF("%-10s %-11s %7d %7s %9s %7s %9s %8s %9s %9s\n", run.methods[i].name, ExcerptWayName(way),
                   f.queries, Figure(f.rank1), Figure(f.localized), Figure(f.top3), Figure(f.top3_localized),
                   Figure(f.mean_iou), Ms(f.median_ms), Ms(f.p99_ms));
    }
  }
}

void PrintRerig(const Run& run) {
  if (run.rerig.empty()) return;
  absl::PrintF(
      "\ncross-rig (docs/rerig.md): %d CMU31 takes%s, each re-rigged and sent as a whole-take file query (ours, "
      "its match settings) to the index of the originals; rank-1: the original ranked first (%.1f s)\n",
      run.rerig_takes.size(), run.flags.fast ? " (every 4th)" : "", run.rerig_seconds);
  absl::PrintF("%-14s %7s %7s %7s  %s\n", "variant", "queries", "rank-1", "top-10", "the new rig");
  for (const RerigVariantRun& v : run.rerig) {
    int top10 = 0;
    for (const RerigOutcome& o : v.outcomes) top10 += o.rank > 0;
    absl::PrintF("%-14s %7d %7s %7s  %s\n", v.name, v.queries(), Figure(v.rank1()),
                 Figure(v.queries() > 0 ? static_cast<double>(top10) / v.queries() : NAN), v.description);
  }
}

void PrintLatency(const Run& run) {
  absl::PrintF(
      "\nlatency per query (ms): wall time of the method's search call, %d queries at a time, after the "
      "precomputation (not timed: loading the index, encoding the query; features, PCA and windows). Category "
      "queries rank every take; excerpt queries ask for the top %d\n",
      run.flags.threads, kExcerptHits);
  absl::PrintF("%-10s %12s %12s %12s %12s %12s\n", "method", "cat. median", "cat. p99", "exc. median", "exc. p99",
               "precompute s");
  for (size_t i = 0; i < run.methods.size(); ++i) {
    std::vector<ExcerptOutcome> all;
    for (const auto& way : run.methods[i].excerpts) all.insert(all.end(), way.begin(), way.end());
    const ExcerptFigures excerpts = SummarizeExcerpts(all);
    absl::PrintF("%-10s %12s %12s %12s %12s %12.2f   %s\n", run.methods[i].name, Ms(run.categories[i].median_ms),
                 Ms(run.categories[i].p99_ms), Ms(excerpts.median_ms), Ms(excerpts.p99_ms),
                 run.methods[i].precompute_seconds, run.methods[i].timed);
  }
  absl::PrintF(
      "encoding an excerpt file for ours (QueryFromMotion, outside the search times above): median %s ms, "
      "p99 %s ms\n",
      Ms(Percentile(run.file_encode_ms, 50)), Ms(Percentile(run.file_encode_ms, 99)));
  absl::PrintF("\ntotal %.1f s (excerpt queries prepared in %.1f s)\n", run.total_seconds,
               run.excerpt_prepare_seconds);
}

void PrintMirror(const Run& run) {
  if (!run.mirror) return;
  const MirrorEvalResult& m = *run.mirror;
  absl::PrintF(
      "\nmirror (docs/mirror.md): %d category queries read from their files, as recorded and mirrored "
      "(MirrorMotion); TP@N of ours, mirror search off and on (%.1f s)\n",
      m.queries, m.seconds);
  absl::PrintF("%-12s %12s %12s %14s %14s\n", "category", "plain, off", "plain, on", "mirrored, off", "mirrored, on");
  auto row = [](const std::string& name, const MirrorFigures& f) {
    absl::PrintF("%-12s %12s %12s %14s %14s\n", name, Figure(f.plain_off), Figure(f.plain_on), Figure(f.mirrored_off),
                 Figure(f.mirrored_on));
  };
  row("mean", m.mean);
  for (const auto& [category, f] : m.per_category) row(category, f);
  absl::PrintF(
      "mirrored %s (%s): top-10 precision of %s %s with mirror search on (%d of 10 by the mirror), %s off; "
      "the take as recorded %s\n",
      m.probe, m.probe_category.empty() ? "not in the index" : m.probe_category, m.probe_category, Figure(m.probe_on),
      m.probe_mirrored_hits, Figure(m.probe_off), Figure(m.probe_plain));
  absl::PrintF("search time of a recorded query (the whole ranking), median: %s ms off, %s ms on\n",
               Ms(m.median_ms_off), Ms(m.median_ms_on));
}

// JSON numbers cannot be NaN: an undefined figure is null.
nlohmann::json Number(double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); }

nlohmann::json CategoryJson(const CategoryFigures& f) {
  return {{"category", f.category}, {"queries", f.queries},          {"takes", f.takes},
          {"n", f.n},               {"tp", Number(f.tp)},            {"map", Number(f.map)},
          {"cross_queries", f.cross_queries}, {"cross_tp", Number(f.cross_tp)}};
}

nlohmann::json ExcerptFiguresJson(const ExcerptFigures& f) {
  return {{"queries", f.queries},
          {"rank1", Number(f.rank1)},
          {"localized", Number(f.localized)},
          {"top3", Number(f.top3)},
          {"top3_localized", Number(f.top3_localized)},
          {"mean_iou", Number(f.mean_iou)},
          {"latency_ms", {{"median", Number(f.median_ms)}, {"p99", Number(f.p99_ms)}}}};
}

nlohmann::json MethodJson(const Run& run, size_t i) {
  const MethodRun& m = run.methods[i];
  const CategoryReport& r = run.categories[i];
  nlohmann::json categories = nlohmann::json::array();
  for (const CategoryFigures& f : r.categories) categories.push_back(CategoryJson(f));
  nlohmann::json queries = nlohmann::json::array();
  for (const CategoryOutcome& q : m.categories) {
    std::vector<std::string> top;
    for (int t : q.top) top.push_back(run.set.takes[t].id);
    queries.push_back({{"motion_id", run.set.takes[q.take].id},
                       {"category", run.set.takes[q.take].category},
                       {"n", q.n},
                       {"tp", Number(q.tp)},
                       {"ap", Number(q.ap)},
                       {"cross_n", q.cross_n},
                       {"cross_tp", Number(q.cross_tp)},
                       {"ms", 1e3 * q.seconds},
                       {"top", top}});
  }
  nlohmann::json excerpts = nlohmann::json::object();
  for (ExcerptWay way : kExcerptWays) {
    nlohmann::json each = nlohmann::json::array();
    for (const ExcerptOutcome& o : m.excerpts[static_cast<int>(way)]) {
      each.push_back({{"rank", o.rank}, {"iou", o.iou}, {"found", {o.found.begin, o.found.end}}, {"ms", 1e3 * o.seconds}});
    }
    nlohmann::json w = ExcerptFiguresJson(Way(run, i, way));
    w["excerpts"] = each;
    excerpts[ExcerptWayName(way)] = w;
  }
  return {{"settings", m.settings},
          {"categories", categories},
          {"mean_of_categories", CategoryJson(r.mean_of_categories)},
          {"mean_of_queries", CategoryJson(r.mean_of_queries)},
          {"latency_ms", {{"median", Number(r.median_ms)}, {"p99", Number(r.p99_ms)}, {"timed", m.timed}}},
          {"precompute_seconds", m.precompute_seconds},
          {"queries", queries},
          {"excerpts", excerpts}};
}

void PrintCrossRig(const Run& run) {
  if (!run.cross_rig) return;
  const CrossRigReport& c = *run.cross_rig;
  absl::PrintF("\ncross-rig (ours; %s features): the iClone walk %s's top 10 are CMU31 walks: %s; the CMU walk %s "
               "ranks it %d of %d\n",
               FeatureKindName(run.params.features), kCrossRigWalk, Figure(c.walk_top10_cmu_walks), kCmuWalk,
               c.cmu_walk_ranks_iclone_walk, c.ranked);
  absl::PrintF("  TP@N, mean of the %d categories both score: both rigs mixed %s (%d queries, %d on other rigs), "
               "CMU31 alone %s (%d queries): %+.3f\n",
               c.categories, Figure(c.mixed_tp), c.mixed_queries, c.other_rig_queries, Figure(c.cmu31_tp),
               c.cmu31_queries, c.mixed_tp - c.cmu31_tp);
}

nlohmann::json CrossRigJson(const Run& run) {
  if (!run.cross_rig) return nullptr;
  const CrossRigReport& c = *run.cross_rig;
  auto number = [](double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); };
  return {{"walk_query", kCrossRigWalk},
          {"walk_top10_cmu_walks", number(c.walk_top10_cmu_walks)},
          {"cmu_walk", kCmuWalk},
          {"cmu_walk_ranks_iclone_walk", c.cmu_walk_ranks_iclone_walk},
          {"ranked", c.ranked},
          {"mixed_tp", number(c.mixed_tp)},
          {"mixed_queries", c.mixed_queries},
          {"other_rig_queries", c.other_rig_queries},
          {"cmu31_tp", number(c.cmu31_tp)},
          {"cmu31_queries", c.cmu31_queries},
          {"categories", c.categories}};
}

nlohmann::json RerigJson(const Run& run) {
  nlohmann::json variants = nlohmann::json::object();
  for (const RerigVariantRun& v : run.rerig) {
    nlohmann::json misses = nlohmann::json::array();
    for (const RerigOutcome& o : v.outcomes) {
      if (o.rank != 1) misses.push_back({{"motion_id", run.set.takes[o.take].id}, {"rank", o.rank}, {"first", o.first}});
    }
    variants[v.name] = {{"description", v.description},
                        {"queries", v.queries()},
                        {"rank1", Number(v.rank1())},
                        {"misses", misses}};
  }
  return {{"takes", run.rerig_takes.size()}, {"seconds", run.rerig_seconds}, {"variants", variants}};
}
nlohmann::json MirrorJson(const Run& run);

nlohmann::json ReportJson(const Run& run) {
  nlohmann::json methods = nlohmann::json::object();
  for (size_t i = 0; i < run.methods.size(); ++i) methods[run.methods[i].name] = MethodJson(run, i);
  // The mirror section is ours' (docs/mirror.md).
  if (run.mirror && methods.contains("ours")) methods["ours"]["mirror"] = MirrorJson(run);
  nlohmann::json excerpts = nlohmann::json::array();
  for (const Excerpt& e : run.excerpts) {
    excerpts.push_back({{"motion_id", run.set.takes[e.take].id}, {"frames", {e.frames.begin, e.frames.end}}});
  }
  return {{"data", run.data_dir},
          {"fast", run.flags.fast},
          {"features", std::string(FeatureKindName(run.params.features))},
          {"cross_rig", CrossRigJson(run)},
          {"index",
           {{"source", run.index.description},
            {"build_seconds", run.index.build_seconds},
            {"left_out", run.index.left_out},
            {"library_id", run.library_id}}},
          {"params", nlohmann::json::parse(IndexParamsToJson(run.params))},
          {"baseline_frames", run.baseline_frames},
          {"top", run.flags.top},
          {"threads", run.flags.threads},
          {"takes", run.set.takes.size()},
          {"queries", run.queries.size()},
          {"excerpt_plan",
           {{"seed", run.plan.seed},
            {"per_take", run.plan.per_take},
            {"min_take_seconds", run.plan.min_take_seconds},
            {"seconds", {run.plan.min_seconds, run.plan.max_seconds}}}},
          {"excerpts", excerpts},
          {"file_encode_ms",
           {{"median", Number(Percentile(run.file_encode_ms, 50))}, {"p99", Number(Percentile(run.file_encode_ms, 99))}}},
          {"total_seconds", run.total_seconds},
          {"rerig", RerigJson(run)},
          {"methods", methods}};
}

nlohmann::json MirrorJson(const Run& run) {
  if (!run.mirror) return nullptr;
  const MirrorEvalResult& m = *run.mirror;
  auto figures = [](const MirrorFigures& f) {
    return nlohmann::json{{"plain_off", Number(f.plain_off)},
                          {"plain_on", Number(f.plain_on)},
                          {"mirrored_off", Number(f.mirrored_off)},
                          {"mirrored_on", Number(f.mirrored_on)}};
  };
  nlohmann::json per = nlohmann::json::object();
  for (const auto& [category, f] : m.per_category) per[category] = figures(f);
  return {{"queries", m.queries},
          {"mean", figures(m.mean)},
          {"per_category", per},
          {"probe", {{"id", m.probe}, {"category", m.probe_category}, {"top10_on", Number(m.probe_on)},
                     {"top10_off", Number(m.probe_off)}, {"top10_recorded", Number(m.probe_plain)},
                     {"mirrored_hits", m.probe_mirrored_hits}}},
          {"median_ms", {{"off", Number(m.median_ms_off)}, {"on", Number(m.median_ms_on)}}},
          {"seconds", m.seconds}};
}

// Loads the index given, or builds one in `scratch`.
absl::StatusOr<std::unique_ptr<EmbeddedIndex>> OpenIndex(const flags::Args& args, const IndexBuildOptions& build,
                                                         const std::string& params_name, Run& run,
                                                         std::unique_ptr<ScratchDir>& scratch) {
  std::string index_dir;
  if (std::optional<std::string> v = args.Get("index")) {
    index_dir = *v;
    run.index.description = absl::StrCat("loaded from ", *v);
  } else {
    absl::StatusOr<std::unique_ptr<ScratchDir>> dir = ScratchDir::Create("motionsearch-eval-");
    if (!dir.ok()) return dir.status();
    scratch = *std::move(dir);
    index_dir = scratch->path();
    absl::StatusOr<IndexSource> built = BuildTemporaryIndex(run.data_dir, index_dir, build, params_name);
    if (!built.ok()) return built.status();
    run.index = *std::move(built);
  }
  return EmbeddedIndex::Load(index_dir);
}

bool Wants(const EvalFlags& flags, const std::string& method) {
  return std::find(flags.methods.begin(), flags.methods.end(), method) != flags.methods.end();
}

// The methods asked for, in the order asked, each with its precomputation time.
std::vector<std::pair<std::unique_ptr<EvalMethod>, double>> MakeMethods(const Run& run, const EmbeddedIndex& index,
                                                                        const BaselineSpace* baselines,
                                                                        double load_seconds) {
  std::vector<std::pair<std::unique_ptr<EvalMethod>, double>> out;
  for (const std::string& name : run.flags.methods) {
    const Clock::time_point start = Clock::now();
    std::unique_ptr<EvalMethod> method;
    // Ours counts loading the index as its precomputation; each baseline, the frames they share.
    double shared = run.baseline_frames_seconds;
    if (name == "ours" || name == "ours-paper") {
      method = MakeOursMethod(name, index, run.set, name == "ours" ? run.flags.match : PaperMatchParams());
      shared = load_seconds;
    } else if (name == "dtw") {
      method = MakeDtwMethod(*baselines);
    } else {
      method = MakeWindowNnMethod(*baselines);
    }
    out.emplace_back(std::move(method), Since(start) + shared);
  }
  return out;
}

}  // namespace

int RunEval(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(kSpec, argv, &exit_code);
  if (!args) return exit_code;
  const Clock::time_point run_start = Clock::now();
  if (args->Has("index") && (args->Has("params") || args->Has("features")))
    return Fail("--params and --features are for the index eval builds, not with --index", 2);
  Run run;
  absl::StatusOr<EvalFlags> flags = ParseFlags(*args);
  if (!flags.ok()) return Fail(flags.status().message(), 2);
  run.flags = *std::move(flags);
  std::optional<FeatureKind> features;
  if (std::optional<std::string> v = args->Get("features")) {
    features = FeatureKindFromName(*v);
    if (!features) return Fail(absl::StrCat("--features takes joint_angles or bone_directions (found '", *v, "')"), 2);
  }
  absl::StatusOr<std::string> data_dir = ResolveDataDir(*args);
  if (!data_dir.ok()) return Fail(data_dir.status().message());
  run.data_dir = *data_dir;

  IndexBuildOptions build;
  build.threads = run.flags.threads;
  absl::StatusOr<std::vector<RigMap>> rig_maps = ReadRigMapFiles(args->GetAll("rig-map"));
  if (!rig_maps.ok()) return Fail(rig_maps.status().message());
  build.rig_maps = *std::move(rig_maps);
  std::string params_name = "default parameters";
  if (std::optional<std::string> v = args->Get("params")) {
    absl::StatusOr<IndexParams> params = ReadIndexParamsFile(*v);
    if (!params.ok()) return Fail(params.status().message());
    build.params = *params;
    params_name = absl::StrCat("parameters of ", *v);
  }
  if (features) {
    build.params.features = *features;
    params_name = absl::StrCat(params_name, ", ", FeatureKindName(*features));
  }

  // The index lives as long as this run (a built one in a scratch folder).
  std::unique_ptr<ScratchDir> scratch;
  const Clock::time_point load_start = Clock::now();
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = OpenIndex(*args, build, params_name, run, scratch);
  if (!index.ok()) return Fail(index.status().message());
  const double load_seconds = Since(load_start) - run.index.build_seconds;
  run.library_id = (*index)->library().id();
  run.params = (*index)->library().params();
  run.flags.match = run.flags.match_overrides.Over((*index)->match_defaults());
  absl::StatusOr<EvalSet> set = MakeEvalSet(IndexedTakes(**index), run.data_dir);
  if (!set.ok()) return Fail(set.status().message());
  run.set = *std::move(set);
  for (const std::string& w : run.set.warnings) Warn(w);
  run.queries = run.flags.fast ? EveryNthQueryPerCategory(run.set, kFastQueryStride) : run.set.queries;
  run.plan.per_take = run.flags.excerpts_per_take;
  run.plan.seed = run.flags.seed;
  run.excerpts = DrawExcerpts(run.set.takes, run.plan);

  std::optional<BaselineSpace> baselines;
  if (Wants(run.flags, "dtw") || Wants(run.flags, "window-nn")) {
    const Clock::time_point start = Clock::now();
    absl::StatusOr<BaselineSpace> space =
        BaselineSpace::Build(run.set, build.rig_maps, run.params, BaselineSettings(), run.flags.threads);
    if (!space.ok()) return Fail(space.status().message());
    baselines = *std::move(space);
    run.baseline_frames = baselines->Describe();
    run.baseline_frames_seconds = Since(start);
    absl::FPrintF(stderr, "motionsearch eval: baselines' frames of %d takes in %.1f s\n", run.set.takes.size(),
                  run.baseline_frames_seconds);
  }
  const BaselineSpace* space = baselines ? &*baselines : nullptr;
  const Clock::time_point prepare_start = Clock::now();
  absl::StatusOr<std::vector<ExcerptQueries>> excerpt_queries =
      PrepareExcerptQueries(run.set, run.excerpts, **index, build.rig_maps, space, run.flags.threads);
  if (!excerpt_queries.ok()) return Fail(excerpt_queries.status().message());
  run.excerpt_prepare_seconds = Since(prepare_start);
  for (const ExcerptQueries& q : *excerpt_queries) run.file_encode_ms.push_back(1e3 * q.file_encode_seconds);

  for (auto& [method, precompute_seconds] : MakeMethods(run, **index, space, load_seconds)) {
    ProgressBar bar(true);
    absl::StatusOr<MethodRun> result =
        RunMethod(*method, run.set, run.queries, run.flags.top, *excerpt_queries, run.flags.threads,
                  [&bar](absl::string_view stage, int64_t done, int64_t total) { bar.Update(stage, done, total); });
    bar.Finish();
    if (!result.ok()) return Fail(result.status().message());
    result->precompute_seconds = precompute_seconds;
    if (method->name() == "ours") {
      absl::StatusOr<CrossRigReport> cross = RunCrossRig(*method, run.set, run.flags.top, run.flags.threads);
      if (!cross.ok()) return Fail(cross.status().message());
      run.cross_rig = *cross;
    }
    run.categories.push_back(SummarizeCategories(run.set, *result, run.flags.top));
    std::array<ExcerptFigures, kNumExcerptWays> figures;
    for (int w = 0; w < kNumExcerptWays; ++w) figures[w] = SummarizeExcerpts(result->excerpts[w]);
    run.excerpt_figures.push_back(figures);
    run.methods.push_back(*std::move(result));
  }
  if (!run.flags.rerig.empty()) {
    const Clock::time_point start = Clock::now();
    const std::vector<int> cmu31 = Cmu31Takes(run.set);
    for (size_t i = 0; i < cmu31.size(); i += run.flags.fast ? kFastQueryStride : 1) run.rerig_takes.push_back(cmu31[i]);
    ProgressBar bar(true);
    absl::StatusOr<std::vector<RerigVariantRun>> rerig =
        RunRerigEval(run.set, run.rerig_takes, **index, build.rig_maps, run.flags.rerig, run.flags.match,
                     run.flags.threads, [&bar](int64_t done, int64_t total) { bar.Update("cross-rig", done, total); });
    bar.Finish();
    if (!rerig.ok()) return Fail(rerig.status().message());
    run.rerig = *std::move(rerig);
    run.rerig_seconds = Since(start);
  }
  if (Wants(run.flags, "ours") && !args->Has("no-mirror-section")) {
    absl::FPrintF(stderr, "motionsearch eval: mirror section, %d queries\n", run.queries.size());
    absl::StatusOr<MirrorEvalResult> mirror = RunMirrorEval(**index, run.set, run.queries, build.rig_maps,
                                                            run.flags.match, run.flags.top, run.flags.threads);
    if (!mirror.ok()) return Fail(mirror.status().message());
    run.mirror = *std::move(mirror);
  }
  run.total_seconds = Since(run_start);
  if (run.flags.json) {
    std::cout << ReportJson(run).dump(2) << "\n";
  } else {
    PrintHeader(run);
    PrintHeadline(run);
    PrintCategories(run);
    PrintExcerpts(run);
    PrintCrossRig(run);
    PrintRerig(run);
    PrintLatency(run);
    PrintMirror(run);
  }
  return 0;
}

}  // namespace motionsearch::cli
