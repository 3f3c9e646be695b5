// `motionsearch-web --index DIR`: the index's cluster inside the process,
// one ShardService per shard and a CoordinatorService in front of them, each
// a gRPC server on its own 127.0.0.1:0 port in plaintext (loopback only, as
// docs/security.md allows), so that the web server reaches it through the
// same client code as a remote coordinator. Built as motionsearch-shard and
// motionsearch-coordinator build theirs, with their default limits, and
// following the folder as they do (docs/repository.md): each shard refreshes
// to newer generations every second, and the coordinator follows the
// library a reindex switches to, so takes added while the page runs show up.
#ifndef MOTIONSEARCH_WEB_SERVER_EMBEDDED_INDEX_H_
#define MOTIONSEARCH_WEB_SERVER_EMBEDDED_INDEX_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/library/pattern_library.h"
#include "common/search/live_index.h"
#include "coordinator/coordinator_service.h"
#include "coordinator/index_library.h"
#include "rpc/serve.h"
#include "shard/shard_service.h"

namespace motionsearch::web {

class EmbeddedCluster {
 public:
  // Loads every shard of the index in `index_dir` and its library, starts
  // their servers and then the coordinator's. Errors name the index file at fault.
  static absl::StatusOr<std::unique_ptr<EmbeddedCluster>> Start(const std::string& index_dir);
  // Stops the coordinator first, then the shards.
  ~EmbeddedCluster();

  const std::string& coordinator_address() const { return coordinator_server_.address; }
  int num_shards() const { return static_cast<int>(shard_servers_.size()); }

 private:
  EmbeddedCluster() = default;

  // Destroyed last to first: the follower, then (after the destructor
  // stopped the servers) the coordinator, the refreshes, the shards.
  std::vector<std::unique_ptr<LiveIndex>> shard_indexes_;
  std::vector<std::unique_ptr<shard::ShardService>> shard_services_;
  std::vector<rpc::StartedServer> shard_servers_;
  std::vector<std::unique_ptr<shard::RefreshThread>> refreshes_;
  std::unique_ptr<coordinator::CoordinatorService> coordinator_;
  rpc::StartedServer coordinator_server_;
  std::unique_ptr<coordinator::LibraryFollower> follower_;
};

}  // namespace motionsearch::web

#endif  // MOTIONSEARCH_WEB_SERVER_EMBEDDED_INDEX_H_
