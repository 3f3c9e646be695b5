// Transport security of the servers and their clients (docs/security.md):
// TLS from certificate files that are watched and reloaded when they change,
// mutual TLS when a client CA is given, and the one plaintext case allowed,
// an explicit --insecure on a loopback address.
//
// Reload: gRPC's FileWatcherCertificateProvider rereads the files every
// `reload_interval_s`; new connections get the new certificate, connections
// already open keep the one they started with. Replace a key and its
// certificate together (write both, then rename, or swap a symlinked
// folder), else a handshake may see a key that does not match.
#ifndef MOTIONSEARCH_RPC_TLS_H_
#define MOTIONSEARCH_RPC_TLS_H_

#include <memory>
#include <string>
#include <vector>

#include <grpcpp/security/credentials.h>
#include <grpcpp/security/server_credentials.h>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/util/flags.h"

namespace motionsearch::rpc {

inline constexpr int kDefaultTlsReloadSeconds = 60;

// What a server asks of its transport and callers.
// The struct's default is plaintext, for servers started in-process on
// loopback by tests; the command line has no default (ServerSecurityFromArgs).
struct ServerSecurity {
  bool insecure = true;             // --insecure: plaintext (loopback only)
  std::string cert_file, key_file;  // --tls-cert, --tls-key: the server's identity
  std::string client_ca_file;       // --tls-client-ca: require client certificates from this CA
  // --allowed-client-identity: with client certificates, only these names
  // (a SAN or the CN) may call anything but the health service.
  std::vector<std::string> allowed_client_identities;
  std::string auth_token_file;  // --auth-token-file: bearer tokens (rpc/auth.h)
  bool reflection = false;      // --reflection
  int reload_interval_s = kDefaultTlsReloadSeconds;  // --tls-reload-s
};

// The flags above, for a server's flag spec.
std::vector<flags::FlagSpec> ServerSecurityFlags();
// Their values, checked against the rule: TLS (--tls-cert and --tls-key),
// or --insecure with a loopback `listen_host`; InvalidArgument naming the
// flag otherwise. The files are checked now: readable PEM, a key that
// belongs to its certificate, a certificate in force (not expired).
absl::StatusOr<ServerSecurity> ServerSecurityFromArgs(const flags::Args& args, absl::string_view listen_host);

// 127.0.0.0/8, ::1 (bracketed or not) and localhost.
bool IsLoopbackHost(absl::string_view host);
// The host part of HOST:PORT ("[::1]:5" gives "[::1]"); the whole text without a colon.
std::string HostOf(absl::string_view address);

// The server's credentials for `security`, without any call check (rpc/auth.h adds those).
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(const ServerSecurity& security);

// What a client uses to reach a server.
struct ClientSecurity {
  bool insecure = false;            // plaintext (refused for a non-loopback address)
  std::string ca_file;              // the CA the server's certificate must chain to; "" = the system's roots
  std::string cert_file, key_file;  // the client's own identity, for servers that require one
  int reload_interval_s = kDefaultTlsReloadSeconds;
};

// Client flags under a prefix: PREFIX-tls-ca, PREFIX-tls-cert, PREFIX-tls-key
// and PREFIX-insecure ("" gives --tls-ca ..., "shard" gives --shard-tls-ca ...).
// `whom` names the server in the help text.
std::vector<flags::FlagSpec> ClientSecurityFlags(const std::string& prefix, const std::string& whom);
// Their values; `require_choice` makes "neither TLS flags nor --insecure"
// an error (the coordinator's shard flags), else it means TLS with the
// system's roots.
absl::StatusOr<ClientSecurity> ClientSecurityFromArgs(const flags::Args& args, const std::string& prefix,
                                                      bool require_choice);
// The channel credentials for `security` towards `addresses`: InvalidArgument
// for plaintext to a non-loopback address or an unreadable file.
absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> MakeChannelCredentials(
    const ClientSecurity& security, const std::vector<std::string>& addresses);

}  // namespace motionsearch::rpc

#endif  // MOTIONSEARCH_RPC_TLS_H_
