// Transport security and authentication end to end (docs/security.md):
// motionsearch-shard and -coordinator processes on loopback with
// certificates from deploy/gen-certs.sh. The coordinator serves TLS with
// bearer tokens and calls its shards with mutual TLS; the shards accept
// only the coordinator's identity. Checked: the round trip, refused wrong
// certificates, missing and wrong tokens, source_path only for admins,
// reflection off unless asked, no plaintext off loopback, and certificate
// and token files reread while serving.
#include <chrono>
#include <filesystem>
#include <condition_variable>
#include <mutex>
#include <thread>

#include <grpcpp/client_context.h>
#include <grpcpp/generic/generic_stub.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/index/index_builder.h"
#include "common/import/import.h"
#include "gmock/gmock.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "gtest/gtest.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "rpc/serve.h"
#include "rpc/tls.h"
#include "tests/support/test_support.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using std::chrono::milliseconds;

constexpr int kShards = 2;
const std::string kUserToken = "user-token-aaaaaaaaaaaaaaaa";
const std::string kAdminToken = "admin-token-bbbbbbbbbbbbbbbb";

class TlsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    synth::SetOptions set;
    set.out_dir = dir_->File("takes");
    set.per_class = 2;
    set.seed = 5;
    absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(set, dir_->File("index"), kShards);
    ASSERT_TRUE(files.ok()) << files.status();
    // The cluster's certificates, and a second CA's, for the wrong ones.
    for (const std::string& folder : {Certs(), OtherCerts()}) {
      absl::Status st = cluster::GenerateTestCertificates(MS_GEN_CERTS_SCRIPT, folder);
      ASSERT_TRUE(st.ok()) << st;
    }
    testing::WriteFileOrDie(dir_->File("tokens"), absl::StrCat("# test tokens\n", kUserToken, "\n", kAdminToken, " admin\n"));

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
    cluster_ = c->release();
  }
  static void TearDownTestSuite() {
    delete cluster_;
    delete dir_;
  }

  static std::string Certs() { return dir_->File("certs"); }
  static std::string OtherCerts() { return dir_->File("other-ca"); }
  static std::string Cert(const std::string& name) { return Certs() + "/" + name; }

  // A channel over TLS that trusts `ca`, presenting `identity` (NAME.crt, NAME.key in
  // the same folder as `ca`) when given.
  static std::shared_ptr<grpc::Channel> TlsChannel(const std::string& address, const std::string& ca,
                                                   const std::string& identity = "") {
    rpc::ClientSecurity security;
    security.ca_file = ca;
    if (!identity.empty()) {
      const std::string folder = fs::path(ca).parent_path().string();
      security.cert_file = folder + "/" + identity + ".crt";
      security.key_file = folder + "/" + identity + ".key";
    }
    absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials =
        rpc::MakeChannelCredentials(security, {address});
    EXPECT_TRUE(credentials.ok()) << credentials.status();
    return rpc::MakeChannel(address, *credentials);
  }

  static std::unique_ptr<grpc::ClientContext> Context(const std::string& token = "") {
    auto context = std::make_unique<grpc::ClientContext>();
    context->set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
    if (!token.empty()) context->AddMetadata("authorization", "Bearer " + token);
    return context;
  }

  static grpc::Status ListMotions(const std::shared_ptr<grpc::Channel>& channel, const std::string& token,
                                  v1::ListMotionsResponse* response) {
    auto stub = v1::MotionSearch::NewStub(channel);
    return stub->ListMotions(Context(token).get(), v1::ListMotionsRequest(), response);
  }

  static grpc::Status Health(const std::shared_ptr<grpc::Channel>& channel) {
    auto stub = grpc::health::v1::Health::NewStub(channel);
    grpc::health::v1::HealthCheckResponse response;
    return stub->Check(Context().get(), grpc::health::v1::HealthCheckRequest(), &response);
  }

  static grpc::Status ShardInfo(const std::shared_ptr<grpc::Channel>& channel) {
    auto stub = v1::ShardService::NewStub(channel);
    v1::ShardInfo info;
    return stub->GetInfo(Context().get(), v1::ShardInfoRequest(), &info);
  }

  // One message to the reflection service's (streaming) method: UNIMPLEMENTED when it is off.
  static grpc::StatusCode ReflectionCode(const std::shared_ptr<grpc::Channel>& channel, const std::string& token) {
    grpc::GenericStub stub(channel);
    grpc::ByteBuffer request, response;
    grpc::Slice empty("");
    request = grpc::ByteBuffer(&empty, 1);
    std::unique_ptr<grpc::ClientContext> context = Context(token);
    std::mutex mu;
    std::condition_variable cv;
    bool done = false;
    grpc::Status status;
    stub.UnaryCall(context.get(), "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                   grpc::StubOptions(), &request, &response, [&](grpc::Status s) {
                     std::lock_guard<std::mutex> lock(mu);
                     status = std::move(s);
                     done = true;
                     cv.notify_all();
                   });
    std::unique_lock<std::mutex> lock(mu);
    cv.wait(lock, [&] { return done; });
    return status.error_code();
  }

  static testing::TempDir* dir_;
  static cluster::LocalCluster* cluster_;
};

