// The cost of one machine's index at a given size (docs/scale.md): a set
// grown from real takes, generated in memory exactly as motionsearch-grow
// would write it (GrownTakeSource), streamed into the index builder with
// nothing written but the index; then query latency on one core.
//
//   build/bench/scale_bench --frames 17700000 --data ../shared/data/cmu --out DIR
//       [--seed S] [--threads T] [--shards N] [--queries N] [--rounds R]
//       [--library-sample-frames N] [--rig-map MAP]... [--bvh-round-trip]
//
// It prints the set (frames, takes), the build's stages in seconds (sample
// import, library, encode incl. streaming every other take, write), the
// build's peak resident memory (getrusage ru_maxrss, before the index is
// loaded for queries), the index's bytes, and the median and p90 latency of
// --queries queries (the first 10 s of stored takes spread over the ids,
// searched as a query by id is) with the pattern stage alone and refined.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/body/rig_map.h"
#include "common/index/index_builder.h"
#include "common/search/searcher.h"
#include "common/util/flags.h"
#include "tools/grow/grow_set.h"
#include "tools/grow/grown_take_source.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr flags::Failure Fail{"scale_bench"};
constexpr int kTopN = 10;

const flags::VerbSpec kSpec = {
    "scale_bench",
    "--frames N --data DIR... --out DIR [--seed S] [--threads T] [--shards N] [--queries N] [--rounds R] "
    "[--library-sample-frames N] [--rig-map MAP]... [--bvh-round-trip]",
    "Grows a benchmark set of N frames from the BVH takes under --data in memory (the takes motionsearch-grow "
    "would write with the same seed), builds an index of it in --out with nothing else written, and prints the "
    "build's time per stage, its peak memory, the index's size and the query latency on one core "
    "(docs/scale.md).",
    {{"frames", "N", "the set's frame budget at the takes' own rates (motionsearch-grow --frames)"},
     {"data", "DIR", "BVH takes (files or folders) to grow from; repeatable"},
     {"out", "DIR", "the index folder to write (an index there is replaced)"},
     {"seed", "S", "the grown set's seed (default 1, as motionsearch-grow's)"},
     {"threads", "T", "build threads (default 2)"},
     {"shards", "N", "shard files (default 1: the query figures are one shard on one core)"},
     {"queries", "N", "queries to time (default 50)"},
     {"rounds", "R", "times each query is run; its median counts (default 3)"},
     {"library-sample-frames", "N", "the library's sample budget in canonical frames (IndexParams default)"},
     {"rig-map", "MAP", "a rig map file for takes no built-in map fits (docs/rig-map.md); repeatable"},
     {"bvh-round-trip", "", "read each variant back from BVH text, as from the files grow writes"}}};

double Seconds(Clock::time_point since) { return std::chrono::duration<double>(Clock::now() - since).count(); }

double PeakRssMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;  // kilobytes on Linux
}

int64_t FolderBytes(const std::string& dir) {
  int64_t bytes = 0;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_regular_file(ec)) bytes += static_cast<int64_t>(entry.file_size(ec));
  }
  return bytes;
}

absl::StatusOr<int64_t> IntFlag(const flags::Args& args, const std::string& name, int64_t fallback, int64_t lo,
                                int64_t hi) {
  std::optional<std::string> text = args.Get(name);
  if (!text) return fallback;
  int64_t value = 0;
  if (!absl::SimpleAtoi(*text, &value) || value < lo || value > hi) {
    return absl::InvalidArgumentError(absl::StrCat("--", name, " must be an integer from ", lo, " to ", hi,
                                                   " (found '", *text, "')"));
  }
  return value;
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const size_t at = std::min(values.size() - 1, static_cast<size_t>(p * (values.size() - 1) + 0.5));
  return values[at];
}

// Per query (the first 10 s of `count` stored takes of 10 s or more, spread
// over the sorted ids), the median over `rounds` runs of one Search, in ms.
absl::StatusOr<std::vector<double>> TimeQueries(const EmbeddedIndex& index, int count, int rounds, bool refine) {
  std::vector<const EncodedMotion*> long_takes;
  for (const auto& shard : index.shards()) {
    for (const EncodedMotion& m : shard->shard().motions) {
      if (m.info.num_frames >= 10 * m.info.fps) long_takes.push_back(&m);
    }
  }
  if (long_takes.empty()) return absl::FailedPreconditionError("no take of 10 s or more to make a query of");
  std::sort(long_takes.begin(), long_takes.end(),
            [](const EncodedMotion* a, const EncodedMotion* b) { return a->info.id < b->info.id; });
  count = std::min<int>(count, static_cast<int>(long_takes.size()));
  std::vector<double> per_query;
  for (int i = 0; i < count; ++i) {
    const EncodedMotion& m = *long_takes[static_cast<size_t>(i) * long_takes.size() / count];
    const FrameRange frames{0, static_cast<int>(10 * m.info.fps)};
    absl::StatusOr<EncodedQuery> query = QueryFromEncoded(m, frames);
    if (!query.ok()) return query.status();
    SearchOptions options;
    options.top_n = kTopN;
    options.match = index.match_defaults();
    options.match.mirror = false;
    options.refine = refine;
    options.exclude_regions.push_back(OwnRegion(m.info.id, frames));
    std::vector<double> runs;
    for (int r = 0; r < rounds; ++r) {
      const auto start = Clock::now();
      const std::vector<SearchHit> hits = index.Search(*query, options);
      runs.push_back(Seconds(start) * 1e3);
      if (hits.empty()) return absl::InternalError(absl::StrCat("query ", m.info.id, " found nothing"));
    }
    per_query.push_back(Percentile(runs, 0.5));
  }
  return per_query;
}

