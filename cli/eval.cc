// motionsearch eval: the accuracy experiment (DESIGN.md section 7, the
// paper's section 5.2). Every CMU31 take of subset_5class.tsv is a query
// against an index of all takes of the data folder, its own take left out,
// by our method and by the two baselines of common/eval/baselines.h; the
// report gives per category the true-positive ratio of the top N, mean
// average precision, and each method's query latency.
#include <stdlib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "cli/args.h"
#include "cli/match_flags.h"
#include "cli/progress.h"
#include "cli/verbs.h"
#include "common/eval/baselines.h"
#include "common/eval/metrics.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "common/library/segment_vectors.h"
#include "common/search/searcher.h"
#include "common/util/parallel.h"

namespace motionsearch::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const VerbSpec kSpec = WithMatchFlags({
    "eval",
    "[--data DIR] [--index DIR | --params FILE] [--rig-map MAP]... [--top N] [--threads T]\n"
    "  [--methods ours,dtw,window-nn] [--json]",
    "The accuracy experiment (DESIGN.md section 7, the paper's section 5.2). Every take of\n"
    "subset_5class.tsv on the CMU31 skeleton queries the index of all takes of the data folder\n"
    "(*.bvh there and in iclone_cc/), its own take left out. Per category: the true-positive ratio\n"
    "of the top N = min(--top, category size - 1) and the mean average precision over the whole\n"
    "ranking, for our method and two baselines over joint angles (DTW; nearest neighbours over 1 s\n"
    "windows), with each method's query latency. Without --index an index is built in a temporary\n"
    "folder. The index also fixes the takes every method searches and the canonical rate the\n"
    "baselines start from. Takes whose rig cannot be mapped are left out with a warning (the iClone\n"
    "takes need --rig-map rigs/iclone_cc.rigmap).",
    {{"data", "DIR", "the CMU data folder (default: $MS_CMU_DATA, else ../shared/data/cmu)"},
     {"index", "DIR", "evaluate this index instead of building one"},
     {"params", "FILE", "parameters of the index to build (docs/calibration.md); defaults otherwise"},
     {"rig-map", "MAP", "a rig map file for other rigs (docs/rig-map.md); repeatable"},
     {"top", "N", "N of the true-positive ratio, capped at category size - 1 (default 20)"},
     {"threads", "T", "worker threads (default: all cores)"},
     {"methods", "LIST", "comma-separated subset of ours, dtw, window-nn (default all)"},
     {"json", "", "print the results as JSON"}}});

// The baselines' settings (DESIGN.md section 7).
constexpr double kBaselineFps = 10;
constexpr double kBaselineVarianceKept = 0.95;
constexpr int kBaselineMaxDims = 24;  // Forbes & Fiume compare poses in a PCA space of about this size
constexpr double kDtwBand = 0.2;
constexpr double kWindowSeconds = 1.0;
constexpr double kHopSeconds = 0.5;
const std::vector<std::string> kMethods = {"ours", "dtw", "window-nn"};
const std::vector<std::string> kCategories = {"walk", "run", "jump", "kick", "basketball"};

int Fail(absl::string_view message, int code = 1) {
  absl::FPrintF(stderr, "motionsearch eval: %s\n", message);
  return code;
}

void Warn(absl::string_view message) { absl::FPrintF(stderr, "motionsearch eval: warning: %s\n", message); }

double Since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

absl::StatusOr<std::string> ResolveDataDir(const Args& args) {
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
  return absl::NotFoundError(absl::StrCat("no data folder: $MS_CMU_DATA is not set and ../shared/data/cmu (from ",
                                          fs::current_path(ec).string(), ") does not exist; pass --data DIR"));
}

