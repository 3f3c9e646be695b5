#include "rpc/auth.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "rpc/serve.h"
#include "rpc/tls.h"

namespace motionsearch::rpc {
namespace {

using ::testing::HasSubstr;

const std::string kUserToken = "user-token-0123456789";
const std::string kAdminToken = "admin-token-0123456789";

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(testing::TempDir()) / (name + std::to_string(::getpid()))).string();
}

void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::trunc) << text;
}

absl::StatusOr<ServeOptions> Parse(const std::vector<std::string>& argv) {
  flags::VerbSpec spec{"motionsearch-test-server", "", "", ServeFlags()};
  absl::StatusOr<flags::Args> args = flags::Args::Parse(spec, argv);
  if (!args.ok()) return args.status();
  return ServeOptionsFromArgs(*args);
}

TEST(TokenFileTest, TokensScopesAndErrors) {
  absl::StatusOr<std::vector<TokenEntry>> t =
      ParseTokenFile("# comment\n\n" + kUserToken + "\n  " + kAdminToken + "  admin \n", "tokens");
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->size(), 2);
  EXPECT_EQ((*t)[0].token, kUserToken);
  EXPECT_EQ((*t)[0].scope, TokenScope::kUser);
  EXPECT_EQ((*t)[1].scope, TokenScope::kAdmin);
  EXPECT_THAT(ParseTokenFile("short\n", "f").status().message(), HasSubstr("f:1: a token must have at least 16"));
  EXPECT_THAT(ParseTokenFile(kUserToken + " root\n", "f").status().message(), HasSubstr("unknown scope 'root'"));
  EXPECT_THAT(ParseTokenFile(kUserToken + " admin x\n", "f").status().message(), HasSubstr("expected 'TOKEN [admin]'"));
  EXPECT_THAT(ParseTokenFile("# none\n", "f").status().message(), HasSubstr("no token"));
}

TEST(TokenFileTest, BearerHeader) {
  EXPECT_EQ(BearerToken("Bearer abc"), "abc");
  EXPECT_EQ(BearerToken("bearer  abc "), "abc");
  EXPECT_FALSE(BearerToken("Basic abc"));
  EXPECT_FALSE(BearerToken("abc"));
}

TEST(TokenStoreTest, ScopesAndRereadOnChange) {
  const std::string path = TempPath("tokens");
  WriteFile(path, kUserToken + "\n");
  absl::StatusOr<std::shared_ptr<TokenStore>> store = TokenStore::Load(path);
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ((*store)->ScopeOf(kUserToken), TokenScope::kUser);
  EXPECT_FALSE((*store)->ScopeOf(kAdminToken));
  EXPECT_FALSE((*store)->ScopeOf(kUserToken.substr(0, kUserToken.size() - 1)));
  // A changed file (other size) is reread within a few seconds; a broken one keeps the old tokens.
  WriteFile(path, kAdminToken + " admin\n");
  bool reread = false;
  for (int i = 0; i < 100 && !reread; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    reread = (*store)->ScopeOf(kAdminToken) == TokenScope::kAdmin;
  }
  EXPECT_TRUE(reread);
  EXPECT_FALSE((*store)->ScopeOf(kUserToken));
  WriteFile(path, "too-short\n");
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  EXPECT_EQ((*store)->ScopeOf(kAdminToken), TokenScope::kAdmin);
  std::filesystem::remove(path);
}

TEST(LoopbackTest, Hosts) {
  for (const char* h : {"127.0.0.1", "127.1.2.3", "::1", "[::1]", "localhost"}) EXPECT_TRUE(IsLoopbackHost(h)) << h;
  for (const char* h : {"0.0.0.0", "[::]", "10.0.0.1", "example.com", "128.0.0.1", "[::1", ""}) {
    EXPECT_FALSE(IsLoopbackHost(h)) << h;
  }
  EXPECT_EQ(HostOf("127.0.0.1:80"), "127.0.0.1");
  EXPECT_EQ(HostOf("[::1]:80"), "[::1]");
  EXPECT_EQ(HostOf("motionsearch-shard-0.motionsearch-shard:50051"), "motionsearch-shard-0.motionsearch-shard");
}

