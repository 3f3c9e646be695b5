// motionsearch-web's JSON API end to end (docs/web.md): the server as a real
// process, once embedded (--index over a synthetic index built here) and
// once in front of a live cluster (--server, tools/cluster's LocalCluster),
// driven with httplib's client. Every endpoint, every bad input with its HTTP
// status and JSON error, and search hits equal to the coordinator's own gRPC
// answer for the same request.
#include <algorithm>
#include <filesystem>
#include <map>
#include <regex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "web/server/http.h"

#include <nlohmann/json.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/import/assimp_writer.h"
#include "common/import/bvh_reader.h"
#include "common/import/import.h"
#include "common/index/index_writer.h"
#include "common/body/rig_map.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "rpc/serve.h"
#include "tests/support/test_support.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch::web {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::HasSubstr;

constexpr int kShards = 2;
constexpr char kIndexHtml[] = "<!doctype html><title>motionsearch</title>\n";
constexpr char kModuleJs[] = "export const answer = 42;\n";

class WebApiTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    synth::SetOptions set;
    set.out_dir = dir_->File("takes");
    set.per_class = 2;
    set.seed = 5;
    set.fps = 60;
    absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(set, IndexDir(), kShards);
    ASSERT_TRUE(files.ok()) << files.status();
    files_ = new std::vector<std::string>(*files);
    testing::WriteFileOrDie(dir_->File("static/index.html"), kIndexHtml);
    testing::WriteFileOrDie(dir_->File("static/vendor/module.js"), kModuleJs);
    testing::WriteFileOrDie(dir_->File("secret.txt"), "not to be served\n");

    cluster::ClusterLayout layout;
    layout.shard_binary = MS_SHARD_BINARY;
    layout.coordinator_binary = MS_COORDINATOR_BINARY;
    layout.index_dir = IndexDir();
    layout.work_dir = dir_->path();
    absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> c = cluster::LocalCluster::Start(layout);
    ASSERT_TRUE(c.ok()) << c.status();
    cluster_ = c->release();
    embedded_web_ = StartWeb({"--index", IndexDir()}, "web-index").release();
    remote_web_ = StartWeb({"--server", cluster_->coordinator_address(), "--insecure"}, "web-server").release();
    ASSERT_NE(embedded_web_, nullptr);
    ASSERT_NE(remote_web_, nullptr);
  }
  static void TearDownTestSuite() {
    delete embedded_web_;
    delete remote_web_;
    delete cluster_;
    delete files_;
    delete dir_;
  }

  static std::unique_ptr<cluster::ServerProcess> StartWeb(std::vector<std::string> args, const std::string& name) {
    for (const char* a : {"--listen", "127.0.0.1:0", "--static-dir"}) args.push_back(a);
    args.push_back(dir_->File("static"));
    args.push_back("--max-upload-mb");
    args.push_back("1");
    absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> web =
        cluster::ServerProcess::Start(MS_WEB_BINARY, args, dir_->path(), name);
    EXPECT_TRUE(web.ok()) << web.status();
    return web.ok() ? *std::move(web) : nullptr;
  }

  static std::string IndexDir() { return dir_->File("index"); }
  static std::string TakeFile(const std::string& id) { return dir_->File("takes/" + id + ".bvh"); }
  static std::vector<std::string> TakeIds() {
    std::vector<std::string> ids;
    for (const std::string& f : *files_) ids.push_back(fs::path(f).stem().string());
    std::sort(ids.begin(), ids.end());
    return ids;
  }

  // Both web servers: the embedded one and the one in front of the cluster.
  static std::vector<std::pair<std::string, cluster::ServerProcess*>> Webs() {
    return {{"--index", embedded_web_}, {"--server", remote_web_}};
  }

  static v1::ExportMotionResponse GrpcExport(const v1::ExportMotionRequest& request) {
    auto stub = v1::MotionSearch::NewStub(rpc::MakeChannel(cluster_->coordinator_address()));
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    v1::ExportMotionResponse response;
    grpc::Status st = stub->ExportMotion(&context, request, &response);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return response;
  }

  // The coordinator's own answer, for comparison.
  static v1::SearchResponse GrpcSearch(const v1::SearchRequest& request) {
    auto stub = v1::MotionSearch::NewStub(rpc::MakeChannel(cluster_->coordinator_address()));
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    v1::SearchResponse response;
    grpc::Status st = stub->Search(&context, request, &response);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return response;
  }

  static testing::TempDir* dir_;
  static std::vector<std::string>* files_;
  static cluster::LocalCluster* cluster_;
  static cluster::ServerProcess* embedded_web_;
  static cluster::ServerProcess* remote_web_;
};

testing::TempDir* WebApiTest::dir_ = nullptr;
std::vector<std::string>* WebApiTest::files_ = nullptr;
cluster::LocalCluster* WebApiTest::cluster_ = nullptr;
cluster::ServerProcess* WebApiTest::embedded_web_ = nullptr;
cluster::ServerProcess* WebApiTest::remote_web_ = nullptr;

