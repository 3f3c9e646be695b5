#include "rpc/serve.h"

#include <pthread.h>
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <tuple>

#include <grpcpp/create_channel.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/security/server_credentials.h>
#include <grpcpp/impl/server_builder_option.h>
#include <grpcpp/impl/server_builder_plugin.h>
#include <grpcpp/resource_quota.h>
#include <grpcpp/server_builder.h>
#include <grpcpp/support/channel_arguments.h>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/util/files.h"
#include "rpc/metrics.h"

namespace motionsearch::rpc {
namespace {

constexpr int kMaxMessageMbLimit = 2047;  // the byte count must fit an int

sigset_t ShutdownSignals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  return set;
}

// "HOST:PORT" split at the last colon ("[::1]:0" keeps its brackets).
struct HostPort {
  std::string host;
  int port = 0;
};
absl::StatusOr<HostPort> SplitListenAddress(const std::string& address) {
  const size_t colon = address.rfind(':');
  HostPort hp;
  if (colon == std::string::npos || colon == 0 || !absl::SimpleAtoi(address.substr(colon + 1), &hp.port) ||
      hp.port < 0 || hp.port > 65535) {
    return absl::InvalidArgumentError(
        absl::StrCat("--listen: expected HOST:PORT (port 0 for any free one), found '", address, "'"));
  }
  hp.host = address.substr(0, colon);
  return hp;
}

int MessageBytes(int mb) { return mb * (1 << 20); }

// Linking gRPC's reflection library registers its plugin with every
// ServerBuilder (a static initializer), so reflection is on unless removed:
// this option takes it out of the builder's plugins.
class WithoutReflection final : public grpc::ServerBuilderOption {
 public:
  void UpdateArguments(grpc::ChannelArguments*) override {}
  void UpdatePlugins(std::vector<std::unique_ptr<grpc::ServerBuilderPlugin>>* plugins) override {
    std::erase_if(*plugins, [](const std::unique_ptr<grpc::ServerBuilderPlugin>& p) {
      return dynamic_cast<grpc::reflection::ProtoServerReflectionPlugin*>(p.get()) != nullptr;
    });
  }
};

// The credentials of `security` with its call checks; plaintext only on loopback, and loudly.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> ServerCredentialsFor(const ServeOptions& options,
                                                                              const std::string& host) {
  const ServerSecurity& security = options.security;
  if (security.insecure) {
    if (!IsLoopbackHost(host)) {
      return absl::InvalidArgumentError(absl::StrCat("plaintext (insecure) serving is allowed only on a loopback address, not on '",
                                                     host, "' (docs/security.md)"));
    }
    absl::FPrintF(stderr,
                  "WARNING: INSECURE: serving plaintext gRPC on %s with no TLS and no authentication; anyone who can "
                  "reach this address can call it (loopback only; docs/security.md)\n",
                  options.listen);
  }
  absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> credentials = MakeServerCredentials(security);
  if (!credentials.ok()) return credentials.status();
  if (!security.insecure) {
    // One line that says what the server checks, for whoever reads its log.
    std::string what = absl::StrCat("security: TLS with ", security.cert_file, " (reread every ",
                                    security.reload_interval_s, " s)");
    if (!security.client_ca_file.empty()) absl::StrAppend(&what, "; client certificates of ", security.client_ca_file);
    if (!security.allowed_client_identities.empty()) {
      absl::StrAppend(&what, "; identities allowed: ", absl::StrJoin(security.allowed_client_identities, ", "));
    }
    if (options.tokens != nullptr) absl::StrAppend(&what, "; bearer tokens from ", security.auth_token_file);
    absl::StrAppend(&what, "; reflection ", security.reflection ? "on" : "off");
    absl::FPrintF(stderr, "%s\n", what);
  }
  if (options.tokens != nullptr || !security.allowed_client_identities.empty()) {
    // Plaintext credentials cannot carry a processor: ServerSecurityFromArgs
    // refuses tokens and identities without TLS, and so does this.
    if (security.insecure) return absl::InvalidArgumentError("bearer tokens and client identities need TLS");
    (*credentials)
        ->SetAuthMetadataProcessor(std::make_shared<CallGuard>(options.tokens, security.allowed_client_identities));
  }
  return credentials;
}

}  // namespace

std::vector<flags::FlagSpec> ServeFlags() {
  std::vector<flags::FlagSpec> flags = {
      {"listen", "ADDR", "HOST:PORT to listen on; port 0 picks a free one (default 127.0.0.1:0)"},
      {"port-file", "FILE", "write the bound port to FILE (atomically) once serving"},
      {"max-message-mb", "N", absl::StrCat("largest message received or sent, MB (default ", kDefaultMaxMessageMb, ")")},
      {"metrics-listen", "ADDR",
       "serve Prometheus metrics on http://HOST:PORT/metrics; port 0 picks a free one (default: off; "
       "docs/observability.md)"},
      {"metrics-port-file", "FILE", "write the bound metrics port to FILE (atomically)"},
      {"max-streams-per-connection", "N", "concurrent calls one connection may have open (default 64)"},
      {"transport-memory-mb", "N", "memory gRPC's transport may use for all connections, MB (default 256)"},
      {"max-threads", "N", "most threads serving calls (default 128)"},
      {"max-connection-age-ms", "N", "connections are asked to go away after this long (default 60000; docs/limits.md)"},
      {"connection-age-grace-ms", "N", "then closed this long after, unfinished calls and all (default 30000)"}};
  for (flags::FlagSpec& f : ServerSecurityFlags()) flags.push_back(std::move(f));
  return flags;
}