// A tab-separated table with a header line: one map from column to value per row.
using TsvRow = std::map<std::string, std::string>;
absl::StatusOr<std::vector<TsvRow>> ReadTsv(const std::string& path, const std::vector<std::string>& required) {
  absl::StatusOr<std::string> text = ReadFileToString(path, int64_t{1} << 24);
  if (!text.ok()) return text.status();
  std::vector<std::string> lines = absl::StrSplit(*text, '\n', absl::SkipWhitespace());
  if (lines.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": empty"));
  for (std::string& line : lines) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
  }
  const std::vector<std::string> header = absl::StrSplit(lines[0], '\t');
  for (const std::string& column : required) {
    if (std::find(header.begin(), header.end(), column) == header.end()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": no column '", column, "'"));
    }
  }
  std::vector<TsvRow> rows;
  for (size_t i = 1; i < lines.size(); ++i) {
    const std::vector<std::string> cells = absl::StrSplit(lines[i], '\t');
    if (cells.size() != header.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ":", i + 1, ": ", cells.size(), " columns, the header has ", header.size()));
    }
    TsvRow row;
    for (size_t c = 0; c < header.size(); ++c) row[header[c]] = cells[c];
    rows.push_back(std::move(row));
  }
  return rows;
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

// A fresh folder under $TMPDIR (or /tmp), removed with its contents on destruction.
class ScratchDir {
 public:
  static absl::StatusOr<std::unique_ptr<ScratchDir>> Create() {
    const char* tmp = getenv("TMPDIR");
    std::string pattern = std::string(tmp != nullptr && *tmp ? tmp : "/tmp") + "/motionsearch-eval-XXXXXX";
    if (mkdtemp(pattern.data()) == nullptr) {
      return absl::InternalError(absl::StrCat("cannot create a temporary folder ", pattern));
    }
    return std::unique_ptr<ScratchDir>(new ScratchDir(pattern));
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }

 private:
  explicit ScratchDir(std::string path) : path_(std::move(path)) {}
  std::string path_;
};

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

// A take of the experiment.
struct Take {
  std::string id;        // in the index
  std::string path;      // the file the baselines load
  std::string category;  // from manifest.tsv; "" for a take it does not list
};

struct Experiment {
  std::vector<Take> takes;                   // every take of the index, in id order
  std::vector<int> queries;                  // indices into takes
  std::map<std::string, int> category_size;  // indexed takes per category
  int top = 20;
};

// The manifest file naming `source_path`: the longest manifest path that is
// a suffix of it, so that iclone_cc/06_01.bvh is told from a 06_01.bvh at the top.
const TsvRow* ManifestRowFor(const std::string& source_path, const std::vector<TsvRow>& manifest) {
  const std::string path = "/" + fs::path(source_path).lexically_normal().generic_string();
  const TsvRow* best = nullptr;
  size_t best_size = 0;
  for (const TsvRow& row : manifest) {
    const std::string file = "/" + row.at("file");
    if (file.size() > best_size && absl::EndsWith(path, file)) {
      best = &row;
      best_size = file.size();
    }
  }
  return best;
}

// The index's takes, by id (each shard holds its own sorted by id).
std::vector<MotionInfo> IndexedTakes(const EmbeddedIndex& index) {
  std::vector<MotionInfo> takes;
  for (const auto& shard : index.shards()) {
    for (const EncodedMotion& m : shard->shard().motions) takes.push_back(m.info);
  }
  std::sort(takes.begin(), takes.end(), [](const MotionInfo& a, const MotionInfo& b) { return a.id < b.id; });
  return takes;
}

