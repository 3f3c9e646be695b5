// motionsearch-web's start and its security rules (docs/web.md,
// docs/security.md): plain HTTP only on loopback, HTTPS with
// --https-cert/--https-key, a clear refusal of bad flags, and the client side
// in front of a TLS cluster that wants a bearer token (--tls-ca, --token-file),
// its refusals mapped to 502.
#include <filesystem>
#include <string>
#include <vector>

#include "web/server/http.h"

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch::web {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::HasSubstr;

constexpr int kShards = 2;
const std::string kToken = "web-token-cccccccccccccccc";

class WebSecurityTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    testing::WriteFileOrDie(dir_->File("static/index.html"), "<!doctype html>\n");
    ASSERT_TRUE(cluster::GenerateTestCertificates(MS_GEN_CERTS_SCRIPT, Certs()).ok());
  }
  static void TearDownTestSuite() { delete dir_; }

  static std::string Certs() { return dir_->File("certs"); }
  static std::string Cert(const std::string& name) { return Certs() + "/" + name; }
  static std::string StaticDir() { return dir_->File("static"); }

  // A run that must be refused before serving: its exit code and what it printed.
  static cluster::CompletedRun Refused(std::vector<std::string> args) {
    absl::StatusOr<cluster::CompletedRun> run = cluster::RunToCompletion(MS_WEB_BINARY, args, dir_->path());
    EXPECT_TRUE(run.ok()) << run.status();
    return run.ok() ? *run : cluster::CompletedRun{};
  }

  static testing::TempDir* dir_;
};

testing::TempDir* WebSecurityTest::dir_ = nullptr;

json JsonOf(const httplib::Result& r) {
  if (!r) return json();
  return json::parse(r->body, nullptr, false);
}

TEST_F(WebSecurityTest, BadFlagsAreRefusedBeforeServing) {
  const std::vector<std::string> remote = {"--server", "127.0.0.1:1", "--insecure"};
  const auto with = [&](std::vector<std::string> more) {
    std::vector<std::string> args = remote;
    args.insert(args.end(), more.begin(), more.end());
    return args;
  };
  for (const std::vector<std::string>& args :
       {with({"--static-dir", StaticDir(), "--listen", "0.0.0.0:0"}),            // plain HTTP off loopback
        with({"--static-dir", StaticDir(), "--listen", "nowhere"}),              // not HOST:PORT
        with({"--static-dir", dir_->File("missing"), "--listen", "127.0.0.1:0"}),  // no page
        with({"--static-dir", StaticDir(), "--https-cert", Cert("coordinator.crt")}),  // a cert without its key
        with({"--static-dir", StaticDir(), "--max-upload-mb", "0"}),
        with({"--static-dir", StaticDir(), "--deadline-ms", "soon"}),
        std::vector<std::string>{"--static-dir", StaticDir()},                    // neither --server nor --index
        std::vector<std::string>{"--index", dir_->path(), "--insecure", "--static-dir", StaticDir()}}) {
    SCOPED_TRACE(absl::StrJoin(args, " "));
    const cluster::CompletedRun run = Refused(args);
    EXPECT_EQ(run.exit_code, 2);
    EXPECT_THAT(run.out, ::testing::Not(HasSubstr("serving")));
  }
  // An index folder that is not one: exit 1, after the flags were fine.
  EXPECT_EQ(Refused({"--index", dir_->File("missing"), "--static-dir", StaticDir(), "--listen", "127.0.0.1:0"}).exit_code,
            1);
}

TEST_F(WebSecurityTest, ServesHttpsWithItsCertificate) {
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> web = cluster::ServerProcess::Start(
      MS_WEB_BINARY,
      {"--server", "127.0.0.1:1", "--insecure", "--static-dir", StaticDir(), "--listen", "127.0.0.1:0", "--https-cert",
       Cert("coordinator.crt"), "--https-key", Cert("coordinator.key")},
      dir_->path(), "web-https");
  ASSERT_TRUE(web.ok()) << web.status();
  httplib::SSLClient client("127.0.0.1", (*web)->port());
  client.set_ca_cert_path(Cert("ca.crt").c_str());
  client.enable_server_certificate_verification(true);
  httplib::Result page = client.Get("/");
  ASSERT_TRUE(page) << httplib::to_string(page.error());
  EXPECT_EQ(page->status, 200);
  EXPECT_EQ(page->body, "<!doctype html>\n");
  // Nothing listens on port 1: the cluster is unreachable.
  httplib::Result status = client.Get("/api/status");
  ASSERT_TRUE(status);
  EXPECT_EQ(status->status, 503);
  EXPECT_EQ(JsonOf(status)["error"]["status"], "UNAVAILABLE");
  // Plain HTTP to the HTTPS port gets no answer.
  httplib::Client plain("127.0.0.1", (*web)->port());
  httplib::Result clear = plain.Get("/");
  EXPECT_FALSE(clear && clear->status == 200);
  EXPECT_THAT(testing::ReadFileForTest((*web)->log_path()), HasSubstr("serving https://127.0.0.1:"));
}

TEST_F(WebSecurityTest, InFrontOfATlsClusterWithATokenAndWithout) {
  synth::SetOptions set;
  set.out_dir = dir_->File("takes");
  set.per_class = 1;
  set.seed = 3;
  absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(set, dir_->File("index"), kShards);
  ASSERT_TRUE(files.ok()) << files.status();
  testing::WriteFileOrDie(dir_->File("tokens"), kToken + "\n");
  testing::WriteFileOrDie(dir_->File("web-token"), kToken + "\n");
  cluster::ClusterLayout layout;
  layout.shard_binary = MS_SHARD_BINARY;
  layout.coordinator_binary = MS_COORDINATOR_BINARY;
  layout.index_dir = dir_->File("index");
  layout.work_dir = dir_->File("servers");
  layout.tls_dir = Certs();
  layout.auth_token_file = dir_->File("tokens");
  fs::create_directories(layout.work_dir);
  absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> c = cluster::LocalCluster::Start(layout);
  ASSERT_TRUE(c.ok()) << c.status();
  const std::string address = (*c)->coordinator_address();

  const std::vector<std::string> common = {"--server", address, "--tls-ca", Cert("ca.crt"), "--static-dir", StaticDir(),
                                           "--listen", "127.0.0.1:0"};
  std::vector<std::string> with_token = common;
  with_token.insert(with_token.end(), {"--token-file", dir_->File("web-token")});
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> web =
      cluster::ServerProcess::Start(MS_WEB_BINARY, with_token, dir_->path(), "web-token");
  ASSERT_TRUE(web.ok()) << web.status();
  httplib::Client client("127.0.0.1", (*web)->port());
  httplib::Result ok = client.Get("/api/motions");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200) << ok->body;
  EXPECT_EQ(JsonOf(ok)["total"], static_cast<int>(files->size()));

  // Without the token the coordinator refuses the web server itself: 502, its own credentials.
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> tokenless =
      cluster::ServerProcess::Start(MS_WEB_BINARY, common, dir_->path(), "web-tokenless");
  ASSERT_TRUE(tokenless.ok()) << tokenless.status();
  httplib::Client refused_client("127.0.0.1", (*tokenless)->port());
  httplib::Result refused = refused_client.Get("/api/motions");
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 502) << refused->body;
  EXPECT_EQ(JsonOf(refused)["error"]["status"], "UNAUTHENTICATED") << refused->body;
  EXPECT_THAT(JsonOf(refused)["error"]["message"].get<std::string>(), HasSubstr(address));
}

}  // namespace
}  // namespace motionsearch::web
