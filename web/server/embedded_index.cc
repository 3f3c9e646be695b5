#include "web/server/embedded_index.h"

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/index/manifest.h"
#include "common/search/match_defaults.h"

namespace motionsearch::web {
namespace {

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
    absl::StatusOr<shard::LoadedShard> loaded = shard::LoadShardFromIndex(index_dir, s);
    if (!loaded.ok()) return loaded.status();
    cluster->shard_services_.push_back(std::make_unique<shard::ShardService>(*std::move(loaded)));
    absl::StatusOr<rpc::StartedServer> server = rpc::StartServer(
        LoopbackServe(), {{cluster->shard_services_.back().get(), v1::ShardService::service_full_name()}});
    if (!server.ok()) return server.status();
    topology.shards.push_back({server->address});
    cluster->shard_servers_.push_back(*std::move(server));
  }

  const std::string library_path = (std::filesystem::path(index_dir) / kLibraryFileName).string();
  absl::StatusOr<PatternLibrary> library = PatternLibrary::Load(library_path);
  if (!library.ok()) return library.status();
  cluster->library_ = std::make_unique<PatternLibrary>(*std::move(library));
  coordinator::CoordinatorOptions options;
  // The index's query defaults sit beside its library, as motionsearch-coordinator reads them.
  absl::StatusOr<MatchParams> defaults = ReadMatchDefaults(index_dir);
  if (!defaults.ok()) return defaults.status();
  options.match_defaults = *defaults;
  // Left null: no caller sees source paths, as on a coordinator without admin tokens.
  options.shows_source_paths = nullptr;
  cluster->coordinator_ =
      std::make_unique<coordinator::CoordinatorService>(cluster->library_.get(), topology, std::move(options));
  absl::StatusOr<rpc::StartedServer> server =
      rpc::StartServer(LoopbackServe(), {{cluster->coordinator_.get(), v1::MotionSearch::service_full_name()}});
  if (!server.ok()) return server.status();
  cluster->coordinator_server_ = *std::move(server);
  return cluster;
}

EmbeddedCluster::~EmbeddedCluster() {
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