httplib::Client ClientFor(const cluster::ServerProcess& web) {
  httplib::Client client("127.0.0.1", web.port());
  client.set_read_timeout(std::chrono::seconds(30));
  return client;
}

// The answer's JSON; a failed test for a transport error or a body that is not JSON.
struct Answer {
  int status = 0;
  json body;
  std::string content_type;
  std::string raw;
};

Answer ToAnswer(const httplib::Result& result) {
  Answer a;
  if (!result) {
    ADD_FAILURE() << "HTTP request failed: " << httplib::to_string(result.error());
    return a;
  }
  a.status = result->status;
  a.content_type = result->get_header_value("Content-Type");
  a.raw = result->body;
  if (a.content_type == "application/json") {
    a.body = json::parse(result->body, nullptr, /*allow_exceptions=*/false);
    EXPECT_FALSE(a.body.is_discarded()) << result->body;
  }
  return a;
}

Answer Get(const cluster::ServerProcess& web, const std::string& path) { return ToAnswer(ClientFor(web).Get(path)); }
Answer PostJson(const cluster::ServerProcess& web, const std::string& path, const std::string& body) {
  return ToAnswer(ClientFor(web).Post(path, body, "application/json"));
}

// The answer is `status` with a JSON error of `code` whose message has `text`.
void ExpectError(const Answer& a, int status, const std::string& code, const std::string& text) {
  EXPECT_EQ(a.status, status) << a.raw;
  EXPECT_EQ(a.content_type, "application/json") << a.raw;
  ASSERT_TRUE(a.body.is_object()) << a.raw;
  ASSERT_TRUE(a.body.contains("error")) << a.raw;
  EXPECT_EQ(a.body["error"]["status"], code) << a.raw;
  EXPECT_THAT(a.body["error"]["message"].get<std::string>(), HasSubstr(text)) << a.raw;
}

void ExpectSameHits(const json& got, const v1::SearchResponse& want) {
  ASSERT_TRUE(got["hits"].is_array()) << got.dump();
  ASSERT_EQ(got["hits"].size(), static_cast<size_t>(want.hits_size())) << got.dump();
  for (int i = 0; i < want.hits_size(); ++i) {
    const json& g = got["hits"][i];
    const v1::SearchHit& w = want.hits(i);
    SCOPED_TRACE(absl::StrCat("rank ", i + 1, ": ", w.motion_id()));
    EXPECT_EQ(g["rank"], i + 1);
    EXPECT_EQ(g["motion_id"], w.motion_id());
    EXPECT_EQ(g["score"].get<float>(), w.score());
    EXPECT_EQ(g["frames"], json::array({w.frames().begin(), w.frames().end()}));
    EXPECT_EQ(g["query_frames"], json::array({w.query_frames().begin(), w.query_frames().end()}));
    EXPECT_EQ(g["shard"], w.shard());
    EXPECT_EQ(g["mirrored"], w.mirrored());
    ASSERT_EQ(g["node_scores"].size(), static_cast<size_t>(w.node_scores_size()));
    for (int n = 0; n < w.node_scores_size(); ++n) EXPECT_EQ(g["node_scores"][n].get<float>(), w.node_scores(n));
    if (w.has_frame_similarity()) {
      EXPECT_EQ(g["frame_similarity"].get<float>(), w.frame_similarity());
    } else {
      EXPECT_TRUE(g["frame_similarity"].is_null());
    }
    EXPECT_TRUE(g["fps"].is_number()) << "the hit's take is in the list";
  }
  EXPECT_EQ(got["shards_total"], want.shards_total());
  EXPECT_EQ(got["shards_answered"], want.shards_answered());
  EXPECT_EQ(got["partial"], want.partial());
  EXPECT_EQ(got["motions_searched"], want.motions_searched());
  EXPECT_EQ(got["library_id"], want.library_id());
}

TEST_F(WebApiTest, StatusGivesTheClusterTheNodesAndThePresets) {
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    const Answer a = Get(*web, "/api/status");
    ASSERT_EQ(a.status, 200) << a.raw;
    EXPECT_EQ(a.body["num_shards"], kShards);
    EXPECT_EQ(a.body["num_motions"], static_cast<int>(files_->size()));
    EXPECT_EQ(a.body["healthy"], true);
    EXPECT_EQ(a.body["backend"]["mode"], mode == "--index" ? "index" : "server");
    if (mode == "--server") EXPECT_EQ(a.body["backend"]["target"], cluster_->coordinator_address());
    if (mode == "--index") EXPECT_EQ(a.body["backend"]["target"], IndexDir());
    ASSERT_EQ(a.body["nodes"].size(), 18u);
    EXPECT_EQ(a.body["nodes"][0], json({{"name", "whole_body"}, {"parent", nullptr}, {"leaf", false}}));
    EXPECT_EQ(a.body["nodes"][17], json({{"name", "right_foot"}, {"parent", "right_leg_foot"}, {"leaf", true}}));
    for (const char* preset : {"upper-body", "lower-body", "arms", "legs"}) {
      ASSERT_TRUE(a.body["presets"].contains(preset)) << preset;
      EXPECT_EQ(a.body["presets"][preset].size(), 18u);
    }
    EXPECT_EQ(a.body["presets"]["upper-body"]["upper_body"], 1);
    EXPECT_EQ(a.body["presets"]["upper-body"]["lower_body"], 0);
    ASSERT_EQ(a.body["shards"].size(), static_cast<size_t>(kShards));
    int motions = 0;
    for (const json& s : a.body["shards"]) {
      ASSERT_EQ(s["replicas"].size(), 1u);
      EXPECT_EQ(s["replicas"][0]["serving"], true);
      motions += s["replicas"][0]["num_motions"].get<int>();
    }
    EXPECT_EQ(motions, static_cast<int>(files_->size()));
    ExpectError(Get(*web, "/api/status?verbose=1"), 400, "INVALID_ARGUMENT", "unknown query parameter 'verbose'");
  }
}

