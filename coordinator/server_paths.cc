#include "coordinator/server_paths.h"

namespace motionsearch::coordinator {
namespace {

bool Shows(const ShowsServerPaths& shows, const grpc::ServerContextBase& context) {
  return shows != nullptr && shows(context);
}

}  // namespace

bool ShowsPathsTo(const ShowsServerPaths& shows, const grpc::ServerContextBase& context) {
  return Shows(shows, context);
}

void StripServerPaths(const ShowsServerPaths& shows, const grpc::ServerContextBase& context,
                      v1::SearchResponse* response) {
  if (Shows(shows, context)) return;
  for (v1::SearchHit& hit : *response->mutable_hits()) hit.clear_source_path();
}

void StripServerPaths(const ShowsServerPaths& shows, const grpc::ServerContextBase& context,
                      v1::ListMotionsResponse* response) {
  if (Shows(shows, context)) return;
  for (v1::MotionInfo& motion : *response->mutable_motions()) motion.clear_source_path();
}

void StripServerPaths(const ShowsServerPaths& shows, const grpc::ServerContextBase& context, v1::Motion* response) {
  if (Shows(shows, context)) return;
  response->mutable_info()->clear_source_path();
}

void StripServerPaths(const ShowsServerPaths& shows, const grpc::ServerContextBase& context,
                      v1::ExportMotionResponse* response) {
  if (Shows(shows, context)) return;
  response->mutable_info()->clear_source_path();
}

}  // namespace motionsearch::coordinator
