// What every client of a cluster's public server shares (`motionsearch query
// --server`, `status`, `health`, `motionsearch-web --server`): the client
// security flags, one channel per target over TLS unless --insecure
// (docs/security.md), and a context per call with its deadline and the
// bearer token. Thread-compatible.
#ifndef MOTIONSEARCH_RPC_CLIENT_H_
#define MOTIONSEARCH_RPC_CLIENT_H_

#include <memory>
#include <string>
#include <vector>

#include <grpcpp/channel.h>
#include <grpcpp/client_context.h>
#include <grpcpp/support/status.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/util/flags.h"
#include "rpc/tls.h"

namespace motionsearch::rpc {

struct RemoteOptions {
  std::string server;  // HOST:PORT
  int deadline_ms = 10000;
  // TLS by default (the system's roots unless --tls-ca); --insecure for plaintext to loopback.
  ClientSecurity security;
  std::string token;  // sent as "authorization: Bearer TOKEN" when not empty
};

// --tls-ca, --tls-cert, --tls-key, --insecure and --token-file (docs/security.md).
std::vector<flags::FlagSpec> RemoteSecurityFlags();
// Their values into `remote`; the token is read from its file (first line).
absl::Status RemoteSecurityFromArgs(const flags::Args& args, RemoteOptions* remote);

// A channel to remote.server with remote.security's credentials (MakeChannel, rpc/serve.h).
absl::StatusOr<std::shared_ptr<grpc::Channel>> ChannelFor(const RemoteOptions& remote);
// A context for one call: now + remote.deadline_ms, and the token if any.
std::unique_ptr<grpc::ClientContext> ContextFor(const RemoteOptions& remote);
// A failed call as "SERVER: CODE: message", with the call's code.
absl::Status WithServer(const std::string& server, const grpc::Status& status);

}  // namespace motionsearch::rpc

#endif  // MOTIONSEARCH_RPC_CLIENT_H_
