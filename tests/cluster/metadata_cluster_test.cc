// Metadata and filters through the cluster (docs/metadata.md): shard and
// coordinator processes on loopback over a 2-shard index built with a
// metadata sidecar. `motionsearch query --where`, `list --where` (every
// page) and `info` must answer through the cluster exactly as embedded;
// a malformed filter is INVALID_ARGUMENT from the coordinator, naming it.
#include <string>
#include <vector>

#include <grpcpp/client_context.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "rpc/serve.h"
#include "tests/support/test_support.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

class MetadataClusterTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    synth::SetOptions set;
    set.out_dir = dir_->File("takes");
    set.per_class = 2;
    set.seed = 21;
    set.fps = 60;
    absl::StatusOr<std::vector<synth::WrittenTake>> takes = synth::WriteSyntheticSet(set);
    ASSERT_TRUE(takes.ok()) << takes.status();
    std::string tsv = "file\tcategory\tsubject\ttags\tsession\tdescription\n";
    int i = 0;
    for (const synth::WrittenTake& t : *takes) {
      absl::StrAppend(&tsv, t.file, "\t", t.params.class_name, "\t", 1 + i % 3, "\t", i % 2 ? "a,b" : "b", "\t",
                      i % 4, "\t", t.params.class_name, " number ", i, "\n");
      ++i;
    }
    testing::WriteFileOrDie(dir_->File("meta.tsv"), tsv);
    absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({set.out_dir});
    ASSERT_TRUE(files.ok()) << files.status();
    IndexBuildOptions options;
    options.num_shards = 2;
    absl::StatusOr<MetadataTable> table = ReadMetadataSidecar(dir_->File("meta.tsv"));
    ASSERT_TRUE(table.ok()) << table.status();
    options.metadata = *std::move(table);
    ASSERT_TRUE(BuildIndex(*files, dir_->File("index"), options).ok());
    first_id_ = std::filesystem::path(files->front()).stem().string();

    cluster::ClusterLayout layout;
    layout.shard_binary = MS_SHARD_BINARY;
    layout.coordinator_binary = MS_COORDINATOR_BINARY;
    layout.index_dir = dir_->File("index");
    layout.work_dir = dir_->File("servers");
    absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> c = cluster::LocalCluster::Start(layout);
    ASSERT_TRUE(c.ok()) << c.status();
    cluster_ = c->release();
  }
  static void TearDownTestSuite() {
    delete cluster_;
    delete dir_;
  }

  // `motionsearch ARGS` with --index or --server appended; its stdout, and the exit code in *code.
  static std::string Cli(std::vector<std::string> args, bool server, int* code = nullptr) {
    if (server) {
      args.insert(args.end(), {"--server", cluster_->coordinator_address(), "--insecure"});
    } else {
      args.insert(args.end(), {"--index", dir_->File("index")});
    }
    absl::StatusOr<cluster::CompletedRun> run = cluster::RunToCompletion(MS_CLI_BINARY, args, dir_->path());
    EXPECT_TRUE(run.ok()) << run.status();
    if (!run.ok()) return "";
    if (code != nullptr) *code = run->exit_code;
    if (code == nullptr) EXPECT_EQ(run->exit_code, 0) << args[0] << " " << args[1];
    return run->out;
  }
  static nlohmann::json CliJson(const std::vector<std::string>& args, bool server) {
    const std::string out = Cli(args, server);
    nlohmann::json j = nlohmann::json::parse(out, nullptr, /*allow_exceptions=*/false);
    EXPECT_FALSE(j.is_discarded()) << out;
    return j;
  }

  static testing::TempDir* dir_;
  static cluster::LocalCluster* cluster_;
  static std::string first_id_;
};

testing::TempDir* MetadataClusterTest::dir_ = nullptr;
cluster::LocalCluster* MetadataClusterTest::cluster_ = nullptr;
std::string MetadataClusterTest::first_id_;

