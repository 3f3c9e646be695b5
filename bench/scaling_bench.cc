// Horizontal scaling, measured on one machine (docs/cluster.md, "Horizontal
// scaling"): one repository split into N shards for each N asked for, the
// same queries against each split.
//
//   build/bench/scaling_bench [--index DIR | --files DIR...] [--per-class N] [--shards 1,2,4,8,16,32]
//                             [--queries N] [--motion ID] [--rounds R] [--clients C] [--seconds S]
//                             [--probes N] [--refine]
//
// The repository: an index folder (--index), motion files indexed here into
// one shard (--files), or by default a synthetic set (--per-class per class
// at 120 fps). Every split re-partitions the same encoded motions by
// ShardOf(id, N) with the same library, so the N-shard answers must equal the
// 1-shard one. The queries are stored takes by id (their first 10 s), a
// fixed set spread over the ids (or --motion ID alone). Per N it prints:
// - shard alone: each shard's Search (what a shard process does per call)
//   timed alone on this thread, one shard after another; per query the
//   slowest shard's time, which N machines would wait for;
// - merge: MergeShardAnswers of the N shards' parts, the coordinator's merge;
// - fan-out: the round trip of a call to a real N-shard cluster on loopback
//   whose filter matches no take, so the shards score nothing;
// - projected latency on N machines: slowest shard + merge + fan-out, per query;
// - beside it, the real cluster of N shard processes on this machine: one
//   client's median latency and the throughput of --clients clients.
// It exits nonzero, before printing figures, if a merged answer differs
// from the 1-shard answer (ids and scores) or the cluster's differs from it;
// with --refine the first is counted instead ("differ"), and is 0 since the
// merge refines the global candidates (docs/refinement.md, "Across shards").
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "bench/bench_client.h"
#include "common/import/import.h"
#include "common/index/generations.h"
#include "common/index/index_builder.h"
#include "common/search/match_defaults.h"
#include "common/search/searcher.h"
#include "common/util/flags.h"
#include "common/util/scratch_dir.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;
using bench::Millis;
using bench::Percentile;
using Clock = std::chrono::steady_clock;

constexpr char kProgram[] = "scaling_bench";
constexpr flags::Failure Fail{kProgram};
constexpr int kTopN = 10;

const flags::VerbSpec kSpec = {
    "motionsearch-scaling-bench",
    "[--index DIR | --files DIR...] [--per-class N] [--shards 1,2,4,8,16,32] [--queries N] [--motion ID] "
    "[--rounds R] [--clients C] [--seconds S] [--probes N] [--refine]",
    "Splits one repository into N shards for each N and measures each shard alone, the coordinator's merge "
    "and fan-out, the projected latency on N machines, and the real N-shard cluster on this machine.",
    {{"index", "DIR", "an index folder (its takes are re-partitioned with its library)"},
     {"files", "DIR", "motion files or folders to index here (repeatable)"},
     {"per-class", "N", "synthetic takes per class at 120 fps when neither is given (default 40)"},
     {"shards", "LIST", "the shard counts, comma-separated (default 1,2,4,8,16,32)"},
     {"queries", "N", "stored takes queried by id, first 10 s each (default 20)"},
     {"motion", "ID", "query this stored take alone"},
     {"rounds", "R", "times each query is timed per shard and sent to the cluster (default 3)"},
     {"clients", "C", "concurrent clients of the throughput run (default 4)"},
     {"seconds", "S", "length of each throughput run (default 3)"},
     {"probes", "N", "fan-out probes per shard count (default 300)"},
     {"refine", "", "refine the candidates frame by frame (default: the pattern stage alone)"}}};

struct Settings {
  int per_class = 40, queries = 20, rounds = 3, clients = 4, seconds = 3, probes = 300;
  // Frame-level refinement on: a merged answer that differs from the
  // 1-shard one is counted (the "differ" column), not failed, so that a
  // regression still prints its figures.
  bool refine = false;
  std::vector<int> shard_counts = {1, 2, 4, 8, 16, 32};
};

