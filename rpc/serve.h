// What every motion-search server process does around its services: flags
// for the listen address, the port file and the message size; a grpc::Server
// with the standard health service (grpc.health.v1) and server reflection;
// the bound port written to a file and printed; and a graceful exit on
// SIGTERM or SIGINT (health NOT_SERVING, no new calls, in-flight calls get a
// few seconds to finish, exit 0). Also the channel settings clients share.
//
// Signals are taken by sigwait on the serving thread, never in a handler:
// BlockShutdownSignals must run first thing in main, before any thread
// starts, so that every thread inherits the blocked mask.
#ifndef MOTIONSEARCH_RPC_SERVE_H_
#define MOTIONSEARCH_RPC_SERVE_H_

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <grpcpp/channel.h>
#include <grpcpp/impl/service_type.h>
#include <grpcpp/server.h>
#include <grpcpp/server_builder.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/util/flags.h"
#include "rpc/auth.h"
#include "rpc/tls.h"

namespace motionsearch::rpc {

class ServerMetrics;  // rpc/metrics.h

inline constexpr int kDefaultMaxMessageMb = 64;

struct ServeOptions {
  std::string listen = "127.0.0.1:0";  // HOST:PORT; port 0 picks a free one
  std::string port_file;               // "" for none
  int max_message_mb = kDefaultMaxMessageMb;
  int shutdown_grace_ms = 5000;        // how long in-flight calls may still run
  std::string metrics_listen;          // HOST:PORT for /metrics; "" for none
  std::string metrics_port_file;       // "" for none
  // Not owned (StartMetrics in rpc/metrics.h makes it). When it serves, every
  // call is counted and timed by an interceptor.
  ServerMetrics* metrics = nullptr;
  ServerSecurity security;             // TLS, client checks, reflection (rpc/tls.h)
  std::shared_ptr<TokenStore> tokens;  // from security.auth_token_file; null for none
  // Transport limits (ApplyServerLimits, docs/limits.md).
  int max_streams_per_connection = 64;     // --max-streams-per-connection
  int transport_memory_mb = 256;           // --transport-memory-mb: gRPC's ResourceQuota
  int max_threads = 128;                   // --max-threads: the synchronous server's threads
  // --max-connection-age-ms and --connection-age-grace-ms: a connection is
  // told to go away after its age and closed after the grace, so that no
  // request, finished or not, holds its memory longer than their sum.
  int max_connection_age_ms = 60000;
  int connection_age_grace_ms = 30000;
};

// --listen, --port-file, --max-message-mb, --metrics-listen,
// --metrics-port-file, the security flags (ServerSecurityFlags) and the
// transport limits, for a server's flag spec.
std::vector<flags::FlagSpec> ServeFlags();
// The ServeFlags values; InvalidArgument for a listen address that is not
// HOST:PORT, a message size outside 1..2047 MB, or security flags that
// break the rule (TLS, or --insecure on loopback; docs/security.md).
absl::StatusOr<ServeOptions> ServeOptionsFromArgs(const flags::Args& args);

// The transport limits of `options` on `builder`: concurrent streams per
// connection (HTTP/2 SETTINGS), a ResourceQuota bounding the transport's
// memory and the synchronous server's threads, the maximum connection age and
// its grace (the read timeout for unfinished requests: gRPC 1.51 has no
// per-stream one), a handshake timeout and keepalive pings that find dead peers.
void ApplyServerLimits(grpc::ServerBuilder* builder, const ServeOptions& options);

// Blocks SIGTERM and SIGINT in the calling thread (and so in every thread it
// starts later), for ServeUntilSignal to take; ignores SIGPIPE.
void BlockShutdownSignals();

// A service and its full name ("motionsearch.v1.ShardService"), which the
// health service reports as well as the overall "" status. Not owned.
struct NamedService {
  grpc::Service* service;
  std::string name;
};

struct StartedServer {
  std::unique_ptr<grpc::Server> server;
  int port = 0;
  std::string address;  // HOST:PORT as bound
};

// Builds and starts a server with health (and reflection if asked), with
// the credentials and call checks of `options.security`; plaintext on a
// non-loopback address is refused (InvalidArgument), and plaintext on
// loopback is warned about on stderr. Unavailable when the address cannot
// be bound.
absl::StatusOr<StartedServer> StartServer(const ServeOptions& options, const std::vector<NamedService>& services);

// Readiness beyond listening: `ready` is asked at start and every
// `interval` on the serving thread; the named services report SERVING to
// grpc.health.v1 only while it says yes (the overall "" status stays
// SERVING: the process is alive). `ready` must return within about a second.
struct Readiness {
  std::function<bool()> ready;
  std::chrono::milliseconds interval{2000};
};

// StartServer, then the port file (written atomically) and "listening on
// HOST:PORT" on stdout; waits for SIGTERM or SIGINT and shuts down
// gracefully. OK after a clean shutdown. `services` must outlive the call;
// `readiness` may be null (always ready).
absl::Status ServeUntilSignal(const ServeOptions& options, const std::vector<NamedService>& services,
                              const Readiness* readiness = nullptr);

// A client channel to `address` with `credentials` (MakeChannelCredentials,
// rpc/tls.h), the message size limit of a server and a short reconnect
// backoff (100 ms, at most 1 s), so that a restarted server is used again
// within about a second.
std::shared_ptr<grpc::Channel> MakeChannel(const std::string& address,
                                           std::shared_ptr<grpc::ChannelCredentials> credentials,
                                           int max_message_mb = kDefaultMaxMessageMb);
// The same in plaintext: for tests and tools that talk to servers they
// started on loopback with --insecure.
std::shared_ptr<grpc::Channel> MakeChannel(const std::string& address, int max_message_mb = kDefaultMaxMessageMb);

}  // namespace motionsearch::rpc

#endif  // MOTIONSEARCH_RPC_SERVE_H_
