#include "web/server/routes.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <regex>
#include <set>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/algorithm/container.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/util/files.h"
#include "common/util/quote.h"
#include "web/server/api_json.h"

namespace motionsearch::web {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

constexpr int kMaxListLimit = 1000;
constexpr int kDefaultListLimit = 100;
// A static file larger than this is not one of the page's.
constexpr int64_t kMaxStaticFileBytes = int64_t{256} << 20;

// Debian's cpp-httplib is built with brotli, and compresses every text
// answer a browser accepts "br" for at brotli's highest quality: 4 s for
// three.js's 1.4 MB, seconds for a long take's BVH. An answer given by a
// content provider of known length is sent as it is, so the successful
// answers go that way (loopback or a LAN gains nothing from compression).
// Error answers stay in res.body, where the error handler (HttpLibError)
// looks for a handler's own answer; they are small.
void SetUncompressedBody(httplib::Response& res, std::string body, const std::string& content_type) {
  if (body.empty()) return res.set_content(body, content_type);
  auto shared = std::make_shared<const std::string>(std::move(body));
  res.set_content_provider(shared->size(), content_type,
                           [shared](size_t offset, size_t length, httplib::DataSink& sink) {
                             return sink.write(shared->data() + offset, length);
                           });
}

void SendJson(httplib::Response& res, int status, const json& body) {
  res.status = status;
  if (status < 400) return SetUncompressedBody(res, body.dump(), "application/json");
  res.set_content(body.dump(), "application/json");
}

void SendError(httplib::Response& res, const absl::Status& st) { SendJson(res, HttpStatusFor(st.code()), ErrorJson(st)); }

// The query parameters a route takes: any other is refused, so that a typo
// ("limt") is an error rather than silently ignored.
absl::Status OnlyParams(const httplib::Request& req, const std::set<std::string>& allowed) {
  for (const auto& [name, value] : req.params) {
    if (allowed.count(name) == 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          "unknown query parameter '", QuoteForError(name), "'",
          allowed.empty() ? std::string(" (this path takes none)") : absl::StrCat(" (expected ", absl::StrJoin(allowed, ", "), ")")));
    }
  }
  return absl::OkStatus();
}

std::optional<std::string> Param(const httplib::Request& req, const std::string& name) {
  if (!req.has_param(name.c_str())) return std::nullopt;
  return req.get_param_value(name.c_str());
}

absl::Status IntParam(const httplib::Request& req, const std::string& name, int lo, int hi, std::optional<int>* out) {
  std::optional<std::string> v = Param(req, name);
  if (!v) return absl::OkStatus();
  int n = 0;
  if (!absl::SimpleAtoi(*v, &n) || n < lo || n > hi) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": expected a whole number from ", lo, " to ", hi, ", found '", QuoteForError(*v), "'"));
  }
  *out = n;
  return absl::OkStatus();
}

absl::Status SecondsParam(const httplib::Request& req, const std::string& name, std::optional<double>* out) {
  std::optional<std::string> v = Param(req, name);
  if (!v) return absl::OkStatus();
  double d = 0;
  if (!absl::SimpleAtod(*v, &d) || !std::isfinite(d) || d < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": expected seconds, a number from 0, found '", QuoteForError(*v), "'"));
  }
  *out = d;
  return absl::OkStatus();
}

class Api {
 public:
  Api(const WebOptions& options, const WebState& state) : options_(options), state_(state) {}

  void Status(const httplib::Request& req, httplib::Response& res) {
    if (absl::Status st = OnlyParams(req, {}); !st.ok()) return SendError(res, st);
    absl::StatusOr<v1::ClusterStatus> status = state_.backend->GetClusterStatus();
    if (!status.ok()) return SendError(res, status.status());
    SendJson(res, 200, StatusJson(*status, options_.backend_mode, options_.backend_target));
  }

  void ListMotions(const httplib::Request& req, httplib::Response& res) {
    if (absl::Status st = OnlyParams(req, {"q", "offset", "limit", "min_duration_s", "max_duration_s", "shard"});
        !st.ok()) {
      return SendError(res, st);
    }
    MotionFilter filter;
    filter.q = Param(req, "q").value_or("");
    std::optional<int> offset, limit;
    for (absl::Status st : {IntParam(req, "offset", 0, std::numeric_limits<int>::max(), &offset),
                            IntParam(req, "limit", 1, kMaxListLimit, &limit),
                            IntParam(req, "shard", 0, std::numeric_limits<int>::max(), &filter.shard),
                            SecondsParam(req, "min_duration_s", &filter.min_duration_s),
                            SecondsParam(req, "max_duration_s", &filter.max_duration_s)}) {
      if (!st.ok()) return SendError(res, st);
    }
    absl::StatusOr<MotionPage> page =
        state_.motions->Page(filter, offset.value_or(0), limit.value_or(kDefaultListLimit));
    if (!page.ok()) return SendError(res, page.status());
    json motions = json::array();
    for (const v1::MotionInfo& m : page->motions) motions.push_back(MotionJson(m));
    SendJson(res, 200,
             {{"total", page->total}, {"offset", offset.value_or(0)}, {"limit", limit.value_or(kDefaultListLimit)},
              {"partial", page->partial}, {"motions", std::move(motions)}});
  }