absl::StatusOr<Experiment> MakeExperiment(const EmbeddedIndex& index, const std::string& data_dir, int top) {
  absl::StatusOr<std::vector<TsvRow>> manifest =
      ReadTsv((fs::path(data_dir) / "manifest.tsv").string(), {"file", "category"});
  if (!manifest.ok()) return manifest.status();
  absl::StatusOr<std::vector<TsvRow>> subset =
      ReadTsv((fs::path(data_dir) / "subset_5class.tsv").string(), {"file", "skeleton"});
  if (!subset.ok()) return subset.status();

  Experiment ex;
  ex.top = top;
  std::map<std::string, int> by_file;  // manifest file -> take
  for (const MotionInfo& info : IndexedTakes(index)) {
    Take take{info.id, info.source_path, ""};
    if (const TsvRow* row = ManifestRowFor(info.source_path, *manifest)) {
      // Load from the data folder, wherever a prebuilt index was built from.
      take.path = (fs::path(data_dir) / row->at("file")).string();
      take.category = row->at("category");
      by_file[row->at("file")] = static_cast<int>(ex.takes.size());
      ++ex.category_size[take.category];
    } else {
      Warn(absl::StrCat(info.source_path, " is not in manifest.tsv: it counts as a miss for every query"));
    }
    ex.takes.push_back(std::move(take));
  }
  for (const TsvRow& row : *subset) {
    if (row.at("skeleton") != "CMU31") continue;
    const auto it = by_file.find(row.at("file"));
    if (it == by_file.end()) {
      Warn(absl::StrCat(row.at("file"), " of subset_5class.tsv is not in the index: not queried"));
    } else if (ex.category_size[ex.takes[it->second].category] < 2) {
      Warn(absl::StrCat(row.at("file"), ": no other take of its category is indexed: not queried"));
    } else {
      ex.queries.push_back(it->second);
    }
  }
  if (ex.queries.empty()) return absl::NotFoundError("no CMU31 take of subset_5class.tsv is in the index");
  return ex;
}

// Every take's joint angles at the library's canonical rate, sampled to the
// baselines' rate (rows = frames, all 243 columns).
absl::StatusOr<std::vector<Eigen::MatrixXf>> BaselineFrames(const Experiment& ex, const std::vector<RigMap>& rig_maps,
                                                            const IndexParams& params, int threads) {
  std::vector<Eigen::MatrixXf> frames(ex.takes.size());
  std::vector<absl::Status> status(ex.takes.size());
  ParallelFor(static_cast<int64_t>(ex.takes.size()), threads, [&](int64_t i) {
    absl::StatusOr<Motion> motion = LoadMotion(ex.takes[i].path);
    if (!motion.ok()) {
      status[i] = motion.status();
      return;
    }
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, rig_maps);
    if (!rig.ok()) {
      status[i] = absl::InvalidArgumentError(absl::StrCat(ex.takes[i].path, ": ", rig.status().message()));
      return;
    }
    frames[i] = SampleFrames(CanonicalFeatures(*motion, *rig, params), params.canonical_fps, kBaselineFps);
  });
  for (const absl::Status& s : status) {
    if (!s.ok()) {
      return absl::Status(s.code(), absl::StrCat("a take of the index cannot be loaded for the baselines (pass the "
                                                 "--rig-map the index was built with): ",
                                                 s.message()));
    }
  }
  return frames;
}

// One query's ranking (take indices, best first, the query left out) and
// the wall time of the method's search call that produced it.
struct Ranked {
  std::vector<int> order;
  double seconds = 0;
};
using RankFn = std::function<Ranked(int query)>;

struct QueryResult {
  int take = 0;
  int n = 0;  // N of the TP ratio
  double tp = 0, ap = 0, seconds = 0;
  std::vector<int> top;  // the first N results
};

struct MethodResult {
  std::string name;
  std::string settings;  // what the method is, in one line
  std::string timed;     // what the latency covers
  double precompute_seconds = 0;
  std::vector<QueryResult> queries;  // in Experiment::queries order
};

QueryResult Score(const Experiment& ex, int query, Ranked ranked) {
  const std::string& category = ex.takes[query].category;
  std::vector<bool> relevance;
  relevance.reserve(ranked.order.size());
  for (int t : ranked.order) relevance.push_back(ex.takes[t].category == category);
  const int relevant = ex.category_size.at(category) - 1;  // the query's own take is left out
  QueryResult r;
  r.take = query;
  r.n = std::min(ex.top, relevant);
  r.tp = TruePositiveRatio(relevance, r.n);
  r.ap = AveragePrecision(relevance, relevant);
  r.seconds = ranked.seconds;
  r.top.assign(ranked.order.begin(), ranked.order.begin() + std::min<size_t>(r.n, ranked.order.size()));
  return r;
}

