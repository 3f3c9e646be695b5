// The HTTP side of motionsearch-web (docs/web.md): the JSON API under /api/
// and the page's static files, on an httplib::Server. Every answer under
// /api/ is JSON, errors included (unknown paths, wrong methods, bodies that
// are too large or not JSON), except the BVH download.
#ifndef MOTIONSEARCH_WEB_SERVER_ROUTES_H_
#define MOTIONSEARCH_WEB_SERVER_ROUTES_H_

#include <cstdint>
#include <string>

#include "web/server/http.h"

#include "web/server/backend.h"
#include "web/server/motion_list.h"
#include "web/server/uploads.h"

namespace motionsearch::web {

struct WebOptions {
  std::string static_dir;    // the page's files; must exist
  int64_t max_body_bytes = int64_t{64} << 20;  // --max-upload-mb: any request body
  std::string backend_mode;  // "server" or "index", as /api/status reports it
  std::string backend_target;  // the coordinator's address, or the index folder
};

// What the handlers use; none owned, all must outlive the server.
struct WebState {
  const Backend* backend;
  MotionList* motions;
  UploadStore* uploads;
};

// Installs every route and the error handler on `server`.
void InstallRoutes(const WebOptions& options, const WebState& state, httplib::Server* server);

// The Content-Type a static file is served with, by extension (".js" is
// text/javascript, as browsers want for modules).
std::string ContentTypeFor(const std::string& path);

}  // namespace motionsearch::web

#endif  // MOTIONSEARCH_WEB_SERVER_ROUTES_H_
