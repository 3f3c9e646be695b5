// Who may call a server (docs/security.md): bearer tokens from a file, and
// the names a client certificate must carry. Checked by gRPC before a call
// reaches a service (an AuthMetadataProcessor on the TLS credentials), so a
// refused call costs no handler; the health service stays open to everyone
// (Kubernetes probes, load balancers).
//
// Token file: one token per line, optionally followed by a scope, "admin"
// being the only one (it may see server paths, source_path). Blank lines
// and lines starting with '#' are skipped. Tokens are at least 16
// characters. The file is reread when its modification time or size
// changes (checked at most once a second, on a call); a reread that fails
// keeps the tokens in force and says so on stderr.
#ifndef MOTIONSEARCH_RPC_AUTH_H_
#define MOTIONSEARCH_RPC_AUTH_H_

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <grpcpp/security/auth_metadata_processor.h>
#include <grpcpp/server_context.h>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"

namespace motionsearch::rpc {

inline constexpr size_t kMinTokenLength = 16;

enum class TokenScope { kUser, kAdmin };

// The tokens of the file (see above), parsed; `source` names it in errors.
struct TokenEntry {
  std::string token;
  TokenScope scope = TokenScope::kUser;
};
absl::StatusOr<std::vector<TokenEntry>> ParseTokenFile(absl::string_view text, absl::string_view source);

// A token file, reread on change. Thread-safe.
class TokenStore {
 public:
  static absl::StatusOr<std::shared_ptr<TokenStore>> Load(const std::string& path);
  // The scope of `token`, or nullopt if it is not one of the file's.
  // Compares in time independent of where a token differs.
  std::optional<TokenScope> ScopeOf(absl::string_view token);

 private:
  explicit TokenStore(std::string path) : path_(std::move(path)) {}
  void ReloadIfChanged();

  const std::string path_;
  absl::Mutex mu_;
  std::vector<TokenEntry> tokens_ ABSL_GUARDED_BY(mu_);
  int64_t mtime_ns_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t size_ ABSL_GUARDED_BY(mu_) = -1;
  std::chrono::steady_clock::time_point next_check_ ABSL_GUARDED_BY(mu_);
};

// The token of an "authorization: Bearer TOKEN" value; nullopt for another scheme.
std::optional<absl::string_view> BearerToken(absl::string_view authorization);

// The call check: a valid bearer token when `tokens` is set, and a client
// certificate naming one of `allowed_identities` when that is not empty.
// Health calls (grpc.health.v1.Health) pass unchecked.
class CallGuard final : public grpc::AuthMetadataProcessor {
 public:
  CallGuard(std::shared_ptr<TokenStore> tokens, std::vector<std::string> allowed_identities)
      : tokens_(std::move(tokens)), allowed_(std::move(allowed_identities)) {}
  // In memory (a reread of the token file is small and rare).
  bool IsBlocking() const override { return false; }
  grpc::Status Process(const InputMetadata& metadata, grpc::AuthContext* context, OutputMetadata* consumed,
                       OutputMetadata* response) override;

 private:
  const std::shared_ptr<TokenStore> tokens_;
  const std::vector<std::string> allowed_;
};

// Whether a call's caller may see server paths: with tokens, an admin-scoped
// one; without, only a server on loopback (no one else can reach it).
using AdminCheck = std::function<bool(const grpc::ServerContextBase&)>;
AdminCheck MakeAdminCheck(std::shared_ptr<TokenStore> tokens, bool loopback);

}  // namespace motionsearch::rpc

#endif  // MOTIONSEARCH_RPC_AUTH_H_
