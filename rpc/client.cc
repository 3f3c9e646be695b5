#include "rpc/client.h"

#include <chrono>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/util/files.h"
#include "proto/wire.h"
#include "rpc/serve.h"

namespace motionsearch::rpc {

std::vector<flags::FlagSpec> RemoteSecurityFlags() {
  std::vector<flags::FlagSpec> flags = ClientSecurityFlags("", "the server");
  flags.push_back({"token-file", "FILE", "send the bearer token in FILE's first line (a server's --auth-token-file)"});
  return flags;
}

absl::Status RemoteSecurityFromArgs(const flags::Args& args, RemoteOptions* remote) {
  absl::StatusOr<ClientSecurity> security = ClientSecurityFromArgs(args, "", /*require_choice=*/false);
  if (!security.ok()) return security.status();
  remote->security = *std::move(security);
  if (std::optional<std::string> path = args.Get("token-file")) {
    if (remote->security.insecure) {
      return absl::InvalidArgumentError("--token-file needs TLS: a token sent in plaintext can be read on the way");
    }
    absl::StatusOr<std::string> text = ReadFileToString(*path, int64_t{1} << 16);
    if (!text.ok()) return absl::InvalidArgumentError(absl::StrCat("--token-file: ", text.status().message()));
    std::vector<absl::string_view> lines = absl::StrSplit(*text, '\n');
    absl::string_view first = absl::StripAsciiWhitespace(lines[0]);
    // A line of a server's token file ("TOKEN admin") works too: the token is its first word.
    remote->token = std::string(first.substr(0, first.find_first_of(" \t")));
    if (remote->token.empty()) {
      return absl::InvalidArgumentError(absl::StrCat("--token-file: ", *path, " has no token on its first line"));
    }
  }
  return absl::OkStatus();
}

std::unique_ptr<grpc::ClientContext> ContextFor(const RemoteOptions& remote) {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(remote.deadline_ms));
  if (!remote.token.empty()) context->AddMetadata("authorization", absl::StrCat("Bearer ", remote.token));
  return context;
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> ChannelFor(const RemoteOptions& remote) {
  absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials =
      MakeChannelCredentials(remote.security, {remote.server});
  if (!credentials.ok()) return credentials.status();
  return MakeChannel(remote.server, *credentials);
}

absl::Status WithServer(const std::string& server, const grpc::Status& status) {
  const absl::Status st = wire::FromGrpcStatus(status);
  return absl::Status(st.code(), absl::StrCat(server, ": ", absl::StatusCodeToString(st.code()), ": ", st.message()));
}

}  // namespace motionsearch::rpc
