// The cluster as the web server reaches it: the public gRPC API
// (motionsearch.v1.MotionSearch) through one channel, with the client
// security of rpc/client.h and a deadline on every call. The same in both
// modes: --server names a coordinator, --index starts one in the process
// (embedded_index.h). Thread-safe.
#ifndef MOTIONSEARCH_WEB_SERVER_BACKEND_H_
#define MOTIONSEARCH_WEB_SERVER_BACKEND_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "rpc/client.h"

namespace motionsearch::web {

class Backend {
 public:
  // A channel to remote.server; no call is made yet (a cluster that is down
  // now is told of by the first call, UNAVAILABLE).
  static absl::StatusOr<std::unique_ptr<Backend>> Connect(const rpc::RemoteOptions& remote);

  // The call's status as the coordinator gave it; for the transport's own
  // failures (UNAVAILABLE, DEADLINE_EXCEEDED, UNAUTHENTICATED,
  // PERMISSION_DENIED) the message names the server.
  absl::StatusOr<v1::SearchResponse> Search(const v1::SearchRequest& request) const;
  absl::StatusOr<v1::ListMotionsResponse> ListMotions(const v1::ListMotionsRequest& request) const;
  absl::StatusOr<v1::ClusterStatus> GetClusterStatus() const;
  absl::StatusOr<v1::ExportMotionResponse> ExportMotion(const v1::ExportMotionRequest& request) const;

  const std::string& target() const { return remote_.server; }

 private:
  Backend(rpc::RemoteOptions remote, std::unique_ptr<v1::MotionSearch::Stub> stub)
      : remote_(std::move(remote)), stub_(std::move(stub)) {}
  absl::Status CallStatus(const grpc::Status& status) const;

  rpc::RemoteOptions remote_;
  std::unique_ptr<v1::MotionSearch::Stub> stub_;
};

}  // namespace motionsearch::web

#endif  // MOTIONSEARCH_WEB_SERVER_BACKEND_H_