int Run(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(kSpec, argv, &exit_code);
  if (!args) return exit_code;
  if (!args->Has("frames") || !args->Has("data") || !args->Has("out")) {
    return Fail("--frames, --data and --out are required (see --help)", 2);
  }
  absl::StatusOr<int64_t> frames = IntFlag(*args, "frames", 0, 1, grow::kMaxTargetFrames);
  absl::StatusOr<int64_t> seed = IntFlag(*args, "seed", 1, 0, int64_t{1} << 62);
  absl::StatusOr<int64_t> threads = IntFlag(*args, "threads", 2, 1, grow::kMaxThreads);
  absl::StatusOr<int64_t> shards = IntFlag(*args, "shards", 1, 1, 4096);
  absl::StatusOr<int64_t> queries = IntFlag(*args, "queries", 50, 1, 100000);
  absl::StatusOr<int64_t> rounds = IntFlag(*args, "rounds", 3, 1, 1000);
  absl::StatusOr<int64_t> sample =
      IntFlag(*args, "library-sample-frames", IndexParams::kDefaultLibrarySampleFrames, 100, int64_t{1} << 40);
  for (const auto* v : {&frames, &seed, &threads, &shards, &queries, &rounds, &sample}) {
    if (!v->ok()) return Fail(v->status().message(), 2);
  }
  const std::string out = *args->Get("out");
  absl::StatusOr<std::vector<RigMap>> rig_maps = ReadRigMapFiles(args->GetAll("rig-map"));
  if (!rig_maps.ok()) return Fail(rig_maps.status().message(), 2);

  auto start = Clock::now();
  absl::StatusOr<grow::GrowPlan> plan =
      grow::PlanGrowSet(args->GetAll("data"), *frames, static_cast<uint64_t>(*seed), static_cast<int>(*threads));
  if (!plan.ok()) return Fail(plan.status().message());
  const double plan_seconds = Seconds(start);
  const int sources = static_cast<int>(plan->takes.size());
  absl::PrintF("set: %d frames in %d takes grown from %d (seed %d, planned in %.1f s); %d cores, load %s\n",
               plan->frames, plan->variants.size(), sources, *seed, plan_seconds,
               std::thread::hardware_concurrency(), [] {
                 double load[3] = {0, 0, 0};
                 return getloadavg(load, 3) == 3 ? absl::StrFormat("%.2f %.2f %.2f", load[0], load[1], load[2])
                                                 : std::string("unknown");
               }());
  std::fflush(stdout);

  IndexBuildReport report;
  double build_seconds = 0;
  {
    grow::GrownSourceOptions source_options;
    source_options.virtual_dir = (fs::path(out) / "grown").string();
    source_options.bvh_round_trip = args->Has("bvh-round-trip");
    source_options.rig_maps = *std::move(rig_maps);
    const grow::GrownTakeSource takes(*std::move(plan), source_options);
    IndexBuildOptions options;
    options.params.library_sample_frames = *sample;
    options.threads = static_cast<int>(*threads);
    options.num_shards = static_cast<int>(*shards);
    start = Clock::now();
    absl::StatusOr<IndexBuildReport> built = BuildIndex(takes, out, options);
    build_seconds = Seconds(start);
    if (!built.ok()) return Fail(built.status().message());
    report = *std::move(built);
  }
  const double build_peak_mb = PeakRssMb();
  const int64_t index_bytes = FolderBytes(out);
  absl::PrintF("build: %.1f s (sample import %.1f, library %.1f, encode+stream %.1f, write %.1f); peak RSS %.0f MB\n",
               build_seconds, report.import_seconds, report.library_seconds, report.encode_seconds,
               report.write_seconds, build_peak_mb);
  absl::PrintF("library %s fitted on %d of %d takes (%d of %d canonical frames, budget %d); index %.1f MB "
               "(library %.1f MB, shards %.1f MB) in %s\n",
               report.library_id, report.sample_takes, report.motions, report.sample_frames,
               report.canonical_frames, *sample, index_bytes / 1e6, report.library_bytes / 1e6,
               report.shard_bytes / 1e6, out);
  std::fflush(stdout);

  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(out);
  if (!index.ok()) return Fail(index.status().message());
  for (bool refine : {false, true}) {
    absl::StatusOr<std::vector<double>> ms =
        TimeQueries(**index, static_cast<int>(*queries), static_cast<int>(*rounds), refine);
    if (!ms.ok()) return Fail(ms.status().message());
    absl::PrintF("query, one core, %s: median %.2f ms, p90 %.2f ms over %d queries (10 s excerpts, top %d)\n",
                 refine ? "refined" : "pattern stage", Percentile(*ms, 0.5), Percentile(*ms, 0.9), ms->size(),
                 kTopN);
  }
  absl::PrintF("row: | %.2fM | %d | %.0f s | %.2f GB | %.1f MB |\n", report.source_frames / 1e6, report.motions,
               build_seconds, build_peak_mb / 1024, index_bytes / 1e6);
  return 0;
}

}  // namespace
}  // namespace motionsearch

int main(int argc, char** argv) { return motionsearch::Run(std::vector<std::string>(argv + 1, argv + argc)); }
