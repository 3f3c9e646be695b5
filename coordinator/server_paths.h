// source_path, the file a take was indexed from, names a folder on the
// servers: the coordinator clears it from its answers unless the caller may
// see it (docs/security.md: an admin-scoped token, or a server on loopback
// without tokens).
#ifndef MOTIONSEARCH_COORDINATOR_SERVER_PATHS_H_
#define MOTIONSEARCH_COORDINATOR_SERVER_PATHS_H_

#include <functional>

#include <grpcpp/server_context.h>

#include "motionsearch/v1/motionsearch.pb.h"

namespace motionsearch::coordinator {

// Says whether a call's caller may see server paths; null means no one.
using ShowsServerPaths = std::function<bool(const grpc::ServerContextBase&)>;

// Clears every source_path in `response` unless `shows` allows the caller.
void StripServerPaths(const ShowsServerPaths& shows, const grpc::ServerContextBase& context,
                      v1::SearchResponse* response);
void StripServerPaths(const ShowsServerPaths& shows, const grpc::ServerContextBase& context,
                      v1::ListMotionsResponse* response);
void StripServerPaths(const ShowsServerPaths& shows, const grpc::ServerContextBase& context, v1::Motion* response);
void StripServerPaths(const ShowsServerPaths& shows, const grpc::ServerContextBase& context,
                      v1::ExportMotionResponse* response);
// Whether `shows` allows the caller (for errors that would name a path).
bool ShowsPathsTo(const ShowsServerPaths& shows, const grpc::ServerContextBase& context);

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_SERVER_PATHS_H_