absl::StatusOr<Settings> ParseSettings(const flags::Args& args) {
  Settings s;
  for (const auto& [flag, value] :
       {std::pair{"per-class", &s.per_class}, std::pair{"queries", &s.queries}, std::pair{"rounds", &s.rounds},
        std::pair{"clients", &s.clients}, std::pair{"seconds", &s.seconds}, std::pair{"probes", &s.probes}}) {
    if (std::optional<std::string> v = args.Get(flag); v && (!absl::SimpleAtoi(*v, value) || *value < 1)) {
      return absl::InvalidArgumentError(absl::StrCat("--", flag, " takes a whole number of at least 1, not '", *v, "'"));
    }
  }
  if (std::optional<std::string> list = args.Get("shards")) {
    s.shard_counts.clear();
    for (absl::string_view part : absl::StrSplit(*list, ',')) {
      int n = 0;
      if (!absl::SimpleAtoi(part, &n) || n < 1 || n > 256) {
        return absl::InvalidArgumentError(
            absl::StrCat("--shards: expected shard counts in [1, 256] separated by commas, found '", part, "'"));
      }
      s.shard_counts.push_back(n);
    }
  }
  // The 1-shard cluster first: its fan-out is the base of the projection.
  s.shard_counts.push_back(1);
  std::sort(s.shard_counts.begin(), s.shard_counts.end());
  s.shard_counts.erase(std::unique(s.shard_counts.begin(), s.shard_counts.end()), s.shard_counts.end());
  s.refine = args.Has("refine");
  if (args.Has("index") && args.Has("files")) return absl::InvalidArgumentError("give --index or --files, not both");
  return s;
}

// The repository as one loaded index: --index as it is, else a one-shard
// index built here from --files or a synthetic set.
absl::StatusOr<std::unique_ptr<EmbeddedIndex>> LoadRepository(const flags::Args& args, const Settings& s,
                                                              const std::string& scratch) {
  if (std::optional<std::string> dir = args.Get("index")) return EmbeddedIndex::Load(*dir);
  std::vector<std::string> inputs = args.GetAll("files");
  if (inputs.empty()) {
    synth::SetOptions set;
    set.out_dir = scratch + "/takes";
    set.per_class = s.per_class;
    set.fps = 120;
    set.seed = 3;
    if (absl::Status st = synth::WriteSyntheticSet(set).status(); !st.ok()) return st;
    inputs = {set.out_dir};
  }
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles(inputs);
  if (!files.ok()) return files.status();
  const Clock::time_point start = Clock::now();
  IndexBuildOptions options;
  options.skip_bad_files = true;
  absl::StatusOr<IndexBuildReport> report = BuildIndex(*files, scratch + "/index", options);
  if (!report.ok()) return report.status();
  absl::PrintF("built: %d takes, %d frames, library %s, in %.0f s (%d files skipped)\n", report->motions,
               report->source_frames, report->library_id, Millis(Clock::now() - start) / 1000,
               report->skipped.size());
  return EmbeddedIndex::Load(scratch + "/index");
}

struct Query {
  std::string id;
  FrameRange frames;
  EncodedQuery encoded;
  SearchOptions options;
};

// `count` stored takes spread evenly over the sorted ids (or `only`), each
// its first 10 s, searched as the coordinator searches a query by id:
// the index's match defaults without mirror, its own frames left out.
absl::StatusOr<std::vector<Query>> PickQueries(const EmbeddedIndex& index, const std::vector<EncodedMotion>& motions,
                                               int count, const std::optional<std::string>& only, bool refine) {
  std::vector<const EncodedMotion*> picked;
  if (only) {
    const EncodedMotion* m = index.FindMotion(*only);
    if (m == nullptr) return absl::NotFoundError(absl::StrCat("--motion ", *only, ": no such take in the index"));
    picked.push_back(m);
  } else {
    count = std::min<int>(count, motions.size());
    for (int i = 0; i < count; ++i) picked.push_back(&motions[static_cast<size_t>(i) * motions.size() / count]);
  }
  std::vector<Query> queries;
  for (const EncodedMotion* m : picked) {
    Query q;
    q.id = m->info.id;
    q.frames = {0, std::min(m->info.num_frames, static_cast<int>(10 * m->info.fps))};
    absl::StatusOr<EncodedQuery> encoded = QueryFromEncoded(*m, q.frames);
    if (!encoded.ok()) return encoded.status();
    q.encoded = *std::move(encoded);
    q.options.top_n = kTopN;
    q.options.match = index.match_defaults();
    q.options.match.mirror = false;
    q.options.refine = refine;
    q.options.exclude_regions.push_back(OwnRegion(q.id, q.frames));
    queries.push_back(std::move(q));
  }
  return queries;
}

