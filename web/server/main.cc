// motionsearch-web: the page and its JSON API (docs/web.md) in front of a
// coordinator (--server) or an index started inside the process (--index).
#include <signal.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include "web/server/http.h"

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/files.h"
#include "common/util/flags.h"
#include "rpc/client.h"
#include "rpc/server_main.h"
#include "rpc/tls.h"
#include "web/server/backend.h"
#include "web/server/embedded_index.h"
#include "web/server/motion_list.h"
#include "web/server/routes.h"
#include "web/server/uploads.h"

namespace motionsearch::web {
namespace {

constexpr int kDefaultMaxUploadMb = 60;

namespace fs = std::filesystem;

flags::VerbSpec Spec() {
  flags::VerbSpec spec{
      "motionsearch-web",
      "(--server HOST:PORT [--tls-ca FILE] [--tls-cert FILE --tls-key FILE] [--token-file FILE] [--insecure]\n"
      "     | --index DIR)\n"
      "    [--listen ADDR] [--port-file FILE] [--https-cert FILE --https-key FILE] [--static-dir DIR]\n"
      "    [--deadline-ms N] [--max-upload-mb N]",
      "Serves the page to search the repository, watch a query and a hit side by side and export a hit\n"
      "as BVH, and its JSON API (docs/web.md). With --server it is a client of a cluster's coordinator,\n"
      "with the client security flags of `motionsearch query --server` (docs/security.md); with --index\n"
      "it starts the index's shards and a coordinator inside itself on loopback ports and talks to them\n"
      "the same way. Every gRPC call has --deadline-ms. Plain HTTP only on a loopback --listen address;\n"
      "any other needs --https-cert and --https-key. Prints 'serving http://HOST:PORT/'. SIGTERM or\n"
      "SIGINT stops it.",
      {{"server", "HOST:PORT", "the cluster's coordinator"},
       {"index", "DIR", "an index folder (motionsearch index --out) to serve from inside the process"},
       {"listen", "ADDR", "HOST:PORT to serve on (default 127.0.0.1:8080; port 0 picks a free one)"},
       {"port-file", "FILE", "write the bound port to FILE (atomically)"},
       {"https-cert", "FILE", "serve HTTPS with this certificate (PEM; with --https-key)"},
       {"https-key", "FILE", "the certificate's private key (PEM)"},
       {"static-dir", "DIR", "the page's files (default: static/ beside the executable)"},
       {"deadline-ms", "N", "the deadline of every gRPC call, ms (default 10000)"},
       {"max-upload-mb", "N", "the largest upload or request body, MB (default and most 60: the request to the "
                               "coordinator must fit its 64 MB message limit)"}},
  };
  for (flags::FlagSpec& f : rpc::RemoteSecurityFlags()) spec.flags.push_back(std::move(f));
  return spec;
}

constexpr flags::Failure Fail{"motionsearch-web"};

struct Listen {
  std::string host;  // as the socket takes it: "::1", not "[::1]"
  std::string shown;  // as a URL shows it: "[::1]"
  int port = 0;
};

absl::StatusOr<Listen> ParseListen(const std::string& address) {
  const size_t colon = address.rfind(':');
  int port = -1;
  if (colon == std::string::npos || colon == 0 || !absl::SimpleAtoi(address.substr(colon + 1), &port) || port < 0 ||
      port > 65535) {
    return absl::InvalidArgumentError(absl::StrCat("--listen: expected HOST:PORT, found '", address, "'"));
  }
  Listen out;
  out.shown = address.substr(0, colon);
  out.host = out.shown;
  if (out.host.size() >= 2 && out.host.front() == '[' && out.host.back() == ']') {
    out.host = out.host.substr(1, out.host.size() - 2);
  }
  out.port = port;
  return out;
}

std::string DefaultStaticDir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return "static";
  return (exe.parent_path() / "static").string();
}

absl::Status ParseBounded(const flags::Args& args, const std::string& flag, int lo, int hi, int* out) {
  std::optional<std::string> v = args.Get(flag);
  if (!v) return absl::OkStatus();
  if (!absl::SimpleAtoi(*v, out) || *out < lo || *out > hi) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, " takes a whole number from ", lo, " to ", hi));
  }
  return absl::OkStatus();
}

// The HTTP server the flags ask for: HTTPS with --https-cert and --https-key,
// else plain HTTP, which only a loopback address may serve.
absl::StatusOr<std::unique_ptr<httplib::Server>> MakeHttpServer(const flags::Args& args, const Listen& listen) {
  if (args.Has("https-cert") != args.Has("https-key")) {
    return absl::InvalidArgumentError("--https-cert and --https-key go together");
  }
  if (!args.Has("https-cert")) {
    if (!rpc::IsLoopbackHost(listen.shown)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "--listen ", listen.shown, ":", listen.port,
          " is not a loopback address: plain HTTP is served on loopback only (the page's uploads and the cluster's "
          "answers would cross the network in the clear); give --https-cert and --https-key to serve HTTPS"));
    }
    return std::make_unique<httplib::Server>();
  }
  const std::string cert = *args.Get("https-cert"), key = *args.Get("https-key");
  for (const std::string& file : {cert, key}) {
    if (absl::StatusOr<std::string> text = ReadFileToString(file, int64_t{1} << 20); !text.ok()) return text.status();
  }
  auto server = std::make_unique<httplib::SSLServer>(cert.c_str(), key.c_str());
  if (!server->is_valid()) {
    return absl::InvalidArgumentError(absl::StrCat("--https-cert ", cert, " and --https-key ", key,
                                                   ": not a PEM certificate and its private key"));
  }
  return server;
}

