// ExportMotion end to end (docs/export.md): motionsearch-shard and
// -coordinator processes on loopback over a 2-shard index of synthetic takes.
// The coordinator's BVH must be, byte for byte, what `motionsearch export
// --index` writes for the same take and range (whole, a range, mirrored), and
// what `motionsearch export --server` writes; joint_nodes names a leaf body
// node per joint of the file; each error of the proto's contract comes with
// its code and a message that says what.
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include <grpcpp/client_context.h>

#include "absl/strings/str_cat.h"
#include "common/body/hierarchy.h"
#include "common/import/bvh_reader.h"
#include "common/import/bvh_writer.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "common/index/shard_index.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "rpc/serve.h"
#include "tests/support/test_support.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using std::chrono::milliseconds;

constexpr int kShards = 2;
constexpr int kLongFrames = 2400;  // 20 s at 120 fps: about 2 MB of BVH

class ExportClusterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    synth::SetOptions set;
    set.out_dir = dir_.File("takes");
    set.per_class = 1;
    set.seed = 5;
    set.fps = 120;
    set.classes = {"walk", "kick", "wave"};
    ASSERT_TRUE(synth::WriteSyntheticSet(set).ok());
    // One long take, for the message size limit.
    absl::StatusOr<synth::TakeParams> params = synth::SampleTakeParams("run", 9, 120);
    ASSERT_TRUE(params.ok()) << params.status();
    params->num_frames = kLongFrames;
    absl::StatusOr<Motion> long_take = synth::GenerateTake(*params);
    ASSERT_TRUE(long_take.ok()) << long_take.status();
    ASSERT_TRUE(WriteBvhFile(*long_take, Take("long_run")).ok());
    absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({set.out_dir});
    ASSERT_TRUE(files.ok()) << files.status();
    IndexBuildOptions options;
    options.num_shards = kShards;
    absl::StatusOr<IndexBuildReport> report = BuildIndex(*files, Index(), options);
    ASSERT_TRUE(report.ok()) << report.status();
  }
  void TearDown() override {
    stub_.reset();  // before the servers: their graceful stop waits for clients
    cluster_.reset();
  }

  std::string Take(const std::string& id) const { return dir_.File("takes/" + id + ".bvh"); }
  std::string Index() const { return dir_.File("index"); }

  void StartCluster(std::vector<std::string> coordinator_flags = {}) {
    cluster::ClusterLayout layout;
    layout.shard_binary = MS_SHARD_BINARY;
    layout.coordinator_binary = MS_COORDINATOR_BINARY;
    layout.index_dir = Index();
    layout.work_dir = dir_.File("servers");
    layout.coordinator_flags = std::move(coordinator_flags);
    absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> c = cluster::LocalCluster::Start(layout);
    ASSERT_TRUE(c.ok()) << c.status();
    cluster_ = *std::move(c);
    stub_ = v1::MotionSearch::NewStub(rpc::MakeChannel(cluster_->coordinator_address()));
  }

  static v1::ExportMotionRequest Request(const std::string& id, std::optional<std::pair<int, int>> frames = std::nullopt,
                                         bool mirror = false) {
    v1::ExportMotionRequest request;
    request.set_motion_id(id);
    if (frames) {
      request.mutable_frames()->set_begin(frames->first);
      request.mutable_frames()->set_end(frames->second);
    }
    request.set_mirror(mirror);
    return request;
  }

  grpc::Status Export(const v1::ExportMotionRequest& request, v1::ExportMotionResponse* response) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + milliseconds(10000));
    return stub_->ExportMotion(&context, request, response);
  }

  // `motionsearch export ARGS --out FILE`: the file's bytes ("" on failure, with the exit code in *code).
  std::string RunCli(std::vector<std::string> args, int* code = nullptr) {
    const std::string out = dir_.File(absl::StrCat("cli_", ++cli_runs_, ".bvh"));
    args.insert(args.begin(), "export");
    args.insert(args.end(), {"--out", out});
    absl::StatusOr<cluster::CompletedRun> run = cluster::RunToCompletion(MS_CLI_BINARY, args, dir_.path());
    EXPECT_TRUE(run.ok()) << run.status();
    if (code != nullptr) *code = run.ok() ? run->exit_code : -1;
    if (!run.ok() || run->exit_code != 0) return "";
    return testing::ReadFileForTest(out);
  }
  std::vector<std::string> ServerFlags() const { return {"--server", cluster_->coordinator_address(), "--insecure"}; }

  testing::TempDir dir_;
  std::unique_ptr<cluster::LocalCluster> cluster_;
  std::unique_ptr<v1::MotionSearch::Stub> stub_;
  int cli_runs_ = 0;
};