// Runs every query on `threads` threads. Each query's result depends only on
// the query, so the figures do not depend on the thread count.
std::vector<QueryResult> RunQueries(const std::string& name, const RankFn& rank, const Experiment& ex, int threads) {
  std::vector<QueryResult> out(ex.queries.size());
  ProgressBar bar(true);
  std::mutex mu;
  int64_t done = 0;
  ParallelFor(static_cast<int64_t>(ex.queries.size()), threads, [&](int64_t i) {
    out[i] = Score(ex, ex.queries[i], rank(ex.queries[i]));
    std::lock_guard<std::mutex> lock(mu);
    bar.Update(name, ++done, static_cast<int64_t>(ex.queries.size()));
  });
  bar.Finish();
  return out;
}

absl::StatusOr<MethodResult> RunOurs(const EmbeddedIndex& index, const Experiment& ex, int threads,
                                     const MatchParams& match) {
  MethodResult m{"ours", "", "", 0, {}};
  m.settings = absl::StrFormat("the index's pattern lists; MaxTolerance %g, MinConNum %d, alpha %g",
                               match.max_tolerance, match.min_con_num, match.alpha);
  m.timed = absl::StrFormat("EmbeddedIndex::Search over all %d takes, ranked", ex.takes.size());
  absl::flat_hash_map<std::string, int> take_of;
  for (size_t t = 0; t < ex.takes.size(); ++t) take_of[ex.takes[t].id] = static_cast<int>(t);
  // The stored takes' own lists, as `motionsearch query --motion ID` uses them.
  absl::flat_hash_map<int, EncodedQuery> queries;
  for (int q : ex.queries) {
    absl::StatusOr<EncodedQuery> query = QueryFromEncoded(*index.FindMotion(ex.takes[q].id), std::nullopt);
    if (!query.ok()) return query.status();
    queries[q] = *std::move(query);
  }
  const RankFn rank = [&](int q) {
    SearchOptions options;
    options.top_n = static_cast<int>(ex.takes.size());  // the whole ranking, for average precision
    options.exclude_ids = {ex.takes[q].id};
    options.match = match;
    Ranked r;
    const Clock::time_point start = Clock::now();
    const std::vector<SearchHit> hits = index.Search(queries.at(q), options);
    r.seconds = Since(start);
    for (const SearchHit& h : hits) r.order.push_back(take_of.at(h.motion_id));
    return r;
  };
  m.queries = RunQueries(m.name, rank, ex, threads);
  return m;
}

// Ranks the takes by a baseline's distances to take q, timing the call.
template <typename Baseline>
RankFn RankByBaseline(const Baseline& baseline, const ProjectedTakes& frames) {
  return [&baseline, &frames](int q) {
    Ranked r;
    const Clock::time_point start = Clock::now();
    r.order = RankByDistance(baseline.Distances(frames.takes[q]), q);
    r.seconds = Since(start);
    return r;
  };
}

MethodResult RunDtw(const ProjectedTakes& frames, const Experiment& ex, int threads) {
  MethodResult m{"dtw", "", "", 0, {}};
  m.settings = absl::StrFormat(
      "DTW of whole takes, Sakoe-Chiba band %g%% of the longer take + the length difference, "
      "Euclidean frame cost, path cost / path length",
      100 * kDtwBand);
  m.timed = absl::StrFormat("DTW to all %d takes, ranked", ex.takes.size());
  const Clock::time_point start = Clock::now();
  const DtwBaseline dtw(frames.takes, kDtwBand);
  m.precompute_seconds = Since(start);
  m.queries = RunQueries(m.name, RankByBaseline(dtw, frames), ex, threads);
  return m;
}

