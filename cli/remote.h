// `motionsearch query --server`, `export --server`, `add|remove --server`, `motionsearch status` and
// `motionsearch health`: the CLI as a client of a cluster's servers (motionsearch.v1.MotionSearch,
// grpc.health.v1), over TLS unless --insecure (docs/security.md). Query
// files are read here and sent as bytes; the coordinator encodes them.
// Every call has the given deadline. Thread-compatible.
#ifndef MOTIONSEARCH_CLI_REMOTE_H_
#define MOTIONSEARCH_CLI_REMOTE_H_

#include <string>

#include "absl/status/statusor.h"
#include "common/util/flags.h"
#include "cli/query_plan.h"
#include "motionsearch/v1/motionsearch.pb.h"
#include "rpc/client.h"

namespace motionsearch::cli {

// The shared client plumbing (rpc/client.h), under the names the verbs use.
using rpc::RemoteOptions;
using rpc::RemoteSecurityFlags;
using rpc::RemoteSecurityFromArgs;

// The request `plan` stands for: files read (an .amc with the .asf that
// FindAsfForAmc finds), rig maps checked and sent as text, the 18 weights
// the CLI computed sent by name. Errors name the file, as the embedded path does.
absl::StatusOr<v1::SearchRequest> SearchRequestFor(const QueryPlan& plan, bool strict);

absl::StatusOr<v1::SearchResponse> SearchRemote(const RemoteOptions& remote, const v1::SearchRequest& request);
absl::StatusOr<v1::ListMotionsResponse> ListRemote(const RemoteOptions& remote, const v1::ListMotionsRequest& request);
// NOT_FOUND (the coordinator's) for an unknown id.
absl::StatusOr<v1::Motion> GetMotionRemote(const RemoteOptions& remote, const std::string& id);
absl::StatusOr<v1::ClusterStatus> ClusterStatusRemote(const RemoteOptions& remote);
absl::StatusOr<v1::ExportMotionResponse> ExportRemote(const RemoteOptions& remote,
                                                      const v1::ExportMotionRequest& request);
// A motion file to upload: its bytes, and for an .amc its skeleton's (the
// .asf FindAsfForAmc finds); errors name the file.
absl::Status MotionFileToWire(const std::string& path, v1::MotionFile* file);
// AddMotions and RemoveMotions on the cluster's writer coordinator (docs/repository.md).
absl::StatusOr<v1::AddMotionsResponse> AddRemote(const RemoteOptions& remote, const v1::AddMotionsRequest& request);
absl::StatusOr<v1::RemoveMotionsResponse> RemoveRemote(const RemoteOptions& remote,
                                                       const v1::RemoveMotionsRequest& request);
// Reindex on the writer coordinator; the call's deadline is remote.deadline_ms.
absl::StatusOr<v1::ReindexResponse> ReindexRemote(const RemoteOptions& remote);
// grpc.health.v1 Check of `service` ("" for the server as a whole): whether it says SERVING.
absl::StatusOr<bool> HealthRemote(const RemoteOptions& remote, const std::string& service);

}  // namespace motionsearch::cli

#endif  // MOTIONSEARCH_CLI_REMOTE_H_