TEST_F(MetadataClusterTest, QueryWhereAnswersAsEmbedded) {
  const std::vector<std::vector<std::string>> filters = {
      {"--where", "category=kick,walk,run"},
      {"--where", "performer<3", "--where", "tag=a"},
      {"--where", "description~NUMBER 1"},
      {"--where", "session!=0", "--exclude", first_id_},
      {"--where", "duration>0.5", "--where", "fps=60"},
  };
  int nonempty = 0;
  for (const std::vector<std::string>& where : filters) {
    std::vector<std::string> args = {"query", "--motion", first_id_, "--top", "4", "--json"};
    args.insert(args.end(), where.begin(), where.end());
    const nlohmann::json embedded = CliJson(args, false), remote = CliJson(args, true);
    ASSERT_TRUE(embedded.contains("results")) << embedded.dump();
    ASSERT_TRUE(remote.contains("results")) << remote.dump();
    EXPECT_EQ(remote["searched"], embedded["searched"]) << where[1];
    ASSERT_EQ(remote["results"].size(), embedded["results"].size()) << where[1];
    for (size_t i = 0; i < embedded["results"].size(); ++i) {
      for (const char* key : {"motion_id", "score", "frames", "query_frames", "node_scores", "mirrored"}) {
        EXPECT_EQ(remote["results"][i][key], embedded["results"][i][key]) << where[1] << " rank " << i + 1 << " " << key;
      }
      if (where.size() > 2 && where[2] == "--exclude") EXPECT_NE(embedded["results"][i]["motion_id"], first_id_);
    }
    nonempty += embedded["results"].empty() ? 0 : 1;
  }
  EXPECT_GE(nonempty, 4);
}

TEST_F(MetadataClusterTest, ListPagesAnswerAsEmbedded) {
  for (const std::vector<std::string>& where :
       std::vector<std::vector<std::string>>{{}, {"--where", "tag=a"}, {"--where", "category!=kick", "--where", "performer>=2"}}) {
    std::string token;
    int pages = 0, takes = 0;
    do {
      std::vector<std::string> args = {"list", "--page-size", "3", "--json"};
      args.insert(args.end(), where.begin(), where.end());
      if (!token.empty()) args.insert(args.end(), {"--page-token", token});
      const nlohmann::json embedded = CliJson(args, false), remote = CliJson(args, true);
      EXPECT_EQ(remote, embedded);
      token = embedded.value("next_page_token", "");
      takes += static_cast<int>(embedded["motions"].size());
      ++pages;
    } while (!token.empty() && pages < 100);
    EXPECT_GT(takes, 0);
    if (where.empty()) EXPECT_GT(pages, 2);
  }
  // The metadata is there, from the sidecar.
  const nlohmann::json page = CliJson({"list", "--json", "--where", "tag=a"}, true);
  ASSERT_FALSE(page["motions"].empty());
  for (const nlohmann::json& m : page["motions"]) {
    EXPECT_EQ(m["tags"], nlohmann::json({"a", "b"})) << m.dump();
    EXPECT_FALSE(m["category"].get<std::string>().empty());
    EXPECT_EQ(m["attributes"].count("session"), 1u);
    EXPECT_GT(m["duration_seconds"].get<double>(), 0);
  }
}

TEST_F(MetadataClusterTest, InfoAnswersAsEmbedded) {
  const nlohmann::json embedded = CliJson({"info", first_id_, "--json"}, false);
  EXPECT_EQ(CliJson({"info", first_id_, "--json"}, true), embedded);
  EXPECT_EQ(embedded["id"], first_id_);
  EXPECT_THAT(embedded["description"].get<std::string>(), HasSubstr(" number "));
  const std::string text = Cli({"info", first_id_}, true);
  EXPECT_THAT(text, HasSubstr("performer"));
  EXPECT_THAT(text, HasSubstr("session"));
  int code = 0;
  Cli({"info", "no_such_take"}, false, &code);
  EXPECT_EQ(code, 1);
  Cli({"info", "no_such_take"}, true, &code);
  EXPECT_EQ(code, 1);
}

TEST_F(MetadataClusterTest, BadFiltersAreRefusedBeforeFanOut) {
  std::unique_ptr<v1::MotionSearch::Stub> stub = v1::MotionSearch::NewStub(rpc::MakeChannel(cluster_->coordinator_address()));
  const auto call = [&](const auto& invoke) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    return invoke(&context);
  };
  v1::SearchRequest search;
  search.mutable_query()->set_motion_id(first_id_);
  search.add_where("duration<five");
  v1::SearchResponse search_response;
  grpc::Status st = call([&](grpc::ClientContext* c) { return stub->Search(c, search, &search_response); });
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(st.error_message(), HasSubstr("where: filter 'duration<five': expected a number after '<'"));

  v1::ListMotionsRequest list;
  list.add_where("fps~3");
  v1::ListMotionsResponse list_response;
  st = call([&](grpc::ClientContext* c) { return stub->ListMotions(c, list, &list_response); });
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(st.error_message(), HasSubstr("'~' needs a text field"));

  // The CLI refuses it as bad usage, before any call.
  int code = 0;
  Cli({"list", "--where", "category"}, true, &code);
  EXPECT_EQ(code, 2);
  Cli({"query", "--motion", first_id_, "--where", "=x"}, false, &code);
  EXPECT_EQ(code, 2);
}

}  // namespace
}  // namespace motionsearch