// Same ids in the same order with the same scores.
bool SameAnswer(const std::vector<SearchHit>& a, const std::vector<SearchHit>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].motion_id != b[i].motion_id || a[i].score != b[i].score) return false;
  }
  return true;
}

struct InProcessFigures {
  std::vector<double> slowest_ms, merge_ms;  // per query
  double mean_shard_motions = 0;
  int differing = 0;  // queries whose merged answer is not the 1-shard one
};

// Each shard of the split alone, `rounds` times per query (the median
// kept), then the merge of their answers, checked against `reference`: a
// difference fails unless `refine` (where it is counted).
absl::StatusOr<InProcessFigures> TimeShards(const std::vector<std::unique_ptr<ShardSearcher>>& shards,
                                            const std::vector<Query>& queries, int rounds, bool refine,
                                            const std::vector<std::vector<SearchHit>>* reference,
                                            std::vector<std::vector<SearchHit>>* answers) {
  InProcessFigures f;
  for (const auto& shard : shards) f.mean_shard_motions += shard->num_motions();
  f.mean_shard_motions /= static_cast<double>(shards.size());
  for (size_t q = 0; q < queries.size(); ++q) {
    std::vector<ShardAnswer> parts(shards.size());
    double slowest = 0;
    for (size_t s = 0; s < shards.size(); ++s) {
      std::vector<double> ms;
      for (int r = 0; r < rounds; ++r) {
        const Clock::time_point t = Clock::now();
        parts[s] = shards[s]->SearchPart(queries[q].encoded, queries[q].options);
        ms.push_back(Millis(Clock::now() - t));
      }
      slowest = std::max(slowest, Percentile(ms, 50));
    }
    f.slowest_ms.push_back(slowest);
    // The merge is microseconds: time a batch of them.
    constexpr int kMerges = 200;
    std::vector<SearchHit> merged;
    const Clock::time_point t = Clock::now();
    for (int i = 0; i < kMerges; ++i) merged = MergeShardAnswers(parts, kTopN);
    f.merge_ms.push_back(Millis(Clock::now() - t) / kMerges);
    if (reference != nullptr && !SameAnswer(merged, (*reference)[q])) {
      ++f.differing;
      if (!refine) return absl::InternalError(absl::StrCat("the merged top ", kTopN, " of ", shards.size(), " shards for query ",
                                              queries[q].id, " differs from the 1-shard answer"));
    }
    answers->push_back(std::move(merged));
  }
  return f;
}

// The split written as an index folder of `shards.size()` shards with the
// same library and query defaults, for a real cluster.
absl::Status WriteSplit(const EmbeddedIndex& index, std::vector<ShardIndex> shards, const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", dir, ": ", ec.message()));
  Generation g;
  g.number = 1;
  g.library_file = kLibraryFileName;
  g.library_id = index.library().id();
  if (absl::Status st = index.library().Save((fs::path(dir) / kLibraryFileName).string()); !st.ok()) return st;
  for (ShardIndex& shard : shards) {
    absl::StatusOr<SegmentRef> written = WriteSegmentFile(dir, g.number, std::move(shard));
    if (!written.ok()) return written.status();
    g.shards.push_back({*written});
  }
  if (absl::Status st = WriteMatchDefaults(dir, index.match_defaults(), "scaling_bench: the source index's");
      !st.ok()) {
    return st;
  }
  return WriteGeneration(dir, g);
}

