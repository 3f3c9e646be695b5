#include "rpc/auth.h"

#include <sys/stat.h>

#include <cstdio>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/util/files.h"

namespace motionsearch::rpc {
namespace {

constexpr int64_t kMaxTokenFileBytes = 1 << 20;
constexpr auto kRecheckInterval = std::chrono::seconds(1);
constexpr absl::string_view kHealthPrefix = "/grpc.health.v1.Health/";

// Equal in time that depends on the lengths only, not on where they differ.
bool ConstantTimeEquals(absl::string_view a, absl::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

struct FileStamp {
  int64_t mtime_ns = 0;
  int64_t size = -1;
};
std::optional<FileStamp> StampOf(const std::string& path) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) return std::nullopt;
  return FileStamp{int64_t{st.st_mtim.tv_sec} * 1'000'000'000 + st.st_mtim.tv_nsec, int64_t{st.st_size}};
}

absl::string_view View(const grpc::string_ref& s) { return {s.data(), s.size()}; }

// The values of `key` in the call's metadata.
std::vector<absl::string_view> Values(const grpc::AuthMetadataProcessor::InputMetadata& metadata,
                                      absl::string_view key) {
  std::vector<absl::string_view> out;
  for (const auto& [k, v] : metadata) {
    if (View(k) == key) out.push_back(View(v));
  }
  return out;
}

}  // namespace

absl::StatusOr<std::vector<TokenEntry>> ParseTokenFile(absl::string_view text, absl::string_view source) {
  std::vector<TokenEntry> out;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line);
    if (line.empty() || line[0] == '#') continue;
    std::vector<absl::string_view> words = absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    const std::string where = absl::StrCat(source, ":", line_number, ": ");
    if (words.size() > 2) return absl::InvalidArgumentError(absl::StrCat(where, "expected 'TOKEN [admin]'"));
    TokenEntry entry;
    entry.token = std::string(words[0]);
    if (entry.token.size() < kMinTokenLength) {
      return absl::InvalidArgumentError(absl::StrCat(where, "a token must have at least ", kMinTokenLength,
                                                     " characters, this one has ", entry.token.size()));
    }
    if (words.size() == 2) {
      if (words[1] != "admin") {
        return absl::InvalidArgumentError(
            absl::StrCat(where, "unknown scope '", words[1].substr(0, 40), "' (the only scope is admin)"));
      }
      entry.scope = TokenScope::kAdmin;
    }
    out.push_back(std::move(entry));
  }
  if (out.empty()) return absl::InvalidArgumentError(absl::StrCat(source, ": no token in the file"));
  return out;
}

absl::StatusOr<std::shared_ptr<TokenStore>> TokenStore::Load(const std::string& path) {
  std::optional<FileStamp> stamp = StampOf(path);
  absl::StatusOr<std::string> text = ReadFileToString(path, kMaxTokenFileBytes);
  if (!text.ok()) return text.status();
  absl::StatusOr<std::vector<TokenEntry>> tokens = ParseTokenFile(*text, path);
  if (!tokens.ok()) return tokens.status();
  std::shared_ptr<TokenStore> store(new TokenStore(path));
  absl::MutexLock lock(&store->mu_);
  store->tokens_ = *std::move(tokens);
  if (stamp) {
    store->mtime_ns_ = stamp->mtime_ns;
    store->size_ = stamp->size;
  }
  store->next_check_ = std::chrono::steady_clock::now() + kRecheckInterval;
  return store;
}

