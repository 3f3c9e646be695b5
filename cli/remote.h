// `motionsearch query --server` and `motionsearch status`: the CLI as a
// client of a cluster's coordinator (motionsearch.v1.MotionSearch). Query
// files are read here and sent as bytes; the coordinator encodes them.
// Every call has the given deadline. Thread-compatible.
#ifndef MOTIONSEARCH_CLI_REMOTE_H_
#define MOTIONSEARCH_CLI_REMOTE_H_

#include <string>

#include "absl/status/statusor.h"
#include "cli/query_plan.h"
#include "motionsearch/v1/motionsearch.pb.h"

namespace motionsearch::cli {

struct RemoteOptions {
  std::string server;  // HOST:PORT
  int deadline_ms = 10000;
  bool strict = false;
};

// The request `plan` stands for: files read (an .amc with the .asf that
// FindAsfForAmc finds), rig maps checked and sent as text, the 18 weights
// the CLI computed sent by name. Errors name the file, as the embedded path does.
absl::StatusOr<v1::SearchRequest> SearchRequestFor(const QueryPlan& plan, bool strict);

absl::StatusOr<v1::SearchResponse> SearchRemote(const RemoteOptions& remote, const v1::SearchRequest& request);
absl::StatusOr<v1::ClusterStatus> ClusterStatusRemote(const RemoteOptions& remote);

}  // namespace motionsearch::cli

#endif  // MOTIONSEARCH_CLI_REMOTE_H_