  void GetMotion(const httplib::Request& req, httplib::Response& res, const std::string& id) {
    if (absl::Status st = OnlyParams(req, {}); !st.ok()) return SendError(res, st);
    absl::StatusOr<std::optional<v1::MotionInfo>> info = state_.motions->Find(id);
    if (!info.ok()) return SendError(res, info.status());
    if (!*info) return SendError(res, NoMotion(id));
    SendJson(res, 200, MotionJson(**info));
  }

  void Animation(const httplib::Request& req, httplib::Response& res, const std::string& id) {
    absl::StatusOr<v1::ExportMotionResponse> exported = Export(req, id);
    if (!exported.ok()) return SendError(res, exported.status());
    const v1::ExportMotionResponse& e = *exported;
    SendJson(res, 200,
             {{"id", e.info().id()},
              {"fps", e.info().fps()},
              {"num_frames", e.info().num_frames()},
              {"frames", json::array({e.frames().begin(), e.frames().end()})},
              {"mirrored", e.mirrored()},
              {"bvh", e.bvh()},
              {"joint_nodes", std::vector<std::string>(e.joint_nodes().begin(), e.joint_nodes().end())}});
  }

  void ExportBvh(const httplib::Request& req, httplib::Response& res, const std::string& id) {
    absl::StatusOr<v1::ExportMotionResponse> exported = Export(req, id);
    if (!exported.ok()) return SendError(res, exported.status());
    res.status = 200;
    res.set_header("Content-Disposition", absl::StrCat("attachment; filename=\"", SafeFileName(id), "_",
                                                       exported->frames().begin(), "-", exported->frames().end(),
                                                       ".bvh\""));
    SetUncompressedBody(res, exported->bvh(), "application/octet-stream");
  }

  void PostUpload(const httplib::Request& req, httplib::Response& res) {
    if (absl::Status st = OnlyParams(req, {}); !st.ok()) return SendError(res, st);
    if (!req.is_multipart_form_data() || !req.has_file("file")) {
      return SendError(res, absl::InvalidArgumentError(
                                "expected multipart/form-data with the motion file in the field 'file' (and an .amc's "
                                ".asf skeleton in 'asf')"));
    }
    const httplib::MultipartFormData file = req.get_file_value("file");
    if (file.filename.empty()) {
      return SendError(res, absl::InvalidArgumentError(
                                "the field 'file' has no file name: its extension (.bvh, .amc, .fbx, .glb, .gltf) gives the format"));
    }
    Upload upload;
    upload.name = fs::path(file.filename).filename().string();  // a browser sends the name only; drop any folder
    upload.content = file.content;
    if (req.has_file("asf")) upload.asf_content = req.get_file_value("asf").content;
    absl::StatusOr<ReadUpload> read = ReadUploadedFile(upload);
    if (!read.ok()) return SendError(res, read.status());
    std::shared_ptr<const Upload> kept = state_.uploads->Add(std::move(upload));
    const Motion& m = read->motion;
    SendJson(res, 201,
             {{"upload_id", kept->id},
              {"name", kept->name},
              {"fps", m.fps},
              {"num_frames", m.num_frames},
              {"duration_s", m.fps > 0 ? m.num_frames / m.fps : 0.0},
              {"bvh", std::move(read->bvh)},
              {"joint_nodes", std::move(read->joint_nodes)}});
  }

  void PostSearch(const httplib::Request& req, httplib::Response& res) {
    if (absl::Status st = OnlyParams(req, {}); !st.ok()) return SendError(res, st);
    json body;
    try {
      body = json::parse(req.body);
    } catch (const json::parse_error& e) {
      return SendError(res, absl::InvalidArgumentError(absl::StrCat("the body is not JSON: byte ", e.byte, ": ",
                                                                    ParseErrorReason(e.what()))));
    }
    absl::StatusOr<v1::SearchRequest> request =
        SearchRequestFromJson(body, [this](const std::string& id) { return state_.uploads->Find(id); });
    if (!request.ok()) return SendError(res, request.status());
    const auto start = std::chrono::steady_clock::now();
    absl::StatusOr<v1::SearchResponse> response = state_.backend->Search(*request);
    const double elapsed_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    if (!response.ok()) return SendError(res, response.status());
    SendJson(res, 200, SearchResponseJson(*response, [this](const std::string& id) -> std::optional<v1::MotionInfo> {
               // A hit's fps and length from the kept list; null if it cannot be read now.
               absl::StatusOr<std::optional<v1::MotionInfo>> info = state_.motions->Find(id);
               return info.ok() ? *info : std::nullopt;
             }, elapsed_ms));
  }