int Run(const flags::Args* args) {
  if (args->Has("server") == args->Has("index")) return Fail("give exactly one of --server HOST:PORT and --index DIR (see --help)", 2);
  absl::StatusOr<Listen> listen = ParseListen(args->Get("listen").value_or("127.0.0.1:8080"));
  if (!listen.ok()) return Fail(listen.status().message(), 2);
  const std::string static_dir = args->Get("static-dir").value_or(DefaultStaticDir());
  if (std::error_code ec; !fs::is_directory(static_dir, ec)) {
    return Fail(absl::StrCat("--static-dir ", static_dir,
                             " is not a folder: build the page (it is built to static/ beside this program) or give "
                             "--static-dir DIR"),
                2);
  }
  rpc::RemoteOptions remote;
  if (absl::Status st = ParseBounded(*args, "deadline-ms", 1, 3'600'000, &remote.deadline_ms); !st.ok()) {
    return Fail(st.message(), 2);
  }
  // An upload travels to the coordinator inside one gRPC message, which the
  // servers cap at rpc::kDefaultMaxMessageMb unless told otherwise: a larger
  // upload could be accepted here only to fail there.
  int max_upload_mb = kDefaultMaxUploadMb;
  if (absl::Status st = ParseBounded(*args, "max-upload-mb", 1, kDefaultMaxUploadMb, &max_upload_mb); !st.ok()) {
    return Fail(st.message(), 2);
  }
  absl::StatusOr<std::unique_ptr<httplib::Server>> http = MakeHttpServer(*args, *listen);
  if (!http.ok()) return Fail(http.status().message(), 2);

  WebOptions options;
  options.static_dir = static_dir;
  options.max_body_bytes = int64_t{max_upload_mb} << 20;
  std::unique_ptr<EmbeddedCluster> embedded;
  if (std::optional<std::string> dir = args->Get("index")) {
    for (const char* flag : {"tls-ca", "tls-cert", "tls-key", "insecure", "token-file"}) {
      if (args->Has(flag)) return Fail(absl::StrCat("--", flag, " goes with --server: --index serves its own cluster on loopback"), 2);
    }
    absl::StatusOr<std::unique_ptr<EmbeddedCluster>> started = EmbeddedCluster::Start(*dir);
    if (!started.ok()) return Fail(started.status().message());
    embedded = *std::move(started);
    remote.server = embedded->coordinator_address();
    remote.security.insecure = true;  // the process's own loopback servers
    options.backend_mode = "index";
    options.backend_target = *dir;
    absl::FPrintF(stderr, "motionsearch-web: index %s, %d shards, coordinator on %s\n", *dir, embedded->num_shards(),
                  remote.server);
  } else {
    remote.server = *args->Get("server");
    if (absl::Status st = rpc::RemoteSecurityFromArgs(*args, &remote); !st.ok()) return Fail(st.message(), 2);
    options.backend_mode = "server";
    options.backend_target = remote.server;
  }
  absl::StatusOr<std::unique_ptr<Backend>> backend = Backend::Connect(remote);
  if (!backend.ok()) return Fail(backend.status().message(), 2);
  MotionList motions(backend->get());
  UploadStore uploads;
  InstallRoutes(options, {backend->get(), &motions, &uploads}, http->get());

  httplib::Server& server = **http;
  int port = listen->port;
  if (port == 0) {
    port = server.bind_to_any_port(listen->host);
    if (port <= 0) return Fail(absl::StrCat("cannot listen on ", listen->shown, ":0"));
  } else if (!server.bind_to_port(listen->host, port)) {
    return Fail(absl::StrCat("cannot listen on ", listen->shown, ":", port, " (in use, or not an address of this machine)"));
  }
  if (std::optional<std::string> port_file = args->Get("port-file")) {
    if (absl::Status st = WriteFileAtomically(*port_file, absl::StrCat(port, "\n")); !st.ok()) return Fail(st.message());
  }
  absl::PrintF("serving %s://%s:%d/\n", args->Has("https-cert") ? "https" : "http", listen->shown, port);
  std::fflush(stdout);

  std::thread serving([&server] { server.listen_after_bind(); });
  // The shutdown signals were blocked in every thread before any started (rpc::ServerMain).
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  int signal_number = 0;
  while (sigwait(&signals, &signal_number) != 0) {
  }
  absl::FPrintF(stderr, "motionsearch-web: signal %d: shutting down\n", signal_number);
  server.stop();
  serving.join();
  return 0;
}

}  // namespace
}  // namespace motionsearch::web

int main(int argc, char** argv) {
  return motionsearch::rpc::ServerMain(argc, argv, motionsearch::web::Spec, motionsearch::web::Run);
}
