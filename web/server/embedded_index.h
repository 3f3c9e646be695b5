// `motionsearch-web --index DIR`: the index's cluster inside the process,
// one ShardService per shard and a CoordinatorService in front of them, each
// a gRPC server on its own 127.0.0.1:0 port in plaintext (loopback only, as
// docs/security.md allows), so that the web server reaches it through the
// same client code as a remote coordinator. Built as motionsearch-shard and
// motionsearch-coordinator build theirs, with their default limits.
#ifndef MOTIONSEARCH_WEB_SERVER_EMBEDDED_INDEX_H_
#define MOTIONSEARCH_WEB_SERVER_EMBEDDED_INDEX_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/library/pattern_library.h"
#include "coordinator/coordinator_service.h"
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

  std::vector<std::unique_ptr<shard::ShardService>> shard_services_;
  std::vector<rpc::StartedServer> shard_servers_;
  std::unique_ptr<PatternLibrary> library_;
  std::unique_ptr<coordinator::CoordinatorService> coordinator_;
  rpc::StartedServer coordinator_server_;
};

}  // namespace motionsearch::web

#endif  // MOTIONSEARCH_WEB_SERVER_EMBEDDED_INDEX_H_