TEST_F(WebApiTest, MotionPagesCoverEveryTakeOnce) {
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    std::vector<std::string> seen;
    for (int offset = 0;; offset += 3) {
      const Answer a = Get(*web, absl::StrCat("/api/motions?offset=", offset, "&limit=3"));
      ASSERT_EQ(a.status, 200) << a.raw;
      EXPECT_EQ(a.body["total"], static_cast<int>(files_->size()));
      EXPECT_EQ(a.body["offset"], offset);
      EXPECT_EQ(a.body["limit"], 3);
      EXPECT_EQ(a.body["partial"], false);
      if (a.body["motions"].empty()) break;
      EXPECT_LE(a.body["motions"].size(), 3u);
      for (const json& m : a.body["motions"]) {
        seen.push_back(m["id"]);
        EXPECT_EQ(m["fps"], 60);
        EXPECT_GT(m["num_frames"].get<int>(), 0);
        EXPECT_DOUBLE_EQ(m["duration_s"].get<double>(), m["num_frames"].get<double>() / 60);
        EXPECT_GE(m["shard"].get<int>(), 0);
        EXPECT_LT(m["shard"].get<int>(), kShards);
      }
    }
    EXPECT_EQ(seen, TakeIds()) << "every take once, by id ascending";
    const Answer all = Get(*web, "/api/motions");
    ASSERT_EQ(all.status, 200);
    EXPECT_EQ(all.body["limit"], 100);
    EXPECT_EQ(all.body["motions"].size(), files_->size());
  }
}

TEST_F(WebApiTest, MotionListFilters) {
  const std::vector<std::string> ids = TakeIds();
  const std::string some_class = ids[0].substr(0, ids[0].rfind('_'));
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    std::string upper = some_class;
    std::transform(upper.begin(), upper.end(), upper.begin(), ::toupper);
    const Answer q = Get(*web, "/api/motions?q=" + upper);
    ASSERT_EQ(q.status, 200) << q.raw;
    const int expected = static_cast<int>(
        std::count_if(ids.begin(), ids.end(), [&](const std::string& id) { return absl::StrContains(id, some_class); }));
    EXPECT_EQ(q.body["total"], expected);
    for (const json& m : q.body["motions"]) EXPECT_THAT(m["id"].get<std::string>(), HasSubstr(some_class));

    const Answer all = Get(*web, "/api/motions");
    std::map<int, int> per_shard;
    std::vector<double> durations;
    for (const json& m : all.body["motions"]) {
      ++per_shard[m["shard"].get<int>()];
      durations.push_back(m["duration_s"]);
    }
    for (int s = 0; s < kShards; ++s) {
      const Answer a = Get(*web, absl::StrCat("/api/motions?shard=", s));
      ASSERT_EQ(a.status, 200);
      EXPECT_EQ(a.body["total"], per_shard[s]);
      for (const json& m : a.body["motions"]) EXPECT_EQ(m["shard"], s);
    }
    std::sort(durations.begin(), durations.end());
    const double median = durations[durations.size() / 2];
    const std::string exact = absl::StrFormat("%.17g", median);
    const Answer longer = Get(*web, "/api/motions?min_duration_s=" + exact);
    const Answer shorter = Get(*web, "/api/motions?max_duration_s=" + exact);
    const int at_median = static_cast<int>(std::count(durations.begin(), durations.end(), median));
    EXPECT_EQ(longer.body["total"].get<int>() + shorter.body["total"].get<int>(),
              static_cast<int>(durations.size()) + at_median);
    for (const json& m : longer.body["motions"]) EXPECT_GE(m["duration_s"].get<double>(), median);

    ExpectError(Get(*web, "/api/motions?limit=0"), 400, "INVALID_ARGUMENT", "limit: expected a whole number from 1 to 1000");
    ExpectError(Get(*web, "/api/motions?limit=1001"), 400, "INVALID_ARGUMENT", "limit");
    ExpectError(Get(*web, "/api/motions?offset=-1"), 400, "INVALID_ARGUMENT", "offset");
    ExpectError(Get(*web, "/api/motions?shard=x"), 400, "INVALID_ARGUMENT", "shard");
    ExpectError(Get(*web, "/api/motions?min_duration_s=soon"), 400, "INVALID_ARGUMENT", "min_duration_s: expected seconds");
    ExpectError(Get(*web, "/api/motions?limt=5"), 400, "INVALID_ARGUMENT", "unknown query parameter 'limt'");
  }
}