MethodResult RunWindowNn(const ProjectedTakes& frames, const Experiment& ex, int threads) {
  const int window = static_cast<int>(std::lround(kWindowSeconds * kBaselineFps));
  const int hop = static_cast<int>(std::lround(kHopSeconds * kBaselineFps));
  MethodResult m{"window-nn", "", "", 0, {}};
  const Clock::time_point start = Clock::now();
  const WindowNnBaseline nn(frames.takes, window, hop);
  m.precompute_seconds = Since(start);
  m.settings = absl::StrFormat(
      "windows of %g s (%d frames) every %g s, flattened to %d dims; distance = mean over the query's "
      "windows of the distance to the take's nearest window",
      kWindowSeconds, window, kHopSeconds, window * frames.pca.output_dims());
  m.timed = absl::StrFormat("windowing the query, exact distances to all %d windows of %d takes, ranked",
                            nn.num_windows(), ex.takes.size());
  m.queries = RunQueries(m.name, RankByBaseline(nn, frames), ex, threads);
  return m;
}

// Mean figures of a group of queries.
struct Summary {
  int queries = 0;
  double tp = 0, map = 0;
};

Summary Summarize(const std::vector<const QueryResult*>& results) {
  std::vector<double> tp, ap;
  for (const QueryResult* r : results) {
    tp.push_back(r->tp);
    ap.push_back(r->ap);
  }
  return {static_cast<int>(results.size()), Mean(tp), Mean(ap)};
}

// The five categories in the paper's order, then any other that has queries.
std::vector<std::string> ReportCategories(const Experiment& ex) {
  std::vector<std::string> out = kCategories;
  std::set<std::string> others;
  for (int q : ex.queries) {
    if (std::find(out.begin(), out.end(), ex.takes[q].category) == out.end()) others.insert(ex.takes[q].category);
  }
  out.insert(out.end(), others.begin(), others.end());
  return out;
}

struct MethodReport {
  std::vector<std::pair<std::string, Summary>> categories;
  Summary mean_of_categories;  // queries = categories with queries
  Summary mean_of_queries;
  double median_ms = 0, p99_ms = 0;
};

MethodReport Report(const MethodResult& m, const Experiment& ex) {
  MethodReport r;
  std::vector<double> tp, map, ms;
  std::vector<const QueryResult*> all;
  for (const std::string& c : ReportCategories(ex)) {
    std::vector<const QueryResult*> in;
    for (const QueryResult& q : m.queries) {
      if (ex.takes[q.take].category == c) in.push_back(&q);
    }
    const Summary s = Summarize(in);
    r.categories.push_back({c, s});
    if (s.queries == 0) continue;
    tp.push_back(s.tp);
    map.push_back(s.map);
  }
  for (const QueryResult& q : m.queries) {
    all.push_back(&q);
    ms.push_back(1e3 * q.seconds);
  }
  r.mean_of_categories = {static_cast<int>(tp.size()), Mean(tp), Mean(map)};
  r.mean_of_queries = Summarize(all);
  r.median_ms = Percentile(ms, 50);
  r.p99_ms = Percentile(ms, 99);
  return r;
}

std::string Levels(const std::array<double, 5>& per_level) {
  return absl::StrFormat("%g/%g/%g/%g", per_level[1], per_level[2], per_level[3], per_level[4]);
}

std::string OursParams(const IndexParams& p) {
  return absl::StrFormat(
      "canonical fps %g; segment thresholds R (levels 1-4) %s; cluster max error (deg, levels 1-4) %s;\n"
      "  frame PCA %g%% variance / %d dims; segment PCA %g%% / %d dims",
      p.canonical_fps, Levels(p.segment_threshold), Levels(p.cluster_max_error), 100 * p.frame_variance_kept,
      p.frame_max_dims, 100 * p.segment_variance_kept, p.segment_max_dims);
}

