// motionsearch status: a cluster's state as its coordinator sees it (exits 0
// only when every shard has a serving replica, so a launcher can poll it), or
// an index folder's newest generation; both with the library drift.
#include <filesystem>
#include <iostream>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "common/index/generations.h"
#include "common/util/flags.h"
#include "proto/wire.h"
#include "cli/remote.h"
#include "cli/verbs.h"

namespace motionsearch::cli {
namespace {

const flags::VerbSpec kSpec = {
    "status",
    "(--index DIR | --server HOST:PORT [--tls-ca FILE] [--tls-cert FILE --tls-key FILE] [--token-file FILE]\n"
    "    [--insecure] [--deadline-ms N]) [--json]",
    "Prints the cluster's status from its coordinator: the library id, every shard's replicas and\n"
    "whether each serves (and if not, why), the motion count, the newest generation served and the\n"
    "repository's library drift: how well the library fits the takes it was built from, against the\n"
    "takes added since (docs/repository.md). Exits 0 when every shard has a serving replica, 1\n"
    "otherwise or when the coordinator cannot be reached. With --index, the same of an index folder:\n"
    "its newest generation, each shard's segments and live takes, and the drift.",
    {{"server", "HOST:PORT", "the cluster's coordinator"},
     {"index", "DIR", "an index folder, instead of --server"},
     {"deadline-ms", "N", "the call's deadline (default 10000)"},
     {"json", "", "print the status as JSON"}}};

flags::VerbSpec Spec() {
  flags::VerbSpec spec = kSpec;
  for (flags::FlagSpec& f : RemoteSecurityFlags()) spec.flags.push_back(std::move(f));
  return spec;
}

constexpr flags::Failure Fail{"motionsearch status"};

nlohmann::json DriftJson(const v1::LibraryDrift& d);

nlohmann::json StatusJson(const v1::ClusterStatus& status) {
  nlohmann::json shards = nlohmann::json::array();
  for (const v1::ShardStatus& s : status.shards()) {
    nlohmann::json replicas = nlohmann::json::array();
    for (const v1::ReplicaStatus& r : s.replicas()) {
      replicas.push_back({{"address", r.address()}, {"serving", r.serving()}, {"error", r.error()},
                          {"num_motions", r.num_motions()}, {"generation", r.generation()}});
    }
    shards.push_back({{"shard", s.shard()}, {"replicas", replicas}});
  }
  return {{"library_id", status.library_id()}, {"num_shards", status.num_shards()},
          {"num_motions", status.num_motions()}, {"healthy", status.healthy()},
          {"generation", status.generation()}, {"drift", DriftJson(status.drift())}, {"shards", shards}};
}

nlohmann::json FitJson(const v1::LibraryFit& f) {
  return {{"takes", f.takes()}, {"mean", f.mean_fit()}, {"outliers", f.outlier_share()}, {"segments", f.segments()}};
}

nlohmann::json DriftJson(const v1::LibraryDrift& d) {
  return {{"built", FitJson(d.built())}, {"added", FitJson(d.added())}};
}

// Added takes fitting the library this much worse than its own takes make a
// reindex worth its cost (docs/repository.md, "Library drift").
constexpr double kReindexHint = 1.5;

void PrintDrift(const v1::LibraryDrift& d) {
  const auto line = [](const char* what, const v1::LibraryFit& f) {
    absl::PrintF("  %-22s %6d takes, fit %.2f, %.0f%% of %d segments beyond the radius\n", what, f.takes(),
                 f.mean_fit(), 100 * f.outlier_share(), f.segments());
  };
  absl::PrintF("library drift:\n");
  if (d.built().takes() == 0) {
    // Every build has takes: zero means a generation written before the figure was kept.
    absl::PrintF("  %-22s not recorded (the index was built before motion-search kept it; a reindex does)\n",
                 "built from");
  } else {
    line("built from", d.built());
  }
  line("added since", d.added());
  if (d.added().takes() > 0 && d.built().mean_fit() > 0) {
    const double ratio = d.added().mean_fit() / d.built().mean_fit();
    absl::PrintF("  added takes fit %.2fx as far as the library's own%s\n", ratio,
                 ratio >= kReindexHint ? ": `motionsearch reindex` would build a library that fits them all" : "");
  }
}

void PrintStatus(const v1::ClusterStatus& status) {
  absl::PrintF("library %s: %d shards, %d motions, %s\n", status.library_id(), status.num_shards(),
               status.num_motions(), status.healthy() ? "healthy" : "NOT HEALTHY");
  for (const v1::ShardStatus& s : status.shards()) {
    for (const v1::ReplicaStatus& r : s.replicas()) {
      if (r.serving()) {
        absl::PrintF("shard %d  %-24s serving, %d motions, generation %d\n", s.shard(), r.address(),
                     r.num_motions(), r.generation());
      } else {
        absl::PrintF("shard %d  %-24s NOT SERVING: %s\n", s.shard(), r.address(), r.error());
      }
    }
  }
  if (status.generation() > 0) {
    absl::PrintF("newest generation served: %d\n", status.generation());
    PrintDrift(status.drift());
  }
}

// An index folder's status: its newest generation that reads, as a cluster
// status without replicas.
int RunIndexStatus(const std::string& dir, bool json) {
  absl::StatusOr<std::vector<int64_t>> numbers = ListGenerations(dir);
  if (!numbers.ok()) return Fail(numbers.status().message());
  absl::StatusOr<Generation> g = absl::NotFoundError(absl::StrCat(dir, ": no generation reads"));
  std::vector<std::string> passed_over;
  for (int64_t n : *numbers) {
    g = ReadGeneration((std::filesystem::path(dir) / GenerationFileName(n)).string());
    if (g.ok()) break;
    passed_over.push_back(std::string(g.status().message()));
  }
  if (!g.ok()) return Fail(g.status().message());
  v1::LibraryDrift drift;
  wire::DriftToWire(*g, &drift);
  if (json) {
    nlohmann::json shards = nlohmann::json::array();
    for (int s = 0; s < g->num_shards(); ++s) {
      nlohmann::json segments = nlohmann::json::array();
      int live = 0;
      for (const SegmentRef& ref : g->shards[s]) {
        segments.push_back({{"file", ref.file}, {"motions", ref.motions}, {"deleted", ref.deleted.size()},
                            {"bytes", ref.bytes}});
        live += ref.live();
      }
      shards.push_back({{"shard", s}, {"num_motions", live}, {"segments", segments}});
    }
    const nlohmann::json out = {{"index", dir}, {"generation", g->number}, {"library_id", g->library_id},
                                {"library_file", g->library_file}, {"num_shards", g->num_shards()},
                                {"num_motions", g->live_motions()}, {"drift", DriftJson(drift)},
                                {"shards", shards}, {"passed_over", passed_over}};
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  absl::PrintF("index %s: generation %d, library %s (%s), %d shards, %d motions\n", dir, g->number, g->library_id,
               g->library_file, g->num_shards(), g->live_motions());
  for (const std::string& why : passed_over) absl::PrintF("passed over (does not read): %s\n", why);
  for (int s = 0; s < g->num_shards(); ++s) {
    int live = 0, deleted = 0;
    int64_t bytes = 0;
    for (const SegmentRef& ref : g->shards[s]) {
      live += ref.live();
      deleted += static_cast<int>(ref.deleted.size());
      bytes += ref.bytes;
    }
    absl::PrintF("shard %d  %d motions in %d segments (%.2f MB, %d deleted not yet merged away)\n", s, live,
                 g->shards[s].size(), bytes / 1e6, deleted);
  }
  PrintDrift(drift);
  return 0;
}

}  // namespace

int RunStatus(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(Spec(), argv, &exit_code);
  if (!args) return exit_code;
  if (args->Has("index") && args->Has("server")) return Fail("give one of --index DIR and --server HOST:PORT", 2);
  if (std::optional<std::string> dir = args->Get("index")) {
    if (dir->empty()) return Fail("--index takes the index folder", 2);
    return RunIndexStatus(*dir, args->Has("json"));
  }
  RemoteOptions remote;
  if (absl::Status st = RemoteSecurityFromArgs(*args, &remote); !st.ok()) return Fail(st.message(), 2);
  if (std::optional<std::string> v = args->Get("server")) remote.server = *v;
  if (remote.server.empty()) return Fail("--server HOST:PORT or --index DIR is required (see --help)", 2);
  if (std::optional<std::string> v = args->Get("deadline-ms");
      v && (!absl::SimpleAtoi(*v, &remote.deadline_ms) || remote.deadline_ms < 1)) {
    return Fail("--deadline-ms takes a whole number of milliseconds, at least 1", 2);
  }
  absl::StatusOr<v1::ClusterStatus> status = ClusterStatusRemote(remote);
  if (!status.ok()) return Fail(status.status().message());
  if (args->Has("json")) {
    std::cout << StatusJson(*status).dump(2) << "\n";
  } else {
    PrintStatus(*status);
  }
  return status->healthy() ? 0 : 1;
}

}  // namespace motionsearch::cli