TEST_F(WebApiTest, OneMotionOrNotFound) {
  const std::string id = TakeIds()[1];
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    const Answer a = Get(*web, "/api/motions/" + id);
    ASSERT_EQ(a.status, 200) << a.raw;
    EXPECT_EQ(a.body["id"], id);
    const Answer list = Get(*web, "/api/motions?q=" + id);
    EXPECT_EQ(list.body["motions"][0], a.body);
    ExpectError(Get(*web, "/api/motions/16_99"), 404, "NOT_FOUND", "no motion '16_99' in the index");
  }
}

TEST_F(WebApiTest, SearchByTakeEqualsTheGrpcAnswer) {
  const std::string id = TakeIds()[0];
  v1::SearchRequest request;
  request.mutable_query()->set_motion_id(id);
  request.mutable_query()->mutable_frames()->set_begin(0);
  request.mutable_query()->mutable_frames()->set_end(60);
  request.set_top_n(5);
  const v1::SearchResponse want = GrpcSearch(request);
  ASSERT_GT(want.hits_size(), 0);
  v1::SearchRequest weighted = request;
  weighted.set_preset("upper-body");
  (*weighted.mutable_weights())["left_arm_hand"] = 0.5f;
  weighted.mutable_match()->set_mode(v1::MATCH_MODE_WHOLE);
  weighted.set_include_self(true);
  weighted.add_exclude_ids(want.hits(0).motion_id());
  const v1::SearchResponse want_weighted = GrpcSearch(weighted);
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    const Answer a =
        PostJson(*web, "/api/search", json({{"query", {{"motion_id", id}, {"frames", {0, 60}}}}, {"top_n", 5}}).dump());
    ASSERT_EQ(a.status, 200) << a.raw;
    ExpectSameHits(a.body, want);
    EXPECT_EQ(a.body["match"]["mode"], "subsequence");
    EXPECT_GE(a.body["elapsed_ms"].get<double>(), 0);
    const Answer w = PostJson(*web, "/api/search",
                              json({{"query", {{"motion_id", id}, {"frames", {0, 60}}}},
                                    {"top_n", 5},
                                    {"preset", "upper-body"},
                                    {"weights", {{"left_arm_hand", 0.5}}},
                                    {"mode", "whole"},
                                    {"include_self", true},
                                    {"exclude_ids", {want.hits(0).motion_id()}}})
                                  .dump());
    ASSERT_EQ(w.status, 200) << w.raw;
    ExpectSameHits(w.body, want_weighted);
    EXPECT_EQ(w.body["match"]["mode"], "whole");
  }
}

TEST_F(WebApiTest, HybridSearchEqualsTheGrpcAnswer) {
  const std::vector<std::string> ids = TakeIds();
  v1::SearchRequest request;
  v1::QueryPart* whole = request.add_parts();
  whole->set_node("lower_body");
  whole->mutable_source()->set_motion_id(ids[0]);
  v1::QueryPart* arms = request.add_parts();
  arms->set_node("upper_body");
  arms->mutable_source()->set_motion_id(ids.back());
  const v1::SearchResponse want = GrpcSearch(request);
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    const Answer a = PostJson(*web, "/api/search",
                              json({{"parts",
                                     {{{"node", "lower_body"}, {"source", {{"motion_id", ids[0]}}}},
                                      {{"node", "upper_body"}, {"source", {{"motion_id", ids.back()}}}}}}})
                                  .dump());
    ASSERT_EQ(a.status, 200) << a.raw;
    ExpectSameHits(a.body, want);
  }
}