TEST_F(ExportClusterTest, BvhIsWhatTheCommandWritesWithALeafNodePerJoint) {
  StartCluster();
  struct Case {
    std::optional<std::pair<int, int>> frames;
    bool mirror;
    std::vector<std::string> flags;
    int begin, end;
  };
  absl::StatusOr<Motion> walk = LoadMotion(Take("walk_01"));
  ASSERT_TRUE(walk.ok()) << walk.status();
  const int n = walk->num_frames;
  const std::vector<Case> cases = {
      {std::nullopt, false, {}, 0, n},
      {std::make_pair(40, 200), false, {"--frames", "40:200"}, 40, 200},
      {std::make_pair(100, 0), false, {"--frames", "100:"}, 100, n},  // end 0: to the take's end
      {std::make_pair(20, 180), true, {"--frames", "20:180", "--mirror"}, 20, 180},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(absl::StrCat(c.begin, ":", c.end, c.mirror ? " mirrored" : ""));
    v1::ExportMotionResponse response;
    grpc::Status st = Export(Request("walk_01", c.frames, c.mirror), &response);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_EQ(response.frames().begin(), c.begin);
    EXPECT_EQ(response.frames().end(), c.end);
    EXPECT_EQ(response.mirrored(), c.mirror);
    EXPECT_EQ(response.info().id(), "walk_01");
    EXPECT_EQ(response.info().num_frames(), n);
    EXPECT_EQ(response.info().fps(), walk->fps);
    // A plaintext coordinator on loopback without tokens shows paths (docs/security.md).
    EXPECT_EQ(response.info().source_path(), Take("walk_01"));

    std::vector<std::string> args = {"--index", Index(), "--motion", "walk_01"};
    args.insert(args.end(), c.flags.begin(), c.flags.end());
    const std::string embedded = RunCli(args);
    ASSERT_FALSE(embedded.empty());
    EXPECT_TRUE(response.bvh() == embedded) << "the RPC's BVH differs from export --index's";
    std::vector<std::string> remote_args = ServerFlags();
    remote_args.insert(remote_args.end(), {"--motion", "walk_01", "--deadline-ms", "10000"});
    remote_args.insert(remote_args.end(), c.flags.begin(), c.flags.end());
    EXPECT_TRUE(RunCli(remote_args) == embedded) << "export --server wrote another file than export --index";

    absl::StatusOr<Motion> written = ParseBvh(response.bvh(), "the answer");
    ASSERT_TRUE(written.ok()) << written.status();
    EXPECT_EQ(written->num_frames, c.end - c.begin);
    // One node per joint of the file, in its order (the parser keeps it): leaves only.
    ASSERT_EQ(response.joint_nodes_size(), written->skeleton.num_joints());
    std::set<std::string> leaves;
    for (const std::string& node : response.joint_nodes()) {
      if (node.empty()) continue;
      const std::optional<BodyNode> b = NodeFromName(node);
      ASSERT_TRUE(b.has_value()) << node;
      EXPECT_TRUE(IsLeaf(*b)) << node;
      leaves.insert(node);
    }
    EXPECT_EQ(static_cast<int>(leaves.size()), kNumBodyNodes - kFirstLeaf);
    const int left_forearm = written->skeleton.FindJoint("LeftForeArm");
    ASSERT_GE(left_forearm, 0);
    EXPECT_EQ(response.joint_nodes(left_forearm), "left_arm");
    EXPECT_EQ(response.joint_nodes(written->skeleton.FindJoint("RightFoot")), "right_foot");
  }
}