testing::TempDir* TlsTest::dir_ = nullptr;
cluster::LocalCluster* TlsTest::cluster_ = nullptr;

TEST_F(TlsTest, TlsRoundTripThroughMutualTlsShards) {
  auto stub = v1::MotionSearch::NewStub(TlsChannel(cluster_->coordinator_address(), Cert("ca.crt")));
  v1::SearchRequest request;
  request.mutable_query()->set_motion_id("walk_01");
  request.set_top_n(3);
  v1::SearchResponse response;
  grpc::Status status = stub->Search(Context(kUserToken).get(), request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  // Every shard answered: the coordinator reached them over mutual TLS.
  EXPECT_EQ(response.shards_answered(), kShards);
  EXPECT_FALSE(response.partial());
  EXPECT_FALSE(response.hits().empty());
}

TEST_F(TlsTest, ACertificateFromAnotherCaIsRefused) {
  // A client that trusts another CA does not accept the coordinator's certificate.
  v1::ListMotionsResponse list;
  grpc::Status status = ListMotions(TlsChannel(cluster_->coordinator_address(), OtherCerts() + "/ca.crt"), kUserToken, &list);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
  // A shard does not accept a client certificate from another CA, even with the coordinator's name.
  const std::string shard = cluster_->replica(0).address();
  rpc::ClientSecurity security;
  security.ca_file = Cert("ca.crt");
  security.cert_file = OtherCerts() + "/coordinator-client.crt";
  security.key_file = OtherCerts() + "/coordinator-client.key";
  absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials = rpc::MakeChannelCredentials(security, {shard});
  ASSERT_TRUE(credentials.ok());
  status = ShardInfo(rpc::MakeChannel(shard, *credentials));
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
}

TEST_F(TlsTest, AShardAcceptsOnlyTheCoordinatorsCertificate) {
  const std::string shard = cluster_->replica(0).address();
  // No client certificate: the handshake fails.
  grpc::Status status = ShardInfo(TlsChannel(shard, Cert("ca.crt")));
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
  // Plaintext: refused too.
  status = ShardInfo(rpc::MakeChannel(shard));
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
  // A certificate of the right CA with another name: the health service answers, nothing else.
  std::shared_ptr<grpc::Channel> client = TlsChannel(shard, Cert("ca.crt"), "client");
  EXPECT_TRUE(Health(client).ok());
  status = ShardInfo(client);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_THAT(status.error_message(), HasSubstr("allowed: motionsearch-coordinator"));
  auto stub = v1::ShardService::NewStub(client);
  v1::ShardListMotionsRequest request;
  v1::ShardListMotionsResponse motions;
  EXPECT_EQ(stub->ListMotions(Context().get(), request, &motions).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(motions.motions_size(), 0);
  // The coordinator's client certificate is let in.
  EXPECT_TRUE(ShardInfo(TlsChannel(shard, Cert("ca.crt"), "coordinator-client")).ok());
}

TEST_F(TlsTest, TheCoordinatorWantsAValidBearerToken) {
  std::shared_ptr<grpc::Channel> channel = TlsChannel(cluster_->coordinator_address(), Cert("ca.crt"));
  v1::ListMotionsResponse list;
  grpc::Status status = ListMotions(channel, "", &list);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_THAT(status.error_message(), HasSubstr("authorization: Bearer TOKEN"));
  status = ListMotions(channel, "not-a-valid-token-0000000", &list);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_THAT(status.error_message(), HasSubstr("not valid"));
  EXPECT_EQ(list.motions_size(), 0);
  ASSERT_TRUE(ListMotions(channel, kUserToken, &list).ok());
  EXPECT_GT(list.motions_size(), 0);
  // Health stays open (probes carry no token).
  EXPECT_TRUE(Health(channel).ok());
}

TEST_F(TlsTest, SourcePathsOnlyForAdmins) {
  std::shared_ptr<grpc::Channel> channel = TlsChannel(cluster_->coordinator_address(), Cert("ca.crt"));
  v1::ListMotionsResponse user, admin;
  ASSERT_TRUE(ListMotions(channel, kUserToken, &user).ok());
  ASSERT_TRUE(ListMotions(channel, kAdminToken, &admin).ok());
  ASSERT_EQ(user.motions_size(), admin.motions_size());
  ASSERT_GT(admin.motions_size(), 0);
  for (int i = 0; i < admin.motions_size(); ++i) {
    EXPECT_EQ(user.motions(i).id(), admin.motions(i).id());
    EXPECT_EQ(user.motions(i).source_path(), "");
    EXPECT_THAT(admin.motions(i).source_path(), HasSubstr("takes/"));
  }
  // On the same connection, a user call after an admin one sees no path (nothing carries over).
  auto stub = v1::MotionSearch::NewStub(channel);
  v1::GetMotionRequest get;
  get.set_id(admin.motions(0).id());
  v1::Motion motion;
  ASSERT_TRUE(stub->GetMotion(Context(kAdminToken).get(), get, &motion).ok());
  EXPECT_THAT(motion.info().source_path(), HasSubstr("takes/"));
  ASSERT_TRUE(stub->GetMotion(Context(kUserToken).get(), get, &motion).ok());
  EXPECT_EQ(motion.info().source_path(), "");
  v1::SearchRequest request;
  request.mutable_query()->set_motion_id(admin.motions(0).id());
  v1::SearchResponse response;
  ASSERT_TRUE(stub->Search(Context(kUserToken).get(), request, &response).ok());
  ASSERT_FALSE(response.hits().empty());
  for (const v1::SearchHit& hit : response.hits()) EXPECT_EQ(hit.source_path(), "");
  ASSERT_TRUE(stub->Search(Context(kAdminToken).get(), request, &response).ok());
  EXPECT_THAT(response.hits(0).source_path(), HasSubstr("takes/"));
}

TEST_F(TlsTest, TheCliSpeaksTlsWithTokensAndProbesHealth) {
  testing::TempDir work;
  const std::string token_file = work.File("user.token");
  testing::WriteFileOrDie(token_file, kUserToken + "\n");
  auto run = [&](std::vector<std::string> args) {
    absl::StatusOr<cluster::CompletedRun> r = cluster::RunToCompletion(MS_CLI_BINARY, args, work.path());
    EXPECT_TRUE(r.ok()) << r.status();
    return r.ok() ? *r : cluster::CompletedRun{};
  };
  const std::string coordinator = cluster_->coordinator_address();
  cluster::CompletedRun ok = run({"status", "--server", coordinator, "--tls-ca", Cert("ca.crt"), "--token-file", token_file});
  EXPECT_EQ(ok.exit_code, 0);
  EXPECT_THAT(ok.out, HasSubstr("healthy"));
  // No token: refused (stderr says UNAUTHENTICATED); plaintext with a token: bad usage.
  EXPECT_EQ(run({"status", "--server", coordinator, "--tls-ca", Cert("ca.crt")}).exit_code, 1);
  EXPECT_EQ(run({"status", "--server", coordinator, "--insecure", "--token-file", token_file}).exit_code, 2);
  // The probes' command: health over TLS, no token; on a shard with the shard's own certificate.
  EXPECT_EQ(run({"health", "--server", coordinator, "--tls-ca", Cert("ca.crt"), "--service",
                 "motionsearch.v1.MotionSearch"}).exit_code, 0);
  cluster::CompletedRun shard = run({"health", "--server", cluster_->replica(1).address(), "--tls-ca", Cert("ca.crt"),
                                     "--tls-cert", Cert("shard.crt"), "--tls-key", Cert("shard.key")});
  EXPECT_EQ(shard.exit_code, 0);
  EXPECT_THAT(shard.out, HasSubstr("SERVING"));
  EXPECT_EQ(run({"health", "--server", cluster_->replica(1).address(), "--tls-ca", Cert("ca.crt")}).exit_code, 1);
  EXPECT_EQ(run({"health", "--server", coordinator, "--tls-ca", Cert("ca.crt"), "--service", "no.such.Service"}).exit_code,
            1);
}

TEST_F(TlsTest, ReflectionIsOffUnlessAsked) {
  EXPECT_EQ(ReflectionCode(TlsChannel(cluster_->coordinator_address(), Cert("ca.crt")), kUserToken),
            grpc::StatusCode::UNIMPLEMENTED);
  testing::TempDir work;
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> shard = cluster::ServerProcess::Start(
      MS_SHARD_BINARY, {"--index", dir_->File("index"), "--shard", "0", "--insecure", "--reflection"}, work.path(),
      "reflecting");
  ASSERT_TRUE(shard.ok()) << shard.status();
  EXPECT_NE(ReflectionCode(rpc::MakeChannel((*shard)->address()), ""), grpc::StatusCode::UNIMPLEMENTED);
}

TEST_F(TlsTest, NoPlaintextOffLoopbackAndNoServerWithoutAChoice) {
  testing::TempDir work;
  const std::vector<std::vector<std::string>> refused = {
      {"--listen", "0.0.0.0:0", "--insecure"},
      {"--listen", "[::]:0", "--insecure"},
      {"--listen", "127.0.0.1:0"},
  };
  for (const std::vector<std::string>& flags : refused) {
    std::vector<std::string> args = {"--index", dir_->File("index"), "--shard", "0"};
    args.insert(args.end(), flags.begin(), flags.end());
    // stderr goes to the test's log; the exit code says it refused, before listening.
    absl::StatusOr<cluster::CompletedRun> run = cluster::RunToCompletion(MS_SHARD_BINARY, args, work.path());
    ASSERT_TRUE(run.ok()) << run.status();
    EXPECT_EQ(run->exit_code, 2) << absl::StrJoin(flags, " ");
    EXPECT_EQ(run->out.find("listening on"), std::string::npos);
  }
  // The coordinator refuses plaintext to shards that are not on loopback.
  absl::StatusOr<cluster::CompletedRun> run = cluster::RunToCompletion(
      MS_COORDINATOR_BINARY,
      {"--library", dir_->File("index/library.msl"), "--shard", "10.1.2.3:50051", "--insecure", "--shard-insecure"},
      work.path());
  ASSERT_TRUE(run.ok()) << run.status();
  EXPECT_EQ(run->exit_code, 2);
}

TEST_F(TlsTest, ARotatedCertificateIsServedWithoutARestart) {
  testing::TempDir work;
  const std::string live = work.File("live");
  fs::create_directories(live);
  auto put = [&](const std::string& from_dir) {
    // Key and certificate each replaced by a rename, as docs/security.md asks.
    for (const char* name : {"shard.key", "shard.crt"}) {
      fs::copy_file(from_dir + "/" + name, live + "/" + name + ".new", fs::copy_options::overwrite_existing);
      fs::rename(live + "/" + name + ".new", live + "/" + name);
    }
  };
  put(Certs());
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> shard = cluster::ServerProcess::Start(
      MS_SHARD_BINARY,
      {"--index", dir_->File("index"), "--shard", "0", "--tls-cert", live + "/shard.crt", "--tls-key",
       live + "/shard.key", "--tls-reload-s", "1"},
      work.path(), "rotating");
  ASSERT_TRUE(shard.ok()) << shard.status();
  const std::string address = (*shard)->address();
  // Fresh credentials each time: a new connection, so a new handshake.
  EXPECT_TRUE(Health(TlsChannel(address, Cert("ca.crt"))).ok());
  EXPECT_FALSE(Health(TlsChannel(address, OtherCerts() + "/ca.crt")).ok());

  put(OtherCerts());
  bool rotated = false;
  for (int i = 0; i < 60 && !rotated; ++i) {
    std::this_thread::sleep_for(milliseconds(250));
    rotated = Health(TlsChannel(address, OtherCerts() + "/ca.crt")).ok();
  }
  EXPECT_TRUE(rotated) << "the new certificate was not served within 15 s";
  EXPECT_FALSE(Health(TlsChannel(address, Cert("ca.crt"))).ok());
}

TEST_F(TlsTest, ACoordinatorCanWantClientCertificatesInsteadOfTokens) {
  testing::TempDir work;
  std::vector<std::string> args = {"--library", dir_->File("index/library.msl"), "--tls-cert", Cert("coordinator.crt"),
                                   "--tls-key", Cert("coordinator.key"), "--tls-client-ca", Cert("ca.crt"),
                                   "--allowed-client-identity", "motionsearch-client", "--shard-tls-ca", Cert("ca.crt"),
                                   "--shard-tls-cert", Cert("coordinator-client.crt"), "--shard-tls-key",
                                   Cert("coordinator-client.key")};
  for (int s = 0; s < kShards; ++s) args.insert(args.end(), {"--shard", cluster_->replica(s).address()});
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> coordinator =
      cluster::ServerProcess::Start(MS_COORDINATOR_BINARY, args, work.path(), "mtls-coordinator");
  ASSERT_TRUE(coordinator.ok()) << coordinator.status();
  const std::string address = (*coordinator)->address();
  v1::ListMotionsResponse list;
  EXPECT_TRUE(ListMotions(TlsChannel(address, Cert("ca.crt"), "client"), "", &list).ok());
  EXPECT_EQ(ListMotions(TlsChannel(address, Cert("ca.crt")), "", &list).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(ListMotions(TlsChannel(address, Cert("ca.crt"), "coordinator-client"), "", &list).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
  // Without tokens, a coordinator on loopback shows server paths (docs/security.md).
  ASSERT_TRUE(ListMotions(TlsChannel(address, Cert("ca.crt"), "client"), "", &list).ok());
  ASSERT_GT(list.motions_size(), 0);
  EXPECT_THAT(list.motions(0).source_path(), HasSubstr("takes/"));
}

TEST_F(TlsTest, AChangedTokenFileIsReread) {
  // A coordinator of its own, so that the shared one's tokens stay as they are.
  testing::TempDir work;
  const std::string tokens = work.File("tokens");
  const std::string later = "later-token-cccccccccccccccc";
  testing::WriteFileOrDie(tokens, kUserToken + "\n");
  std::vector<std::string> args = {"--library", dir_->File("index/library.msl"), "--tls-cert", Cert("coordinator.crt"),
                                   "--tls-key", Cert("coordinator.key"), "--auth-token-file", tokens,
                                   "--shard-tls-ca", Cert("ca.crt"), "--shard-tls-cert", Cert("coordinator-client.crt"),
                                   "--shard-tls-key", Cert("coordinator-client.key")};
  for (int s = 0; s < kShards; ++s) args.insert(args.end(), {"--shard", cluster_->replica(s).address()});
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> coordinator =
      cluster::ServerProcess::Start(MS_COORDINATOR_BINARY, args, work.path(), "token-coordinator");
  ASSERT_TRUE(coordinator.ok()) << coordinator.status();
  std::shared_ptr<grpc::Channel> channel = TlsChannel((*coordinator)->address(), Cert("ca.crt"));
  v1::ListMotionsResponse list;
  EXPECT_TRUE(ListMotions(channel, kUserToken, &list).ok());
  EXPECT_EQ(ListMotions(channel, later, &list).error_code(), grpc::StatusCode::UNAUTHENTICATED);

  testing::WriteFileOrDie(tokens, "# rotated\n" + later + "\n");
  bool reread = false;
  for (int i = 0; i < 60 && !reread; ++i) {
    std::this_thread::sleep_for(milliseconds(250));
    reread = ListMotions(channel, later, &list).ok();
  }
  EXPECT_TRUE(reread) << "the new token was not accepted within 15 s";
  EXPECT_EQ(ListMotions(channel, kUserToken, &list).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  channel.reset();
}

}  // namespace
}  // namespace motionsearch