 private:
  static absl::Status NoMotion(const std::string& id) {
    return absl::NotFoundError(absl::StrCat("no motion '", QuoteForError(id), "' in the index"));
  }

  // "[json.exception.parse_error.101] parse error at line 1, column 2: ..." without its prefix.
  static std::string ParseErrorReason(const std::string& what) {
    const size_t colon = what.find(": ");
    return colon == std::string::npos ? what : what.substr(colon + 2);
  }

  // A take id as a download's file name: letters, digits, '-', '_', '.' kept, anything else '_'.
  static std::string SafeFileName(const std::string& id) {
    std::string out = id;
    for (char& c : out) {
      if (!absl::ascii_isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.') c = '_';
    }
    return out;
  }

  absl::StatusOr<v1::ExportMotionResponse> Export(const httplib::Request& req, const std::string& id) {
    if (absl::Status st = OnlyParams(req, {"frames", "mirror"}); !st.ok()) return st;
    v1::ExportMotionRequest request;
    request.set_motion_id(id);
    if (std::optional<std::string> frames = Param(req, "frames")) {
      absl::StatusOr<v1::FrameRange> range = ParseFramesParam("frames", *frames);
      if (!range.ok()) return range.status();
      *request.mutable_frames() = *range;
    }
    absl::StatusOr<bool> mirror = ParseBoolParam("mirror", Param(req, "mirror"));
    if (!mirror.ok()) return mirror.status();
    request.set_mirror(*mirror);
    return state_.backend->ExportMotion(request);
  }

  const WebOptions options_;
  const WebState state_;
};

// One API route: a method and a path pattern; the pattern's group, if any, is the take id.
struct Route {
  std::string method;
  std::regex path;
  std::function<void(const httplib::Request&, httplib::Response&, const std::string&)> handle;
};

std::vector<Route> ApiRoutes(std::shared_ptr<Api> api) {
  const auto plain = [api](void (Api::*f)(const httplib::Request&, httplib::Response&)) {
    return [api, f](const httplib::Request& req, httplib::Response& res, const std::string&) { ((*api).*f)(req, res); };
  };
  const auto with_id = [api](void (Api::*f)(const httplib::Request&, httplib::Response&, const std::string&)) {
    return [api, f](const httplib::Request& req, httplib::Response& res, const std::string& id) {
      ((*api).*f)(req, res, id);
    };
  };
  return {
      {"GET", std::regex("/api/status"), plain(&Api::Status)},
      {"GET", std::regex("/api/motions"), plain(&Api::ListMotions)},
      // An id may hold '/' (a take indexed from a subfolder, e.g. "asfamc_samples/16_15"; httplib
      // decodes %2F before routing), so the id is the rest of the path and the routes with a
      // suffix come first: the first route that matches with the method wins.
      {"GET", std::regex("/api/motions/(.+)/animation"), with_id(&Api::Animation)},
      {"GET", std::regex("/api/motions/(.+)/export\\.bvh"), with_id(&Api::ExportBvh)},
      {"GET", std::regex("/api/motions/(.+)"), with_id(&Api::GetMotion)},
      {"POST", std::regex("/api/uploads"), plain(&Api::PostUpload)},
      {"POST", std::regex("/api/search"), plain(&Api::PostSearch)},
  };
}

// Every /api/ request, whatever its method: the route it names, or 405
// (with Allow) for a path that takes other methods, or 404.
void DispatchApi(const std::vector<Route>& routes, const httplib::Request& req, httplib::Response& res) {
  const std::string method = req.method == "HEAD" ? "GET" : req.method;
  std::vector<std::string> allowed;
  for (const Route& route : routes) {
    std::smatch match;
    if (!std::regex_match(req.path, match, route.path)) continue;
    if (route.method == method) return route.handle(req, res, match.size() > 1 ? match[1].str() : "");
    if (absl::c_find(allowed, route.method) == allowed.end()) allowed.push_back(route.method);
  }
  if (!allowed.empty()) {
    res.set_header("Allow", absl::StrJoin(allowed, ", "));
    return SendJson(res, 405,
                    ErrorJson("METHOD_NOT_ALLOWED", absl::StrCat(req.method, " '", QuoteForError(req.path), "'",
                                                                 ": this path takes ", absl::StrJoin(allowed, ", "))));
  }
  SendJson(res, 404, ErrorJson("NOT_FOUND", absl::StrCat("no API path '", QuoteForError(req.path), "' (docs/web.md)")));
}

// The file under `root` that a request path names, or nullopt for a path
// that would leave it ("..", a backslash, a NUL) or names no regular file.
std::optional<fs::path> StaticFile(const fs::path& root, const std::string& request_path) {
  std::string relative = request_path == "/" ? "index.html" : request_path.substr(1);
  if (relative.find('\\') != std::string::npos || relative.find('\0') != std::string::npos) return std::nullopt;
  for (absl::string_view part : absl::StrSplit(relative, '/')) {
    if (part.empty() || part == "." || part == "..") return std::nullopt;
  }
  fs::path file = root / relative;
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return std::nullopt;
  return file;
}

void ServeStatic(const fs::path& root, const httplib::Request& req, httplib::Response& res) {
  std::optional<fs::path> file = StaticFile(root, req.path);
  if (!file) {
    res.status = 404;
    res.set_content(absl::StrCat("not found: ", QuoteForError(req.path), "\n"), "text/plain; charset=utf-8");
    return;
  }
  absl::StatusOr<std::string> content = ReadFileToString(file->string(), kMaxStaticFileBytes);
  if (!content.ok()) {
    res.status = 500;
    res.set_content(absl::StrCat(content.status().message(), "\n"), "text/plain; charset=utf-8");
    return;
  }
  res.status = 200;
  // The page and its modules change with each build: the browser asks again rather than guess.
  res.set_header("Cache-Control", "no-cache");
  res.set_header("X-Content-Type-Options", "nosniff");
  SetUncompressedBody(res, *std::move(content), ContentTypeFor(file->string()));
}

// A JSON body for the errors httplib answers by itself (an over-size body,
// a malformed request) under /api/; handlers' own answers are left as they are.
httplib::Server::HandlerResponse HttpLibError(const WebOptions& options, const httplib::Request& req,
                                              httplib::Response& res) {
  if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
  if (!absl::StartsWith(req.path, "/api/")) return httplib::Server::HandlerResponse::Unhandled;
  std::string status = "UNKNOWN";
  std::string message = absl::StrCat("HTTP ", res.status);
  if (res.status == 413) {
    status = "PAYLOAD_TOO_LARGE";
    message = absl::StrCat("the request body is over --max-upload-mb (", options.max_body_bytes >> 20, " MB)");
  } else if (res.status == 400) {
    status = "INVALID_ARGUMENT";
    message = "a malformed HTTP request";
  } else if (res.status == 404) {
    status = "NOT_FOUND";
    message = absl::StrCat("no API path '", QuoteForError(req.path), "' (docs/web.md)");
  }
  res.set_content(ErrorJson(status, message).dump(), "application/json");
  return httplib::Server::HandlerResponse::Handled;
}

}  // namespace