absl::StatusOr<ServeOptions> ServeOptionsFromArgs(const flags::Args& args) {
  ServeOptions options;
  if (std::optional<std::string> v = args.Get("listen")) options.listen = *v;
  absl::StatusOr<HostPort> hp = SplitListenAddress(options.listen);
  if (!hp.ok()) return hp.status();
  if (std::optional<std::string> v = args.Get("port-file")) options.port_file = *v;
  if (std::optional<std::string> v = args.Get("max-message-mb");
      v && (!absl::SimpleAtoi(*v, &options.max_message_mb) || options.max_message_mb < 1 ||
            options.max_message_mb > kMaxMessageMbLimit)) {
    return absl::InvalidArgumentError(absl::StrCat("--max-message-mb takes a whole number from 1 to ", kMaxMessageMbLimit));
  }
  if (std::optional<std::string> v = args.Get("metrics-listen")) {
    if (!SplitListenAddress(*v).ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--metrics-listen: expected HOST:PORT (port 0 for any free one), found '", *v, "'"));
    }
    options.metrics_listen = *v;
  }
  if (std::optional<std::string> v = args.Get("metrics-port-file")) options.metrics_port_file = *v;
  if (!options.metrics_port_file.empty() && options.metrics_listen.empty()) {
    return absl::InvalidArgumentError("--metrics-port-file needs --metrics-listen");
  }
  absl::StatusOr<ServerSecurity> security = ServerSecurityFromArgs(args, hp->host);
  if (!security.ok()) return security.status();
  options.security = *std::move(security);
  if (!options.security.auth_token_file.empty()) {
    absl::StatusOr<std::shared_ptr<TokenStore>> tokens = TokenStore::Load(options.security.auth_token_file);
    if (!tokens.ok()) return absl::InvalidArgumentError(absl::StrCat("--auth-token-file: ", tokens.status().message()));
    options.tokens = *std::move(tokens);
  }
  for (const auto& [flag, field, max] : {std::tuple{"max-streams-per-connection", &options.max_streams_per_connection, 100000},
                                         std::tuple{"transport-memory-mb", &options.transport_memory_mb, 1000000},
                                         std::tuple{"max-threads", &options.max_threads, 100000},
                                         std::tuple{"max-connection-age-ms", &options.max_connection_age_ms, 86400000},
                                         std::tuple{"connection-age-grace-ms", &options.connection_age_grace_ms, 86400000}}) {
    std::optional<std::string> v = args.Get(flag);
    if (v && (!absl::SimpleAtoi(*v, field) || *field < 1 || *field > max)) {
      return absl::InvalidArgumentError(absl::StrCat("--", flag, " takes a whole number from 1 to ", max));
    }
  }
  return options;
}

void BlockShutdownSignals() {
  const sigset_t set = ShutdownSignals();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  // A peer that goes away mid-write must not kill the process.
  signal(SIGPIPE, SIG_IGN);
}

absl::StatusOr<StartedServer> StartServer(const ServeOptions& options, const std::vector<NamedService>& services) {
  absl::StatusOr<HostPort> hp = SplitListenAddress(options.listen);
  if (!hp.ok()) return hp.status();
  absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> credentials = ServerCredentialsFor(options, hp->host);
  if (!credentials.ok()) return credentials.status();
  grpc::EnableDefaultHealthCheckService(true);
  if (options.security.reflection) grpc::reflection::InitProtoReflectionServerBuilderPlugin();

  grpc::ServerBuilder builder;
  if (!options.security.reflection) builder.SetOption(std::make_unique<WithoutReflection>());
  int port = 0;
  builder.AddListeningPort(options.listen, *credentials, &port);
  builder.SetMaxReceiveMessageSize(MessageBytes(options.max_message_mb));
  builder.SetMaxSendMessageSize(MessageBytes(options.max_message_mb));
  // gRPC sets SO_REUSEPORT by default, which lets a second server bind the
  // same port silently and take half of its calls; a clash must fail instead.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  ApplyServerLimits(&builder, options);
  for (const NamedService& s : services) builder.RegisterService(s.service);
  if (options.metrics != nullptr && options.metrics->serving()) {
    std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
    std::vector<std::string> names;
    for (const NamedService& s : services) names.push_back(s.name);
    interceptors.push_back(options.metrics->NewInterceptorFactory(names));
    builder.experimental().SetInterceptorCreators(std::move(interceptors));
  }

  StartedServer out;
  out.server = builder.BuildAndStart();
  if (out.server == nullptr || port == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", options.listen,
                                               " (in use, or not an address of this machine)"));
  }
  out.port = port;
  out.address = absl::StrCat(hp->host, ":", port);
  grpc::HealthCheckServiceInterface* health = out.server->GetHealthCheckService();
  if (health != nullptr) {
    health->SetServingStatus(true);
    for (const NamedService& s : services) health->SetServingStatus(s.name, true);
  }
  return out;
}