std::string BaselineFramesText(const ProjectedTakes& frames, const IndexParams& p) {
  return absl::StrFormat(
      "joint angles (%d columns) at the canonical %g fps, sampled to %g fps, one PCA of all takes' frames "
      "(%g%% variance, at most %d dims) -> %d dims",
      kFeatureColumns, p.canonical_fps, kBaselineFps, 100 * kBaselineVarianceKept, kBaselineMaxDims,
      frames.pca.output_dims());
}

struct Run {
  std::string data_dir;
  IndexSource index;
  std::string library_id;
  IndexParams params;
  std::string baseline_frames;  // empty when no baseline ran
  double baseline_frames_seconds = 0;
  int threads = 1;
  Experiment ex;
  std::vector<MethodResult> methods;
};

std::string Figure(double v) { return std::isnan(v) ? "-" : absl::StrFormat("%.3f", v); }

void PrintReport(const Run& run) {
  const Experiment& ex = run.ex;
  absl::PrintF("motionsearch eval: %d queries (CMU31 takes of subset_5class.tsv) against %d takes of %s\n",
               ex.queries.size(), ex.takes.size(), run.data_dir);
  absl::PrintF("N = min(%d, category size - 1); the query's own take left out; threads %d\n\n", ex.top, run.threads);
  absl::PrintF("index: %s", run.index.description);
  if (run.index.build_seconds > 0) absl::PrintF(", built in %.1f s", run.index.build_seconds);
  absl::PrintF("; library %s\n", run.library_id);
  if (!run.index.left_out.empty()) {
    absl::PrintF("  %d takes left out, that could not be indexed (the warnings on stderr say why)\n",
                 run.index.left_out.size());
  }
  absl::PrintF("  %s\n", OursParams(run.params));
  if (!run.baseline_frames.empty()) {
    absl::PrintF("baselines' frames: %s (%.1f s)\n", run.baseline_frames, run.baseline_frames_seconds);
  }
  for (const MethodResult& m : run.methods) absl::PrintF("%-10s %s\n", m.name, m.settings);

  absl::PrintF("\n%-10s %-20s %7s %6s %4s %7s %7s\n", "method", "category", "queries", "takes", "N", "TP@N", "mAP");
  std::vector<MethodReport> reports;
  for (const MethodResult& m : run.methods) {
    const MethodReport r = Report(m, ex);
    for (const auto& [category, s] : r.categories) {
      const int size = ex.category_size.count(category) ? ex.category_size.at(category) : 0;
      // A category without queries (none of its CMU31 takes indexed) shows dashes, not NaN.
      absl::PrintF("%-10s %-20s %7d %6d %4d %7s %7s\n", m.name, category, s.queries, size,
                   std::min(ex.top, std::max(0, size - 1)), Figure(s.tp), Figure(s.map));
    }
    absl::PrintF("%-10s %-20s %7d %6s %4s %7.3f %7.3f\n", m.name, "mean of categories", r.mean_of_categories.queries,
                 "", "", r.mean_of_categories.tp, r.mean_of_categories.map);
    absl::PrintF("%-10s %-20s %7d %6s %4s %7.3f %7.3f\n\n", m.name, "mean of queries", r.mean_of_queries.queries, "",
                 "", r.mean_of_queries.tp, r.mean_of_queries.map);
    reports.push_back(r);
  }
  absl::PrintF(
      "latency per query (ms): wall time of the method's search call, %d queries at a time, after the\n"
      "precomputation (not timed: loading the index, encoding the query; features, PCA and windows)\n",
      run.threads);
  for (size_t i = 0; i < run.methods.size(); ++i) {
    const MethodResult& m = run.methods[i];
    absl::PrintF("  %-10s median %9.3f  p99 %9.3f   %s; precomputed in %.2f s\n", m.name, reports[i].median_ms,
                 reports[i].p99_ms, m.timed, m.precompute_seconds);
  }
}