TEST_F(WebApiTest, SearchRefusesBadRequests) {
  const std::string id = TakeIds()[0];
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    ExpectError(PostJson(*web, "/api/search", "{\"query\": "), 400, "INVALID_ARGUMENT", "the body is not JSON");
    ExpectError(PostJson(*web, "/api/search", "[1]"), 400, "INVALID_ARGUMENT", "body: expected a JSON object");
    ExpectError(PostJson(*web, "/api/search", json({{"query", {{"motion_id", id}}}, {"topn", 3}}).dump()), 400,
                "INVALID_ARGUMENT", "unknown field 'topn'");
    ExpectError(PostJson(*web, "/api/search", json({{"query", {{"motion_id", id}}}, {"top_n", "ten"}}).dump()), 400,
                "INVALID_ARGUMENT", "top_n: expected a whole number");
    ExpectError(PostJson(*web, "/api/search", json({{"query", {{"motion_id", 7}}}}).dump()), 400, "INVALID_ARGUMENT",
                "query.motion_id: expected a string");
    ExpectError(PostJson(*web, "/api/search", json({{"query", {{"motion_id", id}, {"upload_id", "u1"}}}}).dump()), 400,
                "INVALID_ARGUMENT", "exactly one of motion_id and upload_id");
    ExpectError(PostJson(*web, "/api/search", json({{"query", {{"motion_id", id}}}, {"mode", "fuzzy"}}).dump()), 400,
                "INVALID_ARGUMENT", "mode: expected \"subsequence\" or \"whole\"");
    ExpectError(PostJson(*web, "/api/search", json({{"query", {{"motion_id", id}, {"frames", {30, 10}}}}}).dump()),
                400, "INVALID_ARGUMENT", "query.frames: expected begin < end");
    ExpectError(PostJson(*web, "/api/search", json({{"query", {{"motion_id", id}, {"frames", {0, 100000}}}}}).dump()),
                400, "INVALID_ARGUMENT", "100000");
    ExpectError(PostJson(*web, "/api/search", json({{"query", {{"motion_id", id}}}, {"preset", "tail"}}).dump()), 400,
                "INVALID_ARGUMENT", "tail");
    ExpectError(PostJson(*web, "/api/search", json({{"query", {{"motion_id", id}}}, {"weights", {{"wings", 1}}}}).dump()),
                400, "INVALID_ARGUMENT", "wings");
    ExpectError(PostJson(*web, "/api/search", json({{"top_n", 3}}).dump()), 400, "INVALID_ARGUMENT", "query");
    ExpectError(PostJson(*web, "/api/search", json({{"query", {{"motion_id", "16_99"}}}}).dump()), 404, "NOT_FOUND",
                "16_99");
    ExpectError(PostJson(*web, "/api/search", json({{"query", {{"upload_id", "u999"}}}}).dump()), 404, "NOT_FOUND",
                "no upload 'u999'");
  }
}

TEST_F(WebApiTest, UploadedTakeIsReadAtOnceAndSearchedAsTheGrpcFileQuery) {
  const std::string id = TakeIds()[2];
  const std::string content = testing::ReadFileForTest(TakeFile(id));
  ASSERT_FALSE(content.empty());
  v1::SearchRequest request;
  request.mutable_query()->mutable_file()->set_name("walk.bvh");
  request.mutable_query()->mutable_file()->set_content(content);
  request.set_top_n(4);
  const v1::SearchResponse want = GrpcSearch(request);
  absl::StatusOr<Motion> motion = LoadMotion(TakeFile(id));
  ASSERT_TRUE(motion.ok()) << motion.status();
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    const Answer up = ToAnswer(ClientFor(*web).Post(
        "/api/uploads", httplib::MultipartFormDataItems{{"file", content, "walk.bvh", "application/octet-stream"}}));
    ASSERT_EQ(up.status, 201) << up.raw;
    EXPECT_THAT(up.body["upload_id"].get<std::string>(), ::testing::StartsWith("u"));
    EXPECT_EQ(up.body["name"], "walk.bvh");
    EXPECT_EQ(up.body["fps"], 60);
    EXPECT_EQ(up.body["num_frames"], motion->num_frames);
    EXPECT_DOUBLE_EQ(up.body["duration_s"].get<double>(), motion->num_frames / 60.0);
    EXPECT_EQ(up.body["bvh"], content) << "a BVH upload plays as itself";
    ASSERT_EQ(up.body["joint_nodes"].size(), static_cast<size_t>(motion->skeleton.num_joints()));
    std::set<std::string> nodes(up.body["joint_nodes"].begin(), up.body["joint_nodes"].end());
    for (const char* leaf : {"head", "torso", "left_arm", "right_foot"}) EXPECT_EQ(nodes.count(leaf), 1u) << leaf;

    const Answer a = PostJson(*web, "/api/search",
                              json({{"query", {{"upload_id", up.body["upload_id"]}}}, {"top_n", 4}}).dump());
    ASSERT_EQ(a.status, 200) << a.raw;
    ExpectSameHits(a.body, want);
  }
}

TEST_F(WebApiTest, UploadsRefuseBadFiles) {
  const std::string content = testing::ReadFileForTest(TakeFile(TakeIds()[0]));
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    // A BVH cut short after its first lines: its reader names the file and the line.
    const std::string broken = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n";
    const Answer bad = ToAnswer(ClientFor(*web).Post(
        "/api/uploads", httplib::MultipartFormDataItems{{"file", broken, "broken.bvh", "application/octet-stream"}}));
    ExpectError(bad, 400, "INVALID_ARGUMENT", "broken.bvh:");
    EXPECT_TRUE(std::regex_search(bad.body["error"]["message"].get<std::string>(), std::regex("broken\\.bvh:[0-9]+")))
        << bad.raw;
    ExpectError(ToAnswer(ClientFor(*web).Post(
                    "/api/uploads", httplib::MultipartFormDataItems{{"file", content, "walk.txt", "text/plain"}})),
                400, "INVALID_ARGUMENT", "expected a .bvh, .amc, .fbx, .glb or .gltf file");
    ExpectError(ToAnswer(ClientFor(*web).Post(
                    "/api/uploads", httplib::MultipartFormDataItems{{"file", "", "walk.amc", "text/plain"}})),
                400, "INVALID_ARGUMENT", "needs its .asf skeleton");
    ExpectError(ToAnswer(ClientFor(*web).Post(
                    "/api/uploads", httplib::MultipartFormDataItems{{"other", content, "walk.bvh", "text/plain"}})),
                400, "INVALID_ARGUMENT", "in the field 'file'");
    ExpectError(PostJson(*web, "/api/uploads", "{}"), 400, "INVALID_ARGUMENT", "multipart/form-data");
    // Over --max-upload-mb (1 here): refused before it is read.
    const std::string big(2 << 20, 'x');
    ExpectError(ToAnswer(ClientFor(*web).Post(
                    "/api/uploads", httplib::MultipartFormDataItems{{"file", big, "big.bvh", "text/plain"}})),
                413, "PAYLOAD_TOO_LARGE", "--max-upload-mb (1 MB)");
    ExpectError(PostJson(*web, "/api/search", big), 413, "PAYLOAD_TOO_LARGE", "--max-upload-mb");
  }
}