void ApplyServerLimits(grpc::ServerBuilder* builder, const ServeOptions& options) {
  builder->AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, options.max_streams_per_connection);
  // One quota for every connection's buffers: past it gRPC reads less and
  // refuses new calls instead of growing (and the threads bound the
  // synchronous server's pool).
  grpc::ResourceQuota quota("motionsearch-transport");
  quota.Resize(static_cast<size_t>(options.transport_memory_mb) << 20);
  quota.SetMaxThreads(options.max_threads);
  builder->SetResourceQuota(quota);
  builder->AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_MS, options.max_connection_age_ms);
  builder->AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_GRACE_MS, options.connection_age_grace_ms);
  // A peer that connects and never finishes the handshake is dropped.
  builder->AddChannelArgument(GRPC_ARG_SERVER_HANDSHAKE_TIMEOUT_MS, 10000);
  // Pings find peers that vanished without closing (their calls then end).
  builder->AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, 60000);
  builder->AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 20000);
}

namespace {

// Sets the named services' health from `readiness` (always ready without one).
void UpdateReadiness(grpc::Server* server, const std::vector<NamedService>& services, const Readiness* readiness) {
  grpc::HealthCheckServiceInterface* health = server->GetHealthCheckService();
  if (readiness == nullptr || health == nullptr) return;
  const bool ready = readiness->ready();
  for (const NamedService& s : services) health->SetServingStatus(s.name, ready);
}

// Waits for a shutdown signal, updating readiness every interval meanwhile. Returns the signal.
int WaitForShutdown(grpc::Server* server, const std::vector<NamedService>& services, const Readiness* readiness) {
  const sigset_t set = ShutdownSignals();
  if (readiness == nullptr) {
    int signal_number = 0;
    while (sigwait(&set, &signal_number) != 0) {
    }
    return signal_number;
  }
  const auto ms = readiness->interval.count();
  const timespec interval{static_cast<time_t>(ms / 1000), static_cast<long>(ms % 1000) * 1000000};
  while (true) {
    const int signal_number = sigtimedwait(&set, nullptr, &interval);
    if (signal_number > 0) return signal_number;
    UpdateReadiness(server, services, readiness);
  }
}

}  // namespace

absl::Status ServeUntilSignal(const ServeOptions& options, const std::vector<NamedService>& services,
                              const Readiness* readiness) {
  absl::StatusOr<StartedServer> started = StartServer(options, services);
  if (!started.ok()) return started.status();
  // Before the port file: whoever waits for it finds the readiness already set.
  UpdateReadiness(started->server.get(), services, readiness);
  if (!options.port_file.empty()) {
    if (absl::Status st = WriteFileAtomically(options.port_file, absl::StrCat(started->port, "\n")); !st.ok()) {
      started->server->Shutdown(std::chrono::system_clock::now());
      return st;
    }
  }
  absl::PrintF("listening on %s\n", started->address);
  std::fflush(stdout);

  const int signal_number = WaitForShutdown(started->server.get(), services, readiness);
  absl::FPrintF(stderr, "signal %d: shutting down\n", signal_number);
  if (grpc::HealthCheckServiceInterface* health = started->server->GetHealthCheckService()) health->Shutdown();
  started->server->Shutdown(std::chrono::system_clock::now() + std::chrono::milliseconds(options.shutdown_grace_ms));
  started->server->Wait();
  return absl::OkStatus();
}

std::shared_ptr<grpc::Channel> MakeChannel(const std::string& address, int max_message_mb) {
  return MakeChannel(address, grpc::InsecureChannelCredentials(), max_message_mb);
}

std::shared_ptr<grpc::Channel> MakeChannel(const std::string& address,
                                           std::shared_ptr<grpc::ChannelCredentials> credentials, int max_message_mb) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(MessageBytes(max_message_mb));
  args.SetMaxSendMessageSize(MessageBytes(max_message_mb));
  // Reconnect soon after a failure (a restarted replica is used again within
  // a second), but give each attempt time to finish: gRPC takes the "min
  // reconnect backoff" as the least time a connection attempt may take, and
  // at 100 ms a loaded machine or a slow TLS link failed attempts that were
  // only slow ("handshaker shutdown"). A replica that accepts but never
  // answers is bounded by the calls' own deadlines, not by this.
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 5000);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 1000);
  return grpc::CreateCustomChannel(address, credentials, args);
}

}  // namespace motionsearch::rpc