nlohmann::json SummaryJson(const Summary& s) { return {{"queries", s.queries}, {"tp", s.tp}, {"map", s.map}}; }

nlohmann::json ReportJson(const Run& run) {
  const Experiment& ex = run.ex;
  nlohmann::json methods = nlohmann::json::object();
  for (const MethodResult& m : run.methods) {
    const MethodReport r = Report(m, ex);
    nlohmann::json categories = nlohmann::json::array();
    for (const auto& [category, s] : r.categories) {
      nlohmann::json c = SummaryJson(s);
      c["category"] = category;
      c["takes"] = ex.category_size.count(category) ? ex.category_size.at(category) : 0;
      categories.push_back(c);
    }
    nlohmann::json queries = nlohmann::json::array();
    for (const QueryResult& q : m.queries) {
      std::vector<std::string> top;
      for (int t : q.top) top.push_back(ex.takes[t].id);
      queries.push_back({{"motion_id", ex.takes[q.take].id},
                         {"category", ex.takes[q.take].category},
                         {"n", q.n},
                         {"tp", q.tp},
                         {"ap", q.ap},
                         {"ms", 1e3 * q.seconds},
                         {"top", top}});
    }
    methods[m.name] = {{"settings", m.settings},
                       {"categories", categories},
                       {"mean_of_categories", SummaryJson(r.mean_of_categories)},
                       {"mean_of_queries", SummaryJson(r.mean_of_queries)},
                       {"latency_ms", {{"median", r.median_ms}, {"p99", r.p99_ms}, {"timed", m.timed}}},
                       {"precompute_seconds", m.precompute_seconds},
                       {"queries", queries}};
  }
  return {{"data", run.data_dir},
          {"index",
           {{"source", run.index.description},
            {"build_seconds", run.index.build_seconds},
            {"left_out", run.index.left_out},
            {"library_id", run.library_id}}},
          {"params", nlohmann::json::parse(IndexParamsToJson(run.params))},
          {"baseline_frames", run.baseline_frames},
          {"top", ex.top},
          {"threads", run.threads},
          {"takes", ex.takes.size()},
          {"queries", ex.queries.size()},
          {"methods", methods}};
}

absl::StatusOr<std::vector<std::string>> ParseMethods(const std::optional<std::string>& text) {
  if (!text) return kMethods;
  std::vector<std::string> out;
  for (absl::string_view m : absl::StrSplit(*text, ',', absl::SkipEmpty())) {
    if (std::find(kMethods.begin(), kMethods.end(), m) == kMethods.end()) {
      return absl::InvalidArgumentError(absl::StrCat("--methods: unknown method '", m, "' (ours, dtw, window-nn)"));
    }
    if (std::find(out.begin(), out.end(), m) == out.end()) out.push_back(std::string(m));
  }
  if (out.empty()) return absl::InvalidArgumentError("--methods names no method");
  return out;
}

// The baselines' precomputation: every take's frames, projected by one PCA.
absl::StatusOr<ProjectedTakes> PrepareBaselines(Run& run, const std::vector<RigMap>& rig_maps) {
  const Clock::time_point start = Clock::now();
  absl::StatusOr<std::vector<Eigen::MatrixXf>> frames = BaselineFrames(run.ex, rig_maps, run.params, run.threads);
  if (!frames.ok()) return frames.status();
  ProjectedTakes projected = ProjectTakes(*frames, kBaselineVarianceKept, kBaselineMaxDims);
  run.baseline_frames = BaselineFramesText(projected, run.params);
  run.baseline_frames_seconds = Since(start);
  absl::FPrintF(stderr, "motionsearch eval: baselines' frames of %d takes in %.1f s\n", run.ex.takes.size(),
                run.baseline_frames_seconds);
  return projected;
}

}  // namespace