TEST_F(WebApiTest, AnimationAndExportRefuseBadParameters) {
  const std::string id = TakeIds()[0];
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    for (const char* path : {"animation", "export.bvh"}) {
      SCOPED_TRACE(path);
      const std::string base = absl::StrCat("/api/motions/", id, "/", path);
      ExpectError(Get(*web, base + "?frames=10"), 400, "INVALID_ARGUMENT", "frames: expected A:B");
      ExpectError(Get(*web, base + "?frames=a:b"), 400, "INVALID_ARGUMENT", "frames: expected A:B");
      ExpectError(Get(*web, base + "?frames=30:10"), 400, "INVALID_ARGUMENT", "frames: expected A < B");
      ExpectError(Get(*web, base + "?mirror=maybe"), 400, "INVALID_ARGUMENT", "mirror: expected 1, true, 0 or false");
      ExpectError(Get(*web, base + "?speed=2"), 400, "INVALID_ARGUMENT", "unknown query parameter 'speed'");
    }
  }
}

TEST_F(WebApiTest, AnimationIsTheExportMotionAnswer) {
  const std::string id = TakeIds()[0];
  absl::StatusOr<Motion> take = LoadMotion(TakeFile(id));
  ASSERT_TRUE(take.ok()) << take.status();
  v1::ExportMotionRequest request;
  request.set_motion_id(id);
  request.mutable_frames()->set_begin(10);
  request.mutable_frames()->set_end(40);
  const v1::ExportMotionResponse want = GrpcExport(request);
  request.set_mirror(true);
  const v1::ExportMotionResponse want_mirrored = GrpcExport(request);
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    const Answer a = Get(*web, absl::StrCat("/api/motions/", id, "/animation?frames=10:40"));
    ASSERT_EQ(a.status, 200) << a.raw;
    EXPECT_EQ(a.body["id"], id);
    EXPECT_EQ(a.body["fps"], 60);
    EXPECT_EQ(a.body["num_frames"], take->num_frames);
    EXPECT_EQ(a.body["frames"], json::array({10, 40}));
    EXPECT_EQ(a.body["mirrored"], false);
    EXPECT_EQ(a.body["bvh"], want.bvh());
    EXPECT_EQ(a.body["joint_nodes"], json(std::vector<std::string>(want.joint_nodes().begin(), want.joint_nodes().end())));
    absl::StatusOr<Motion> played = ParseBvh(a.body["bvh"].get<std::string>(), "animation.bvh");
    ASSERT_TRUE(played.ok()) << played.status();
    EXPECT_EQ(played->num_frames, 30);
    EXPECT_EQ(a.body["joint_nodes"].size(), static_cast<size_t>(played->skeleton.num_joints()));

    const Answer mirrored = Get(*web, absl::StrCat("/api/motions/", id, "/animation?frames=10:40&mirror=1"));
    ASSERT_EQ(mirrored.status, 200) << mirrored.raw;
    EXPECT_EQ(mirrored.body["mirrored"], true);
    EXPECT_EQ(mirrored.body["bvh"], want_mirrored.bvh());
    EXPECT_NE(mirrored.body["bvh"], a.body["bvh"]);

    const Answer whole = Get(*web, absl::StrCat("/api/motions/", id, "/animation"));
    ASSERT_EQ(whole.status, 200) << whole.raw;
    EXPECT_EQ(whole.body["frames"], json::array({0, take->num_frames}));
    const Answer open_end = Get(*web, absl::StrCat("/api/motions/", id, "/animation?frames=20:"));
    EXPECT_EQ(open_end.body["frames"], json::array({20, take->num_frames}));
    const Answer open_start = Get(*web, absl::StrCat("/api/motions/", id, "/animation?frames=:15"));
    EXPECT_EQ(open_start.body["frames"], json::array({0, 15}));
  }
}