void TokenStore::ReloadIfChanged() {
  const auto now = std::chrono::steady_clock::now();
  {
    absl::MutexLock lock(&mu_);
    if (now < next_check_) return;
    next_check_ = now + kRecheckInterval;
    std::optional<FileStamp> stamp = StampOf(path_);
    if (stamp && stamp->mtime_ns == mtime_ns_ && stamp->size == size_) return;
  }
  // Read outside the lock: calls keep being checked against the tokens in force.
  std::optional<FileStamp> stamp = StampOf(path_);
  absl::StatusOr<std::string> text = ReadFileToString(path_, kMaxTokenFileBytes);
  absl::StatusOr<std::vector<TokenEntry>> tokens =
      text.ok() ? ParseTokenFile(*text, path_) : absl::StatusOr<std::vector<TokenEntry>>(text.status());
  absl::MutexLock lock(&mu_);
  if (stamp) {
    mtime_ns_ = stamp->mtime_ns;
    size_ = stamp->size;
  }
  if (!tokens.ok()) {
    absl::FPrintF(stderr, "auth: cannot reread the token file, keeping the %d tokens in force: %s\n", tokens_.size(),
                  tokens.status().message());
    return;
  }
  tokens_ = *std::move(tokens);
  absl::FPrintF(stderr, "auth: reread %s: %d tokens\n", path_, tokens_.size());
}

std::optional<TokenScope> TokenStore::ScopeOf(absl::string_view token) {
  ReloadIfChanged();
  absl::MutexLock lock(&mu_);
  std::optional<TokenScope> found;
  // Every token compared, so the time says nothing about which matched.
  for (const TokenEntry& entry : tokens_) {
    if (ConstantTimeEquals(entry.token, token) && !found) found = entry.scope;
  }
  return found;
}

std::optional<absl::string_view> BearerToken(absl::string_view authorization) {
  absl::string_view rest = absl::StripAsciiWhitespace(authorization);
  if (rest.size() < 7 || !absl::EqualsIgnoreCase(rest.substr(0, 7), "bearer ")) return std::nullopt;
  return absl::StripAsciiWhitespace(rest.substr(7));
}

grpc::Status CallGuard::Process(const InputMetadata& metadata, grpc::AuthContext* context, OutputMetadata*,
                                OutputMetadata*) {
  const std::vector<absl::string_view> paths = Values(metadata, ":path");
  if (paths.size() == 1 && absl::StartsWith(paths[0], kHealthPrefix)) return grpc::Status::OK;

  if (!allowed_.empty()) {
    std::vector<std::string> names;
    for (const char* property : {"x509_subject_alternative_name", "x509_common_name"}) {
      for (const grpc::string_ref& v : context->FindPropertyValues(property)) names.emplace_back(View(v));
    }
    bool allowed = false;
    for (const std::string& name : names) {
      for (const std::string& a : allowed_) allowed = allowed || name == a;
    }
    if (!allowed) {
      std::string shown = names.empty() ? "none" : absl::StrJoin(names, ", ");
      if (shown.size() > 200) shown = absl::StrCat(shown.substr(0, 200), "...");
      return grpc::Status(grpc::StatusCode::PERMISSION_DENIED,
                          absl::StrCat("the client certificate's names (", shown,
                                       ") are not allowed here; allowed: ", absl::StrJoin(allowed_, ", ")));
    }
  }

  if (tokens_ != nullptr) {
    const std::vector<absl::string_view> values = Values(metadata, "authorization");
    if (values.empty()) {
      return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                          "this server requires a bearer token: send the metadata 'authorization: Bearer TOKEN' "
                          "(docs/security.md)");
    }
    std::optional<absl::string_view> token = values.size() == 1 ? BearerToken(values[0]) : std::nullopt;
    if (!token) {
      return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                          "expected exactly one 'authorization: Bearer TOKEN' metadata entry");
    }
    if (!tokens_->ScopeOf(*token)) {
      return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "the bearer token is not valid on this server");
    }
  }
  return grpc::Status::OK;
}

AdminCheck MakeAdminCheck(std::shared_ptr<TokenStore> tokens, bool loopback) {
  if (tokens == nullptr) {
    return [loopback](const grpc::ServerContextBase&) { return loopback; };
  }
  return [tokens](const grpc::ServerContextBase& context) {
    // The CallGuard already let the call in; this only reads its scope.
    const auto& metadata = context.client_metadata();
    auto it = metadata.find("authorization");
    if (it == metadata.end()) return false;
    std::optional<absl::string_view> token = BearerToken(View(it->second));
    return token && tokens->ScopeOf(*token) == TokenScope::kAdmin;
  };
}

}  // namespace motionsearch::rpc