v1::SearchRequest RequestFor(const Query& q) {
  v1::SearchRequest request;
  request.set_top_n(kTopN);
  request.set_mirror(false);
  request.set_no_refine(!q.options.refine);
  request.mutable_query()->set_motion_id(q.id);
  request.mutable_query()->mutable_frames()->set_begin(q.frames.begin);
  request.mutable_query()->mutable_frames()->set_end(q.frames.end);
  return request;
}

struct ClusterFigures {
  std::vector<double> latency_ms, fanout_ms;
  double coordinator_cpu_ms = 0;  // per fan-out probe
  double shard_cpu_ms = 0;        // per fan-out probe and shard
  double queries_per_second = 0;
};

// CPU time (user + system) a process has used, in ms; 0 if unreadable.
double CpuMillis(pid_t pid) {
  // Read as a stream: /proc files claim a size of 0.
  std::ifstream in(absl::StrCat("/proc/", pid, "/stat"));
  std::optional<std::string> stat;
  if (!std::getline(in, stat.emplace())) return 0;
  const size_t paren = stat->rfind(')');  // the command name may hold spaces
  if (paren == std::string::npos) return 0;
  // After the name: fields 3, 4, ...; utime and stime are fields 14 and 15.
  std::vector<std::string> fields = absl::StrSplit(stat->substr(paren + 2), ' ');
  double utime = 0, stime = 0;
  if (fields.size() < 13 || !absl::SimpleAtod(fields[11], &utime) || !absl::SimpleAtod(fields[12], &stime)) return 0;
  return (utime + stime) * 1000.0 / static_cast<double>(sysconf(_SC_CLK_TCK));
}

double ShardsCpuMillis(cluster::LocalCluster& cluster) {
  double ms = 0;
  for (int s = 0; s < cluster.num_shards(); ++s) ms += CpuMillis(cluster.replica(s).pid());
  return ms;
}

// The real cluster on this machine: one client's latency over the queries
// (answers checked against `expected`); the fan-out of calls that score
// nothing, with the CPU the coordinator and the shards spend on each; and
// the throughput of `clients` clients.
absl::StatusOr<ClusterFigures> MeasureCluster(cluster::LocalCluster& cluster, const std::vector<Query>& queries,
                                              const std::vector<std::vector<SearchHit>>& expected,
                                              const Settings& s) {
  ClusterFigures f;
  const std::string address = cluster.coordinator_address();
  bench::BenchClient client(address);
  std::vector<v1::SearchRequest> requests, probes;
  for (const Query& q : queries) {
    requests.push_back(RequestFor(q));
    probes.push_back(requests.back());
    probes.back().add_where("duration<0");  // no take: the shards prepare the query and score nothing
  }
  for (size_t q = 0; q < requests.size(); ++q) {  // warm-up, and the answers checked
    v1::SearchResponse response;
    if (!client.Search(requests[q], kProgram, &response)) return absl::UnavailableError("a query failed");
    bool same = response.hits_size() == static_cast<int>(expected[q].size());
    for (int i = 0; same && i < response.hits_size(); ++i) {
      same = response.hits(i).motion_id() == expected[q][i].motion_id && response.hits(i).score() == expected[q][i].score;
    }
    if (!same) return absl::InternalError(absl::StrCat("the cluster's answer to ", queries[q].id, " differs from the in-process one"));
    if (!client.Search(probes[q], kProgram)) return absl::UnavailableError("a fan-out probe failed");
  }
  for (int r = 0; r < s.rounds; ++r) {
    for (size_t q = 0; q < requests.size(); ++q) {
      Clock::time_point t = Clock::now();
      if (!client.Search(requests[q], kProgram)) return absl::UnavailableError("a query failed");
      f.latency_ms.push_back(Millis(Clock::now() - t));
    }
  }
  const double coordinator_before = CpuMillis(cluster.coordinator().pid());
  const double shards_before = ShardsCpuMillis(cluster);
  for (int i = 0; i < s.probes; ++i) {
    const Clock::time_point t = Clock::now();
    if (!client.Search(probes[i % probes.size()], kProgram)) return absl::UnavailableError("a fan-out probe failed");
    f.fanout_ms.push_back(Millis(Clock::now() - t));
  }
  f.coordinator_cpu_ms = (CpuMillis(cluster.coordinator().pid()) - coordinator_before) / s.probes;
  f.shard_cpu_ms = (ShardsCpuMillis(cluster) - shards_before) / s.probes / cluster.num_shards();
  std::atomic<int64_t> done{0};
  std::atomic<bool> failed{false};
  const Clock::time_point start = Clock::now();
  const Clock::time_point end = start + std::chrono::seconds(s.seconds);
  std::vector<std::thread> threads;
  for (int c = 0; c < s.clients; ++c) {
    threads.emplace_back([&, c] {
      bench::BenchClient own(address);
      for (size_t i = c; Clock::now() < end && !failed; ++i) {
        if (!own.Search(requests[i % requests.size()], kProgram)) failed = true;
        ++done;
      }
    });
  }
  for (std::thread& t : threads) t.join();
  if (failed) return absl::UnavailableError("a query of the throughput run failed");
  f.queries_per_second = static_cast<double>(done) / (Millis(Clock::now() - start) / 1000);
  return f;
}