TEST(ServerSecurityFlagsTest, PlaintextOnlyWhenAskedAndOnLoopback) {
  EXPECT_THAT(Parse({}).status().message(), HasSubstr("no transport security chosen"));
  EXPECT_THAT(Parse({"--listen", "0.0.0.0:50051", "--insecure"}).status().message(),
              HasSubstr("--insecure is allowed only on a loopback address"));
  EXPECT_THAT(Parse({"--listen", "[::]:50051", "--insecure"}).status().message(), HasSubstr("loopback"));
  absl::StatusOr<ServeOptions> ok = Parse({"--listen", "localhost:0", "--insecure"});
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_TRUE(ok->security.insecure);
  EXPECT_FALSE(ok->security.reflection);
  EXPECT_TRUE(Parse({"--insecure", "--reflection"})->security.reflection);
  const std::string tokens = TempPath("flag-tokens");
  WriteFile(tokens, kUserToken + "\n");
  EXPECT_THAT(Parse({"--insecure", "--auth-token-file", tokens}).status().message(), HasSubstr("needs TLS"));
  std::filesystem::remove(tokens);
}

TEST(ServerSecurityFlagsTest, TlsFlagsAreCheckedTogether) {
  // Real certificates (deploy/gen-certs.sh), and files that only look like them.
  const std::string dir = TempPath("certs");
  ASSERT_EQ(std::system(("bash " MS_GEN_CERTS_SCRIPT " --out " + dir + " --force >/dev/null").c_str()), 0);
  const std::string cert = dir + "/shard.crt", key = dir + "/shard.key", ca = dir + "/ca.crt";
  const std::string fake = TempPath("fake"), junk = TempPath("junk");
  WriteFile(fake, "-----BEGIN CERTIFICATE-----\nAAAA\n-----END CERTIFICATE-----\n");
  WriteFile(junk, "not a certificate");
  EXPECT_THAT(Parse({"--tls-cert", cert}).status().message(), HasSubstr("go together"));
  EXPECT_THAT(Parse({"--tls-cert", cert, "--tls-key", key, "--insecure"}).status().message(),
              HasSubstr("--insecure cannot go with"));
  EXPECT_THAT(Parse({"--tls-cert", junk, "--tls-key", key}).status().message(), HasSubstr("is not a PEM certificate"));
  EXPECT_THAT(Parse({"--tls-cert", fake, "--tls-key", key}).status().message(), HasSubstr("holds no PEM certificate"));
  EXPECT_THAT(Parse({"--tls-cert", cert, "--tls-key", "/no/such/key"}).status().message(), HasSubstr("--tls-key"));
  EXPECT_THAT(Parse({"--tls-cert", cert, "--tls-key", dir + "/coordinator.key"}).status().message(),
              HasSubstr("does not belong to the certificate"));
  EXPECT_THAT(Parse({"--tls-cert", cert, "--tls-key", key, "--allowed-client-identity", "x"}).status().message(),
              HasSubstr("needs --tls-client-ca"));
  absl::StatusOr<ServeOptions> ok = Parse({"--listen", "0.0.0.0:0", "--tls-cert", cert, "--tls-key", key,
                                           "--tls-client-ca", ca, "--allowed-client-identity", "coordinator"});
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_FALSE(ok->security.insecure);
  EXPECT_EQ(ok->security.allowed_client_identities, std::vector<std::string>{"coordinator"});
  std::filesystem::remove_all(dir);
  std::filesystem::remove(fake);
  std::filesystem::remove(junk);
}

TEST(StartServerSecurityTest, PlaintextIsRefusedOffLoopback) {
  ServeOptions options;
  options.listen = "0.0.0.0:0";
  absl::StatusOr<StartedServer> s = StartServer(options, {});
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.status().message(), HasSubstr("only on a loopback address"));
}

TEST(ClientSecurityTest, PlaintextOnlyToLoopback) {
  ClientSecurity insecure;
  insecure.insecure = true;
  EXPECT_TRUE(MakeChannelCredentials(insecure, {"127.0.0.1:5", "localhost:6"}).ok());
  absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> remote =
      MakeChannelCredentials(insecure, {"127.0.0.1:5", "shard-0.motionsearch-shard:50051"});
  EXPECT_EQ(remote.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(remote.status().message(), HasSubstr("not to shard-0.motionsearch-shard:50051"));
}

}  // namespace
}  // namespace motionsearch::rpc