TEST_F(WebApiTest, ExportDownloadsTheRangeAsBvh) {
  const std::string id = TakeIds()[1];
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    httplib::Result r = ClientFor(*web).Get(absl::StrCat("/api/motions/", id, "/export.bvh?frames=5:25"));
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    EXPECT_EQ(r->get_header_value("Content-Disposition"), absl::StrCat("attachment; filename=\"", id, "_5-25.bvh\""));
    const Answer a = Get(*web, absl::StrCat("/api/motions/", id, "/animation?frames=5:25"));
    EXPECT_EQ(r->body, a.body["bvh"].get<std::string>()) << "the download is what the page plays";
    absl::StatusOr<Motion> written = ParseBvh(r->body, "export.bvh");
    ASSERT_TRUE(written.ok()) << written.status();
    EXPECT_EQ(written->num_frames, 20);
  }
}

TEST_F(WebApiTest, AnimationAndExportErrorsFromTheCoordinator) {
  const std::string id = TakeIds()[3];
  absl::StatusOr<Motion> take = LoadMotion(TakeFile(id));
  ASSERT_TRUE(take.ok()) << take.status();
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    for (const char* path : {"animation", "export.bvh"}) {
      SCOPED_TRACE(path);
      ExpectError(Get(*web, absl::StrCat("/api/motions/16_99/", path)), 404, "NOT_FOUND", "16_99");
      ExpectError(Get(*web, absl::StrCat("/api/motions/", id, "/", path, "?frames=0:", take->num_frames + 50)), 400,
                  "INVALID_ARGUMENT", absl::StrCat(take->num_frames + 50));
    }
  }
  // The take's source file gone: the coordinator cannot read its frames.
  const std::string moved = TakeFile(id) + ".away";
  fs::rename(TakeFile(id), moved);
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    ExpectError(Get(*web, absl::StrCat("/api/motions/", id, "/animation")), 409, "FAILED_PRECONDITION", id);
  }
  fs::rename(moved, TakeFile(id));
}

TEST_F(WebApiTest, ConvertedUploadPlaysAsItsBvh) {
  absl::StatusOr<Motion> take = LoadMotion(TakeFile(TakeIds()[4]));
  ASSERT_TRUE(take.ok()) << take.status();
  const std::string glb = dir_->File("walk.glb");
  ASSERT_TRUE(WriteAssimpFile(*take, glb, AssimpExportFormat::kGlb).ok());
  const std::string content = testing::ReadFileForTest(glb);
  absl::StatusOr<Motion> read = LoadMotion(glb);
  ASSERT_TRUE(read.ok()) << read.status();
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    const Answer up = ToAnswer(ClientFor(*web).Post(
        "/api/uploads", httplib::MultipartFormDataItems{{"file", content, "walk.glb", "model/gltf-binary"}}));
    ASSERT_EQ(up.status, 201) << up.raw;
    EXPECT_EQ(up.body["num_frames"], read->num_frames);
    absl::StatusOr<Motion> played = ParseBvh(up.body["bvh"].get<std::string>(), "upload.bvh");
    ASSERT_TRUE(played.ok()) << played.status();
    EXPECT_EQ(played->num_frames, read->num_frames);
    ASSERT_EQ(up.body["joint_nodes"].size(), static_cast<size_t>(played->skeleton.num_joints()));
    // Each joint's node is the one the played BVH's own rig gives it.
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(played->skeleton, {});
    ASSERT_TRUE(rig.ok()) << rig.status();
    for (int j = 0; j < played->skeleton.num_joints(); ++j) {
      const int slot = rig->joint_slot[j];
      EXPECT_EQ(up.body["joint_nodes"][j], slot < 0 ? "" : std::string(NodeName(SlotLeaf(slot))))
          << played->skeleton.joint(j).name;
    }
    const Answer a = PostJson(*web, "/api/search", json({{"query", {{"upload_id", up.body["upload_id"]}}}}).dump());
    EXPECT_EQ(a.status, 200) << a.raw;
  }
}

TEST_F(WebApiTest, UnknownPathsAndWrongMethodsAnswerJson) {
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    ExpectError(Get(*web, "/api/nope"), 404, "NOT_FOUND", "no API path '/api/nope'");
    ExpectError(Get(*web, "/api/uploads/u1/extra"), 404, "NOT_FOUND", "no API path");
    // A take id may hold '/' (one indexed from a subfolder): the rest of the path is the id.
    ExpectError(Get(*web, "/api/motions/a/b/c"), 404, "NOT_FOUND", "no motion 'a/b/c' in the index");
    ExpectError(Get(*web, "/api/motions/a/b/animation"), 404, "NOT_FOUND", "'a/b'");
    const Answer get_search = Get(*web, "/api/search");
    ExpectError(get_search, 405, "METHOD_NOT_ALLOWED", "this path takes POST");
    ExpectError(ToAnswer(ClientFor(*web).Delete("/api/status")), 405, "METHOD_NOT_ALLOWED", "this path takes GET");
    ExpectError(PostJson(*web, "/api/motions", "{}"), 405, "METHOD_NOT_ALLOWED", "GET");
    ExpectError(ToAnswer(ClientFor(*web).Put("/api/uploads", "x", "text/plain")), 405, "METHOD_NOT_ALLOWED", "POST");
  }
}