int Run(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(kSpec, argv, &exit_code);
  if (!args) return exit_code;
  absl::StatusOr<Settings> settings = ParseSettings(*args);
  if (!settings.ok()) return Fail(settings.status().message(), 2);
  const Settings& s = *settings;
  absl::StatusOr<std::unique_ptr<ScratchDir>> scratch = ScratchDir::Create("ms-scaling-bench-");
  if (!scratch.ok()) return Fail(scratch.status().message());
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = LoadRepository(*args, s, (*scratch)->path());
  if (!index.ok()) return Fail(index.status().message());

  std::vector<EncodedMotion> motions;
  int64_t frames = 0;
  for (const auto& shard : (*index)->shards()) {
    for (const EncodedMotion& m : shard->shard().motions) {
      motions.push_back(m);
      frames += m.info.num_frames;
    }
  }
  std::sort(motions.begin(), motions.end(),
            [](const EncodedMotion& a, const EncodedMotion& b) { return a.info.id < b.info.id; });
  absl::StatusOr<std::vector<Query>> queries = PickQueries(**index, motions, s.queries, args->Get("motion"), s.refine);
  if (!queries.ok()) return Fail(queries.status().message());
  absl::PrintF("repository: %d takes, %d frames, library %s; %d queries by id (first 10 s each), top %d, "
               "%s, no mirror; %d cores here\n",
               motions.size(), frames, (*index)->library().id(), queries->size(), kTopN,
               s.refine ? "refined" : "pattern stage alone",
               std::thread::hardware_concurrency());

  // The reference: every motion in one shard.
  std::vector<std::vector<SearchHit>> reference;
  {
    std::vector<std::unique_ptr<ShardSearcher>> one;
    one.push_back(std::make_unique<ShardSearcher>(&(*index)->library(),
                                                  SplitIntoShards(motions, 1, (*index)->library().id())[0]));
    if (absl::Status st = TimeShards(one, *queries, 1, s.refine, nullptr, &reference).status(); !st.ok()) return Fail(st.message());
  }

  absl::PrintF("%6s %8s | %15s | %7s | %15s %6s %6s %7s | %15s || %s %s\n", "shards", "takes/sh",
               "slowest shard", "merge", "fan-out here", "coord", "shard", "N mach", "projected",
               "this machine: 1 client, throughput", s.refine ? "| differ" : "");
  absl::PrintF("%6s %8s | %7s %7s | %7s | %7s %7s %6s %6s %7s | %7s %7s || %7s %7s %9s\n", "", "", "median", "p99",
               "median", "median", "p99", "cpu", "cpu", "fan-out", "median", "p99", "median", "p99", "queries/s");
  double base_fanout = 0, base_coordinator_cpu = 0;  // of the 1-shard cluster
  for (int n : s.shard_counts) {
    std::vector<std::unique_ptr<ShardSearcher>> searchers;
    for (ShardIndex& shard : SplitIntoShards(motions, n, (*index)->library().id())) {
      searchers.push_back(std::make_unique<ShardSearcher>(&(*index)->library(), std::move(shard)));
    }
    std::vector<std::vector<SearchHit>> answers;
    absl::StatusOr<InProcessFigures> alone = TimeShards(searchers, *queries, s.rounds, s.refine, &reference, &answers);
    if (!alone.ok()) return Fail(alone.status().message());
    searchers.clear();

    const std::string dir = absl::StrCat((*scratch)->path(), "/split-", n);
    if (absl::Status st = WriteSplit(**index, SplitIntoShards(motions, n, (*index)->library().id()), dir); !st.ok()) {
      return Fail(st.message());
    }
    cluster::ClusterLayout layout;
    layout.shard_binary = MS_SHARD_BINARY;
    layout.coordinator_binary = MS_COORDINATOR_BINARY;
    layout.index_dir = dir;
    layout.work_dir = dir + "-servers";
    layout.start_timeout = absl::Seconds(120);  // 32 shards loading at once on 2 busy cores
    absl::StatusOr<ClusterFigures> real;
    {
      absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> running = cluster::LocalCluster::Start(layout);
      if (!running.ok()) return Fail(running.status().message());
      real = MeasureCluster(**running, *queries, answers, s);
    }
    if (!real.ok()) return Fail(real.status().message());
    fs::remove_all(dir);

    const double fanout_here = Percentile(real->fanout_ms, 50);
    if (n == 1) {
      base_fanout = fanout_here;
      base_coordinator_cpu = real->coordinator_cpu_ms;
    }
    // On N machines the shards answer at once, each as fast as the only one
    // did: the 1-shard round trip, plus what the coordinator spends more on
    // N shard calls than on one.
    const double fanout_machines = base_fanout + std::max(0.0, real->coordinator_cpu_ms - base_coordinator_cpu);
    std::vector<double> projected;
    for (size_t q = 0; q < queries->size(); ++q) {
      projected.push_back(alone->slowest_ms[q] + alone->merge_ms[q] + fanout_machines);
    }
    absl::PrintF("%6d %8.1f | %7.2f %7.2f | %7.4f | %7.2f %7.2f %6.2f %6.2f %7.2f | %7.2f %7.2f || %7.2f %7.2f %9.1f%s\n",
                 n, alone->mean_shard_motions, Percentile(alone->slowest_ms, 50), Percentile(alone->slowest_ms, 99),
                 Percentile(alone->merge_ms, 50), fanout_here, Percentile(real->fanout_ms, 99),
                 real->coordinator_cpu_ms, real->shard_cpu_ms, fanout_machines, Percentile(projected, 50),
                 Percentile(projected, 99), Percentile(real->latency_ms, 50),
                 Percentile(real->latency_ms, 99), real->queries_per_second,
                 s.refine ? absl::StrFormat(" | %d of %d", alone->differing, queries->size()) : "");
    std::fflush(stdout);
  }
  if (s.refine) {
    absl::PrintF("answers: the cluster's equal the in-process merge of the same split; 'differ' counts queries whose "
                 "refined top %d is not the 1-shard one (each shard refines its own best %d candidates and the "
                 "merge keeps the global best %d's)\n",
                 kTopN, RefineCandidateCount(kTopN), RefineCandidateCount(kTopN));
  } else {
    absl::PrintF("answers: for every shard count the merged top %d (ids and scores) equals the 1-shard answer, "
                 "in process and from the cluster\n", kTopN);
  }
  return 0;
}

}  // namespace
}  // namespace motionsearch

int main(int argc, char** argv) { return motionsearch::Run(std::vector<std::string>(argv + 1, argv + argc)); }