TEST_F(ExportClusterTest, EveryErrorHasItsCodeAndSaysWhat) {
  StartCluster();
  auto expect_error = [&](const v1::ExportMotionRequest& request, grpc::StatusCode code,
                          const std::vector<std::string>& says) {
    v1::ExportMotionResponse response;
    grpc::Status st = Export(request, &response);
    EXPECT_EQ(st.error_code(), code) << st.error_message();
    for (const std::string& s : says) EXPECT_THAT(st.error_message(), HasSubstr(s));
    EXPECT_TRUE(response.bvh().empty());
  };
  absl::StatusOr<Motion> kick = LoadMotion(Take("kick_01"));
  ASSERT_TRUE(kick.ok());
  const std::string frame_count = absl::StrCat("which has ", kick->num_frames, " frames");

  expect_error(Request("no_such_take"), grpc::StatusCode::NOT_FOUND, {"no motion 'no_such_take' in the index"});
  expect_error(Request(""), grpc::StatusCode::INVALID_ARGUMENT, {"motion_id is empty"});
  expect_error(Request("kick_01", std::make_pair(0, 99999)), grpc::StatusCode::INVALID_ARGUMENT,
               {"motion 'kick_01'", frame_count});
  expect_error(Request("kick_01", std::make_pair(kick->num_frames, 0)), grpc::StatusCode::INVALID_ARGUMENT,
               {frame_count});
  expect_error(Request("kick_01", std::make_pair(50, 10)), grpc::StatusCode::INVALID_ARGUMENT, {"is not a range"});
  expect_error(Request("kick_01", std::make_pair(-3, 10)), grpc::StatusCode::INVALID_ARGUMENT, {"is not a range"});
  // The command gives the server's refusal its own exit codes: 2 for a bad range, 1 otherwise.
  int code = 0;
  std::vector<std::string> args = ServerFlags();
  args.insert(args.end(), {"--motion", "kick_01", "--frames", "0:99999"});
  EXPECT_EQ(RunCli(args, &code), "");
  EXPECT_EQ(code, 2);
  args = ServerFlags();
  args.insert(args.end(), {"--motion", "no_such_take"});
  EXPECT_EQ(RunCli(args, &code), "");
  EXPECT_EQ(code, 1);

  // The source changed since it was indexed, then is gone.
  ASSERT_TRUE(WriteBvhFile(SliceFrames(*kick, 0, 50), Take("kick_01")).ok());
  expect_error(Request("kick_01"), grpc::StatusCode::FAILED_PRECONDITION,
               {Take("kick_01"), "changed since it was indexed", absl::StrCat(kick->num_frames, " frames"),
                "the file now 50"});
  fs::remove(Take("kick_01"));
  expect_error(Request("kick_01"), grpc::StatusCode::FAILED_PRECONDITION,
               {"the source of motion 'kick_01' as the index recorded it", Take("kick_01")});
  args = ServerFlags();
  args.insert(args.end(), {"--motion", "kick_01"});
  EXPECT_EQ(RunCli(args, &code), "");
  EXPECT_EQ(code, 1);

  // The shard that holds the take is down: UNAVAILABLE, naming the shard.
  const int shard = ShardOf("wave_01", kShards);
  cluster_->replica(shard).Kill();
  expect_error(Request("wave_01"), grpc::StatusCode::UNAVAILABLE,
               {absl::StrCat("shard ", shard, ", which holds motion wave_01")});
}

TEST_F(ExportClusterTest, AnAnswerPastTheMessageLimitIsResourceExhausted) {
  StartCluster({"--max-message-mb", "1"});
  v1::ExportMotionResponse response;
  grpc::Status st = Export(Request("long_run"), &response);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  EXPECT_THAT(st.error_message(), HasSubstr(absl::StrCat("motion 'long_run' frames 0:", kLongFrames)));
  EXPECT_THAT(st.error_message(), HasSubstr("--max-message-mb"));
  // A shorter range of it fits.
  st = Export(Request("long_run", std::make_pair(0, 240)), &response);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_LT(response.ByteSizeLong(), size_t{1} << 20);
  EXPECT_EQ(response.frames().end(), 240);
}

}  // namespace
}  // namespace motionsearch