int RunEval(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<Args> args = ParseOrExit(kSpec, argv, &exit_code);
  if (!args) return exit_code;
  if (args->Has("index") && args->Has("params"))
    return Fail("--params is for the index eval builds, not with --index", 2);
  Run run;
  run.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  if (std::optional<std::string> v = args->Get("threads");
      v && (!absl::SimpleAtoi(*v, &run.threads) || run.threads < 1 || run.threads > 256)) {
    return Fail("--threads takes a whole number from 1 to 256", 2);
  }
  int top = 20;
  if (std::optional<std::string> v = args->Get("top"); v && (!absl::SimpleAtoi(*v, &top) || top < 1 || top > 100000)) {
    return Fail("--top takes a whole number from 1 to 100000", 2);
  }
  absl::StatusOr<std::vector<std::string>> methods = ParseMethods(args->Get("methods"));
  if (!methods.ok()) return Fail(methods.status().message(), 2);
  absl::StatusOr<std::string> data_dir = ResolveDataDir(*args);
  if (!data_dir.ok()) return Fail(data_dir.status().message());
  run.data_dir = *data_dir;

  IndexBuildOptions build;
  build.threads = run.threads;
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

  // The index: given, or built in a scratch folder that lives as long as this run.
  std::unique_ptr<ScratchDir> scratch;
  std::string index_dir;
  if (std::optional<std::string> v = args->Get("index")) {
    index_dir = *v;
    run.index.description = absl::StrCat("loaded from ", *v);
  } else {
    absl::StatusOr<std::unique_ptr<ScratchDir>> dir = ScratchDir::Create();
    if (!dir.ok()) return Fail(dir.status().message());
    scratch = *std::move(dir);
    index_dir = scratch->path();
    absl::StatusOr<IndexSource> built = BuildTemporaryIndex(run.data_dir, index_dir, build, params_name);
    if (!built.ok()) return Fail(built.status().message());
    run.index = *std::move(built);
  }
  const Clock::time_point load_start = Clock::now();
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(index_dir);
  if (!index.ok()) return Fail(index.status().message());
  const double load_seconds = Since(load_start);
  run.library_id = (*index)->library().id();
  run.params = (*index)->library().params();
  absl::StatusOr<MatchOverrides> overrides = ParseMatchFlags(*args);
  if (!overrides.ok()) return Fail(overrides.status().message(), 2);
  const MatchParams match = overrides->Over((*index)->match_defaults());
  absl::StatusOr<Experiment> ex = MakeExperiment(**index, run.data_dir, top);
  if (!ex.ok()) return Fail(ex.status().message());
  run.ex = *std::move(ex);

  const auto wants = [&](const std::string& m) {
    return std::find(methods->begin(), methods->end(), m) != methods->end();
  };
  std::optional<ProjectedTakes> frames;
  if (wants("dtw") || wants("window-nn")) {
    absl::StatusOr<ProjectedTakes> f = PrepareBaselines(run, build.rig_maps);
    if (!f.ok()) return Fail(f.status().message());
    frames = *std::move(f);
  }
  for (const std::string& m : *methods) {
    if (m == "ours") {
      absl::StatusOr<MethodResult> ours = RunOurs(**index, run.ex, run.threads, match);
      if (!ours.ok()) return Fail(ours.status().message());
      ours->precompute_seconds = load_seconds;
      run.methods.push_back(*std::move(ours));
    }
    if (m == "dtw") run.methods.push_back(RunDtw(*frames, run.ex, run.threads));
    if (m == "window-nn") run.methods.push_back(RunWindowNn(*frames, run.ex, run.threads));
    // The baselines share the frames and PCA; each counts their time as its own precomputation.
    if (m != "ours") run.methods.back().precompute_seconds += run.baseline_frames_seconds;
  }
  if (args->Has("json")) {
    std::cout << ReportJson(run).dump(2) << "\n";
  } else {
    PrintReport(run);
  }
  return 0;
}

}  // namespace motionsearch::cli
