#include "web/server/embedded_index.h"

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/index/manifest.h"
#include "common/search/match_defaults.h"

namespace motionsearch::web {
namespace {

// As motionsearch-shard's --refresh-ms and the coordinator's --topology-poll-ms default.
constexpr std::chrono::milliseconds kFollowInterval{1000};

rpc::ServeOptions LoopbackServe() {
  rpc::ServeOptions options;
  options.listen = "127.0.0.1:0";
  options.security.insecure = true;  // plaintext on loopback, the one case allowed
  return options;
}

}  // namespace

absl::StatusOr<std::unique_ptr<EmbeddedCluster>> EmbeddedCluster::Start(const std::string& index_dir) {
  absl::StatusOr<IndexManifest> manifest = ReadIndexManifest(index_dir);
  if (!manifest.ok()) return manifest.status();
  std::unique_ptr<EmbeddedCluster> cluster(new EmbeddedCluster());
  coordinator::Topology topology;
  for (int s = 0; s < manifest->num_shards(); ++s) {
    absl::StatusOr<std::unique_ptr<LiveIndex>> live = LiveIndex::Open(index_dir, s);
    if (!live.ok()) return live.status();
    cluster->shard_indexes_.push_back(*std::move(live));
    LiveIndex* index = cluster->shard_indexes_.back().get();
    cluster->shard_services_.push_back(std::make_unique<shard::ShardService>(index));
    absl::StatusOr<rpc::StartedServer> server = rpc::StartServer(
        LoopbackServe(), {{cluster->shard_services_.back().get(), v1::ShardService::service_full_name()}});
    if (!server.ok()) return server.status();
    topology.shards.push_back({server->address});
    cluster->shard_servers_.push_back(*std::move(server));
    cluster->refreshes_.push_back(std::make_unique<shard::RefreshThread>(index, kFollowInterval));
  }

  // The library the newest generation names (after a reindex, not library.msl).
  absl::StatusOr<coordinator::IndexLibrary> library = coordinator::LoadIndexLibrary(index_dir);
  if (!library.ok()) return library.status();
  coordinator::CoordinatorOptions options;
  // The index's query defaults sit beside its library, as motionsearch-coordinator reads them.
  absl::StatusOr<MatchParams> defaults = ReadMatchDefaults(index_dir);
  if (!defaults.ok()) return defaults.status();
  options.match_defaults = *defaults;
  // Left null: no caller sees source paths, as on a coordinator without admin tokens.
  options.shows_source_paths = nullptr;
  cluster->coordinator_ =
      std::make_unique<coordinator::CoordinatorService>(library->library, topology, std::move(options));
  absl::StatusOr<rpc::StartedServer> server =
      rpc::StartServer(LoopbackServe(), {{cluster->coordinator_.get(), v1::MotionSearch::service_full_name()}});
  if (!server.ok()) return server.status();
  cluster->coordinator_server_ = *std::move(server);
  coordinator::CoordinatorService* service = cluster->coordinator_.get();
  cluster->follower_ = std::make_unique<coordinator::LibraryFollower>(
      index_dir, library->library, kFollowInterval,
      [service](std::shared_ptr<const PatternLibrary> next) { service->SetLibrary(std::move(next)); });
  return cluster;
}

EmbeddedCluster::~EmbeddedCluster() {
  follower_.reset();  // it calls into the coordinator
  const auto now = std::chrono::system_clock::now();
  if (coordinator_server_.server) {
    coordinator_server_.server->Shutdown(now + std::chrono::seconds(2));
    coordinator_server_.server->Wait();
  }
  for (rpc::StartedServer& s : shard_servers_) {
    if (!s.server) continue;
    s.server->Shutdown(now + std::chrono::seconds(2));
    s.server->Wait();
  }
}

}  // namespace motionsearch::web