std::string ContentTypeFor(const std::string& path) {
  static const auto* const kTypes = new std::vector<std::pair<std::string, std::string>>{
      {".html", "text/html; charset=utf-8"},  {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"}, {".css", "text/css; charset=utf-8"},
      {".json", "application/json"},         {".map", "application/json"},
      {".svg", "image/svg+xml"},             {".png", "image/png"},
      {".jpg", "image/jpeg"},                {".ico", "image/x-icon"},
      {".wasm", "application/wasm"},         {".txt", "text/plain; charset=utf-8"},
      {".bvh", "text/plain; charset=utf-8"},
  };
  const std::string ext = absl::AsciiStrToLower(fs::path(path).extension().string());
  for (const auto& [e, type] : *kTypes) {
    if (e == ext) return type;
  }
  return "application/octet-stream";
}

void InstallRoutes(const WebOptions& options, const WebState& state, httplib::Server* server) {
  auto api = std::make_shared<Api>(options, state);
  auto routes = std::make_shared<const std::vector<Route>>(ApiRoutes(api));
  const auto dispatch = [routes](const httplib::Request& req, httplib::Response& res) {
    DispatchApi(*routes, req, res);
  };
  const std::string api_paths = "/api/.*";
  server->Get(api_paths, dispatch);
  server->Post(api_paths, dispatch);
  server->Put(api_paths, dispatch);
  server->Patch(api_paths, dispatch);
  server->Delete(api_paths, dispatch);
  server->Options(api_paths, dispatch);
  const fs::path root = options.static_dir;
  server->Get("/.*", [root](const httplib::Request& req, httplib::Response& res) { ServeStatic(root, req, res); });
  server->set_payload_max_length(static_cast<size_t>(options.max_body_bytes));
  server->set_error_handler(httplib::Server::HandlerWithResponse(
      [options](const httplib::Request& req, httplib::Response& res) { return HttpLibError(options, req, res); }));
  server->set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
    std::string what = "unknown exception";
    try {
      std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    SendJson(res, 500, ErrorJson("INTERNAL", absl::StrCat("the web server failed: ", what)));
  });
}

}  // namespace motionsearch::web