TEST_F(WebApiTest, StaticFilesWithTheirTypesAndNothingOutside) {
  for (const auto& [mode, web] : Webs()) {
    SCOPED_TRACE(mode);
    const Answer index = Get(*web, "/");
    EXPECT_EQ(index.status, 200);
    EXPECT_EQ(index.raw, kIndexHtml);
    EXPECT_EQ(index.content_type, "text/html; charset=utf-8");
    const Answer js = Get(*web, "/vendor/module.js");
    EXPECT_EQ(js.status, 200);
    EXPECT_EQ(js.raw, kModuleJs);
    EXPECT_EQ(js.content_type, "text/javascript; charset=utf-8");
    EXPECT_EQ(Get(*web, "/index.html").raw, kIndexHtml);
    EXPECT_EQ(Get(*web, "/missing.js").status, 404);
    EXPECT_EQ(Get(*web, "/vendor/").status, 404);
    for (const char* escape : {"/../secret.txt", "/vendor/../../secret.txt", "/%2e%2e/secret.txt", "/..%2fsecret.txt",
                               "/vendor%2f..%2f..%2fsecret.txt"}) {
      const Answer a = Get(*web, escape);
      EXPECT_NE(a.status, 200) << escape;
      EXPECT_THAT(a.raw, ::testing::Not(HasSubstr("not to be served"))) << escape;
    }
  }
}

// The cluster stopped under a running web server: every call it makes is UNAVAILABLE, 503.
TEST_F(WebApiTest, StoppedClusterIsServiceUnavailable) {
  cluster::ClusterLayout layout;
  layout.shard_binary = MS_SHARD_BINARY;
  layout.coordinator_binary = MS_COORDINATOR_BINARY;
  layout.index_dir = IndexDir();
  testing::TempDir work;
  layout.work_dir = work.path();
  absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> c = cluster::LocalCluster::Start(layout);
  ASSERT_TRUE(c.ok()) << c.status();
  std::unique_ptr<cluster::ServerProcess> web =
      StartWeb({"--server", (*c)->coordinator_address(), "--insecure", "--deadline-ms", "3000"}, "web-stopped");
  ASSERT_NE(web, nullptr);
  ASSERT_EQ(Get(*web, "/api/status").status, 200);
  (*c)->coordinator().Kill();
  const std::string target = (*c)->coordinator_address();
  ExpectError(Get(*web, "/api/status"), 503, "UNAVAILABLE", target);
  ExpectError(PostJson(*web, "/api/search", json({{"query", {{"motion_id", TakeIds()[0]}}}}).dump()), 503,
              "UNAVAILABLE", target);
  ExpectError(Get(*web, "/api/motions"), 503, "UNAVAILABLE", target);
  ExpectError(Get(*web, "/api/motions/" + TakeIds()[0] + "/animation"), 503, "UNAVAILABLE", target);
  EXPECT_EQ(Get(*web, "/").status, 200) << "the page itself is still served, to show the error";
  absl::StatusOr<int> exit = web->Terminate();
  ASSERT_TRUE(exit.ok()) << exit.status();
  EXPECT_EQ(*exit, 0) << "SIGTERM ends it cleanly";
}

// --index over a living folder: takes added while the page runs are listed
// and found, and after a reindex (a new library file) searches still answer.
TEST_F(WebApiTest, AnIndexFolderIsFollowedThroughAddsAndAReindex) {
  const std::string living = dir_->File("living");
  synth::SetOptions set;
  set.out_dir = dir_->File("living-takes");
  set.per_class = 1;
  set.seed = 9;
  set.fps = 60;
  absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(set, living, kShards);
  ASSERT_TRUE(files.ok()) << files.status();
  std::unique_ptr<cluster::ServerProcess> web = StartWeb({"--index", living}, "web-living");
  ASSERT_NE(web, nullptr);
  const auto total = [&] { return Get(*web, "/api/motions").body["total"].get<int>(); };
  EXPECT_EQ(total(), static_cast<int>(files->size()));
  {
    absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(living);
    ASSERT_TRUE(writer.ok()) << writer.status();
    ASSERT_TRUE((*writer)->Add({{"added/take", "take.bvh", testing::ReadFileForTest(TakeFile(TakeIds()[0])), "", {}}})
                    .ok());
    ASSERT_TRUE((*writer)->Reindex().ok());
  }
  // The page's list is kept a few seconds, the shards refresh every second.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (total() != static_cast<int>(files->size()) + 1 && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(total(), static_cast<int>(files->size()) + 1);
  Answer found;
  for (int i = 0; i < 100; ++i) {
    found = PostJson(*web, "/api/search", json({{"query", {{"motion_id", "added/take"}}}, {"top_n", 3}}).dump());
    if (found.status == 200) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_EQ(found.status, 200) << found.raw;
  ASSERT_FALSE(found.body["hits"].empty());
}

}  // namespace
}  // namespace motionsearch::web
