// The gRPC cluster end to end: motionsearch-shard and -coordinator processes
// on loopback over a 4-shard index of synthetic takes, checked against
// EmbeddedIndex on the same folder (rankings equal bit for bit) and under
// failure: shards killed, hung (SIGSTOP), restarted, serving another library.
#include <atomic>
#include <bit>
#include <chrono>
#include <filesystem>
#include <thread>

#include <grpcpp/client_context.h>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/synchronization/mutex.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "common/index/manifest.h"
#include "common/search/match_defaults.h"
#include "common/search/searcher.h"
#include "gmock/gmock.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "gtest/gtest.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "proto/wire.h"
#include "rpc/serve.h"
#include "tests/support/test_support.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::StartsWith;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr int kShards = 4;

// ---- Requests and expectations ----

// What a request that names no match constants searches with: the index's
// defaults (it has no query-defaults.json, so the built-in ones).
SearchOptions DefaultOptions() {
  SearchOptions options;
  options.match = BuiltInMatchDefaults();
  return options;
}

v1::MotionSource StoredSource(const std::string& id, std::optional<FrameRange> range = std::nullopt) {
  v1::MotionSource s;
  s.set_motion_id(id);
  wire::FramesToWire(range, &s);
  return s;
}

v1::MotionSource FileSource(const std::string& path, std::optional<FrameRange> range = std::nullopt) {
  v1::MotionSource s;
  s.mutable_file()->set_name(path);
  s.mutable_file()->set_content(testing::ReadFileForTest(path));
  wire::FramesToWire(range, &s);
  return s;
}

bool SameBits(float a, float b) { return std::bit_cast<uint32_t>(a) == std::bit_cast<uint32_t>(b); }

void ExpectSameHits(const google::protobuf::RepeatedPtrField<v1::SearchHit>& got, const std::vector<SearchHit>& want) {
  ASSERT_EQ(got.size(), static_cast<int>(want.size()));
  for (size_t i = 0; i < want.size(); ++i) {
    const v1::SearchHit& g = got[static_cast<int>(i)];
    const SearchHit& w = want[i];
    SCOPED_TRACE(absl::StrCat("rank ", i + 1, ": ", w.motion_id));
    EXPECT_EQ(g.motion_id(), w.motion_id);
    EXPECT_EQ(g.source_path(), w.source_path);
    EXPECT_TRUE(SameBits(g.score(), w.score)) << g.score() << " vs " << w.score;
    EXPECT_EQ(g.frames().begin(), w.frames.begin);
    EXPECT_EQ(g.frames().end(), w.frames.end);
    EXPECT_EQ(g.query_frames().begin(), w.query_frames.begin);
    EXPECT_EQ(g.query_frames().end(), w.query_frames.end);
    EXPECT_EQ(g.shard(), w.shard);
    EXPECT_EQ(g.mirrored(), w.mirrored);
    ASSERT_EQ(g.node_scores_size(), kNumBodyNodes);
    for (int n = 0; n < kNumBodyNodes; ++n) EXPECT_TRUE(SameBits(g.node_scores(n), w.node_scores[n])) << NodeName(NodeAt(n));
    ASSERT_EQ(g.has_frame_similarity(), w.frame_similarity.has_value());
    if (w.frame_similarity) {
      EXPECT_TRUE(SameBits(g.frame_similarity(), *w.frame_similarity));
    }
  }
}

class ClusterTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(
        {.out_dir = dir_->File("takes"), .per_class = 3, .seed = 11, .fps = 60}, IndexDir(), kShards);
    ASSERT_TRUE(files.ok()) << files.status();
    files_ = new std::vector<std::string>(*std::move(files));
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(IndexDir());
    ASSERT_TRUE(index.ok()) << index.status();
    index_ = index->release();
  }
  static void TearDownTestSuite() {
    delete index_;
    delete files_;
    delete dir_;
  }
  static std::string IndexDir() { return dir_->File("index"); }
  static std::string Take(const std::string& id) { return dir_->File("takes/" + id + ".bvh"); }

  void SetUp() override {
    work_ = std::make_unique<testing::TempDir>();
  }
  void TearDown() override {
    // The client first: a server's graceful shutdown waits for connected
    // clients to hang up, and an idle synchronous client notices the
    // server's GOAWAY only when gRPC's backup poller runs, every 5 s.
    stub_.reset();
    // Then the processes (SIGCONT, SIGTERM, SIGKILL), while their folder exists.
    cluster_.reset();
    work_.reset();
  }

  void StartCluster(std::vector<int> replicas = {}, std::vector<std::string> coordinator_flags = {}) {
    cluster::ClusterLayout layout;
    layout.shard_binary = MS_SHARD_BINARY;
    layout.coordinator_binary = MS_COORDINATOR_BINARY;
    layout.index_dir = IndexDir();
    layout.work_dir = work_->File("servers");
    layout.replicas = std::move(replicas);
    layout.coordinator_flags = std::move(coordinator_flags);
    absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> c = cluster::LocalCluster::Start(layout);
    ASSERT_TRUE(c.ok()) << c.status();
    cluster_ = *std::move(c);
    stub_ = v1::MotionSearch::NewStub(rpc::MakeChannel(cluster_->coordinator_address()));
  }

  grpc::Status Search(const v1::SearchRequest& request, v1::SearchResponse* response, milliseconds deadline = milliseconds(10000)) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + deadline);
    return stub_->Search(&context, request, response);
  }

  // grpc.health.v1's answer for `service` ("" for the process) at `address`.
  static grpc::health::v1::HealthCheckResponse::ServingStatus HealthOf(const std::string& address,
                                                                        const std::string& service) {
    auto health = grpc::health::v1::Health::NewStub(rpc::MakeChannel(address));
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + milliseconds(3000));
    grpc::Status st = health->Check(&context, request, &response);
    EXPECT_TRUE(st.ok()) << address << " " << service << ": " << st.error_message();
    return response.status();
  }
  static constexpr auto kServing = grpc::health::v1::HealthCheckResponse::SERVING;
  static constexpr auto kNotServing = grpc::health::v1::HealthCheckResponse::NOT_SERVING;

  // What the embedded engine answers, encoding the query as the CLI does.
  static EncodedQuery StoredQuery(const std::string& id, std::optional<FrameRange> range = std::nullopt) {
    const EncodedMotion* m = index_->FindMotion(id);
    EXPECT_NE(m, nullptr) << id;
    absl::StatusOr<EncodedQuery> q = QueryFromEncoded(*m, range);
    EXPECT_TRUE(q.ok()) << q.status();
    return q.ok() ? *q : EncodedQuery{};
  }
  static EncodedQuery FileQuery(const std::string& path, std::optional<FrameRange> range = std::nullopt) {
    absl::StatusOr<Motion> motion = LoadMotion(path);
    EXPECT_TRUE(motion.ok()) << motion.status();
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, {});
    EXPECT_TRUE(rig.ok()) << rig.status();
    absl::StatusOr<EncodedQuery> q = QueryFromMotion(*motion, *rig, index_->library(), range);
    EXPECT_TRUE(q.ok()) << q.status();
    return q.ok() ? *q : EncodedQuery{};
  }
  // The mirror images, as the CLI makes them (--mirror).
  static std::shared_ptr<const EncodedQuery> MirroredFileQuery(const std::string& path,
                                                               std::optional<FrameRange> range = std::nullopt) {
    absl::StatusOr<Motion> motion = LoadMotion(path);
    EXPECT_TRUE(motion.ok()) << motion.status();
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, {});
    EXPECT_TRUE(rig.ok()) << rig.status();
    absl::StatusOr<EncodedQuery> q = MirroredQueryFromMotion(*motion, *rig, index_->library(), range);
    EXPECT_TRUE(q.ok()) << q.status();
    return std::make_shared<const EncodedQuery>(q.ok() ? *q : EncodedQuery{});
  }
  static std::shared_ptr<const EncodedQuery> MirroredStoredQuery(const std::string& id,
                                                                 std::optional<FrameRange> range = std::nullopt) {
    return MirroredFileQuery(index_->FindMotion(id)->info.source_path, range);
  }
  // The embedded ranking over some shards only, as a partial cluster answers.
  static std::vector<SearchHit> SearchShards(const EncodedQuery& q, const SearchOptions& o, std::vector<int> shards) {
    std::vector<ShardAnswer> parts;
    for (int s : shards) parts.push_back(index_->shards()[s]->SearchPart(q, o));
    return MergeShardAnswers(std::move(parts), o.top_n);
  }

  // A request whose answer needs every shard and no stored take: a file upload.
  static v1::SearchRequest UploadRequest() {
    v1::SearchRequest r;
    *r.mutable_query() = FileSource(Take("walk_02"));
    r.set_top_n(30);
    return r;
  }
  static SearchOptions UploadOptions() {
    SearchOptions o = DefaultOptions();
    o.top_n = 30;
    return o;
  }

  static testing::TempDir* dir_;
  static std::vector<std::string>* files_;
  static EmbeddedIndex* index_;
  std::unique_ptr<testing::TempDir> work_;
  std::unique_ptr<cluster::LocalCluster> cluster_;
  std::unique_ptr<v1::MotionSearch::Stub> stub_;
};
testing::TempDir* ClusterTest::dir_ = nullptr;
std::vector<std::string>* ClusterTest::files_ = nullptr;
EmbeddedIndex* ClusterTest::index_ = nullptr;

// ---- a. Same ranking as the embedded engine ----

TEST_F(ClusterTest, MergedRankingEqualsTheEmbeddedEngineBitForBit) {
  StartCluster();
  struct Case {
    std::string name;
    v1::SearchRequest request;
    EncodedQuery query;
    SearchOptions options = DefaultOptions();
    std::string must_find;  // a take the answer must hold
  };
  std::vector<Case> cases;
  {
    Case c;
    c.name = "whole take by id, own take left out";
    *c.request.mutable_query() = StoredSource("walk_01");
    c.request.set_top_n(100);
    c.query = StoredQuery("walk_01");
    c.options.top_n = 100;
    c.options.exclude_ids = {"walk_01"};
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "frame range by id: its own frames left out, the rest of its take kept";
    *c.request.mutable_query() = StoredSource("walk_01", FrameRange{0, 60});
    c.request.set_top_n(100);
    c.query = StoredQuery("walk_01", FrameRange{0, 60});
    c.options.top_n = 100;
    c.options.exclude_regions = {OwnRegion("walk_01", FrameRange{0, 60})};
    c.must_find = "walk_01";
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "whole-take mode (the paper's) with its constants";
    *c.request.mutable_query() = StoredSource("kick_01");
    c.request.mutable_match()->set_mode(v1::MATCH_MODE_WHOLE);
    c.request.set_top_n(100);
    c.query = StoredQuery("kick_01");
    c.options.top_n = 100;
    c.options.match.mode = MatchMode::kWhole;
    c.options.match.salience = false;  // whole mode drops the default's salience
    c.options.exclude_ids = {"kick_01"};
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "frame range by id, own take kept";
    *c.request.mutable_query() = StoredSource("run_02", FrameRange{20, 120});
    c.request.set_include_self(true);
    c.request.set_top_n(5);
    c.query = StoredQuery("run_02", FrameRange{20, 120});
    c.options.top_n = 5;
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "BVH upload, default top 10";
    *c.request.mutable_query() = FileSource(Take("kick_02"));
    c.query = FileQuery(Take("kick_02"));
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "BVH upload, open-ended range, extra exclusions";
    *c.request.mutable_query() = FileSource(Take("squat_03"), FrameRange{30, -1});
    c.request.add_exclude_ids("squat_03");
    c.request.add_exclude_ids("squat_01");
    c.request.set_top_n(50);
    c.query = FileQuery(Take("squat_03"), FrameRange{30, -1});
    c.options.top_n = 50;
    c.options.exclude_ids = {"squat_03", "squat_01"};
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "hybrid of a stored take and a file range";
    v1::QueryPart* upper = c.request.add_parts();
    upper->set_node("upper_body");
    *upper->mutable_source() = StoredSource("punch_01");
    v1::QueryPart* lower = c.request.add_parts();
    lower->set_node("lower_body");
    *lower->mutable_source() = FileSource(Take("walk_02"), FrameRange{0, 200});
    c.request.set_top_n(100);
    c.query = HybridQuery({{BodyNode::kUpperBody, StoredQuery("punch_01")},
                           {BodyNode::kLowerBody, FileQuery(Take("walk_02"), FrameRange{0, 200})}},
                          FeatureLayoutOf(index_->library()));
    c.options.top_n = 100;
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "hybrid of two ranges of one length, refined";
    v1::QueryPart* upper = c.request.add_parts();
    upper->set_node("upper_body");
    *upper->mutable_source() = StoredSource("punch_01", FrameRange{0, 120});
    v1::QueryPart* lower = c.request.add_parts();
    lower->set_node("lower_body");
    *lower->mutable_source() = FileSource(Take("walk_02"), FrameRange{40, 160});
    c.request.set_top_n(20);
    c.query = HybridQuery({{BodyNode::kUpperBody, StoredQuery("punch_01", FrameRange{0, 120})},
                           {BodyNode::kLowerBody, FileQuery(Take("walk_02"), FrameRange{40, 160})}},
                          FeatureLayoutOf(index_->library()));
    EXPECT_FALSE(c.query.features.empty());
    c.options.top_n = 20;
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "frame range by id, not refined";
    *c.request.mutable_query() = StoredSource("run_02", FrameRange{20, 120});
    c.request.set_no_refine(true);
    c.request.set_top_n(10);
    c.query = StoredQuery("run_02", FrameRange{20, 120});
    c.options.top_n = 10;
    c.options.refine = false;
    c.options.exclude_regions = {OwnRegion("run_02", FrameRange{20, 120})};
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "preset, weights and match parameters";
    *c.request.mutable_query() = StoredSource("wave_01");
    c.request.set_preset("upper-body");
    (*c.request.mutable_weights())["left_hand"] = 2.5f;
    (*c.request.mutable_weights())["head"] = 0;
    c.request.mutable_match()->set_max_tolerance(0.05f);
    c.request.mutable_match()->set_min_con_num(3);
    c.request.mutable_match()->set_alpha(0.3f);
    c.request.set_top_n(100);
    c.query = StoredQuery("wave_01");
    c.options.top_n = 100;
    c.options.weights = *WeightsPreset("upper-body");
    c.options.weights[NodeIndex(BodyNode::kLeftHand)] = 2.5f;
    c.options.weights[NodeIndex(BodyNode::kHead)] = 0;
    c.options.match = {0.05f, 3, 0.3f, MatchMode::kSubsequence, BuiltInMatchDefaults().salience};
    c.options.exclude_ids = {"wave_01"};
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "mirror: BVH upload";
    *c.request.mutable_query() = FileSource(Take("kick_02"));
    c.request.set_mirror(true);
    c.request.set_top_n(30);
    c.query = FileQuery(Take("kick_02"));
    c.options.top_n = 30;
    c.options.match.mirror = true;
    c.options.mirrored_query = MirroredFileQuery(Take("kick_02"));
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "mirror: frame range by id, mirrored from its file, not refined";
    *c.request.mutable_query() = StoredSource("walk_01", FrameRange{10, 150});
    c.request.set_mirror(true);
    c.request.set_no_refine(true);
    c.request.set_top_n(100);
    c.query = StoredQuery("walk_01", FrameRange{10, 150});
    c.options.top_n = 100;
    c.options.refine = false;
    c.options.match.mirror = true;
    c.options.mirrored_query = MirroredStoredQuery("walk_01", FrameRange{10, 150});
    c.options.exclude_regions = {OwnRegion("walk_01", FrameRange{10, 150})};
    cases.push_back(c);
  }
  {
    Case c;
    c.name = "mirror: hybrid of a stored take and a file range, each part on its mirror node";
    v1::QueryPart* arm = c.request.add_parts();
    arm->set_node("left_arm_hand");
    *arm->mutable_source() = StoredSource("punch_01", FrameRange{0, 120});
    v1::QueryPart* lower = c.request.add_parts();
    lower->set_node("lower_body");
    *lower->mutable_source() = FileSource(Take("walk_02"), FrameRange{40, 160});
    c.request.set_mirror(true);
    c.request.set_top_n(20);
    const FeatureLayout layout = FeatureLayoutOf(index_->library());
    c.query = HybridQuery({{BodyNode::kLeftArmHand, StoredQuery("punch_01", FrameRange{0, 120})},
                           {BodyNode::kLowerBody, FileQuery(Take("walk_02"), FrameRange{40, 160})}},
                          layout);
    c.options.top_n = 20;
    c.options.match.mirror = true;
    c.options.mirrored_query = std::make_shared<const EncodedQuery>(
        HybridQuery({{BodyNode::kRightArmHand, *MirroredStoredQuery("punch_01", FrameRange{0, 120})},
                     {BodyNode::kLowerBody, *MirroredFileQuery(Take("walk_02"), FrameRange{40, 160})}},
                    layout));
    cases.push_back(c);
  }
  for (const bool salience : {false, true}) {
    Case c;
    c.name = absl::StrCat("salience ", salience ? "on" : "off", ", named");
    *c.request.mutable_query() = StoredSource("kick_02");
    c.request.mutable_match()->set_salience(salience);
    c.request.mutable_match()->set_min_con_num(2);
    c.request.set_top_n(30);
    c.query = StoredQuery("kick_02");
    c.options.top_n = 30;
    c.options.match.salience = salience;
    c.options.match.min_con_num = 2;
    c.options.exclude_ids = {"kick_02"};
    cases.push_back(c);
  }
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    v1::SearchResponse response;
    grpc::Status status = Search(c.request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(response.shards_total(), kShards);
    EXPECT_EQ(response.shards_answered(), kShards);
    EXPECT_FALSE(response.partial());
    EXPECT_EQ(response.shard_errors_size(), 0);
    EXPECT_EQ(response.motions_searched(), index_->num_motions());
    EXPECT_EQ(response.library_id(), index_->library().id());
    const std::vector<SearchHit> want = index_->Search(c.query, c.options);
    ASSERT_FALSE(want.empty());
    ExpectSameHits(response.hits(), want);
    if (!c.must_find.empty()) {
      EXPECT_TRUE(std::any_of(want.begin(), want.end(), [&](const SearchHit& h) { return h.motion_id == c.must_find; }));
    }
    EXPECT_EQ(response.match().mode(), wire::ModeToWire(c.options.match.mode));
    EXPECT_EQ(response.match().min_con_num(), c.options.match.min_con_num);
    EXPECT_EQ(response.match().salience(), c.options.match.salience);
    EXPECT_EQ(response.match().mirror(), c.options.match.mirror);
    if (c.options.mirrored_query != nullptr) {
      // The mirror takes part: some hit of the answer is the mirror's, and
      // the same query without it ranks otherwise.
      SearchOptions plain = c.options;
      plain.mirrored_query = nullptr;
      const std::vector<SearchHit> unmirrored = index_->Search(c.query, plain);
      EXPECT_TRUE(std::any_of(want.begin(), want.end(), [](const SearchHit& h) { return h.mirrored; }));
      EXPECT_TRUE(std::none_of(unmirrored.begin(), unmirrored.end(), [](const SearchHit& h) { return h.mirrored; }));
    }
  }
}

// The index's query defaults (query-defaults.json beside the library) are
// what the coordinator uses for every constant a request leaves unset.
TEST_F(ClusterTest, TheCoordinatorAnswersWithTheIndexsQueryDefaults) {
  MatchParams defaults = PaperMatchParams();
  defaults.min_con_num = 3;
  defaults.alpha = 0.25f;
  ASSERT_TRUE(WriteMatchDefaults(IndexDir(), defaults, "cluster test").ok());
  struct RemoveAfter {
    ~RemoveAfter() { std::filesystem::remove(MatchDefaultsPath(IndexDir())); }
  } remove_after;
  StartCluster();
  v1::SearchRequest request;
  *request.mutable_query() = StoredSource("kick_02");
  request.set_top_n(20);
  request.mutable_match()->set_max_tolerance(0.05f);  // set: overrides the default
  v1::SearchResponse response;
  grpc::Status status = Search(request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.match().mode(), v1::MATCH_MODE_WHOLE);
  EXPECT_EQ(response.match().min_con_num(), 3);
  EXPECT_EQ(response.match().alpha(), 0.25f);
  EXPECT_EQ(response.match().max_tolerance(), 0.05f);
  SearchOptions options;
  options.top_n = 20;
  options.match = defaults;
  options.match.max_tolerance = 0.05f;
  options.exclude_ids = {"kick_02"};
  ExpectSameHits(response.hits(), index_->Search(StoredQuery("kick_02"), options));
}

TEST_F(ClusterTest, CliPrintsTheSameResultsFromTheClusterAsFromTheIndex) {
  StartCluster();
  const std::vector<std::string> query = {"--part", "upper_body=motion:wave_02", "--part",
                                          "lower_body=" + Take("run_01") + "@10:150", "--preset", "upper-body",
                                          "--weights", "lower_body=0.5,left_foot=2", "--top", "7", "--json"};
  std::vector<std::string> local = {"query", "--index", IndexDir()}, remote = {"query", "--server",
                                                                                cluster_->coordinator_address(),
                                                                                "--insecure"};
  local.insert(local.end(), query.begin(), query.end());
  remote.insert(remote.end(), query.begin(), query.end());
  absl::StatusOr<cluster::CompletedRun> a = cluster::RunToCompletion(MS_CLI_BINARY, local, work_->path());
  absl::StatusOr<cluster::CompletedRun> b = cluster::RunToCompletion(MS_CLI_BINARY, remote, work_->path());
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->exit_code, 0) << a->out;
  ASSERT_EQ(b->exit_code, 0) << b->out;
  // The remote JSON is the local one plus the cluster's fields.
  const std::string cluster_fields = absl::StrCat("  \"partial\": false,\n");
  EXPECT_THAT(b->out, HasSubstr(cluster_fields));
  EXPECT_THAT(b->out, HasSubstr("\"shards_answered\": 4"));
  const size_t results = a->out.find("\"results\"");
  ASSERT_NE(results, std::string::npos);
  const std::string local_results = a->out.substr(results, a->out.find("\"searched\"") - results);
  EXPECT_THAT(b->out, HasSubstr(local_results));

  // The table, and status for a launcher.
  remote.pop_back();
  absl::StatusOr<cluster::CompletedRun> table = cluster::RunToCompletion(MS_CLI_BINARY, remote, work_->path());
  ASSERT_TRUE(table.ok());
  EXPECT_THAT(table->out, HasSubstr("7 results of 21 takes"));
  EXPECT_THAT(table->out, HasSubstr("shards answered 4 of 4\n"));
  absl::StatusOr<cluster::CompletedRun> status = cluster::RunToCompletion(
      MS_CLI_BINARY, {"status", "--server", cluster_->coordinator_address(), "--insecure"}, work_->path());
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(status->exit_code, 0) << status->out;
  EXPECT_THAT(status->out, HasSubstr("4 shards, 21 motions, healthy"));
}

TEST_F(ClusterTest, ListsGetsAndRejectsAsTheProtocolSays) {
  StartCluster();
  // Pages of 4 through every take, in id order.
  std::vector<std::string> listed;
  std::string token;
  for (int page = 0; page < 20; ++page) {
    v1::ListMotionsRequest request;
    request.set_page_size(4);
    request.set_page_token(token);
    v1::ListMotionsResponse response;
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
    ASSERT_TRUE(stub_->ListMotions(&context, request, &response).ok());
    EXPECT_FALSE(response.partial());
    for (const v1::MotionInfo& m : response.motions()) {
      listed.push_back(m.id());
      EXPECT_EQ(m.shard(), ShardOf(m.id(), kShards));
    }
    token = response.next_page_token();
    if (token.empty()) break;
  }
  std::vector<std::string> ids;
  for (const std::string& f : *files_) ids.push_back(fs::path(f).stem().string());
  std::sort(ids.begin(), ids.end());
  EXPECT_EQ(listed, ids);

  {
    v1::GetMotionRequest request;
    request.set_id("jump_02");
    v1::Motion response;
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
    ASSERT_TRUE(stub_->GetMotion(&context, request, &response).ok());
    absl::StatusOr<EncodedMotion> got = wire::MotionFromWire(response);
    ASSERT_TRUE(got.ok());
    EXPECT_EQ(*got, *index_->FindMotion("jump_02"));
    EXPECT_EQ(response.info().shard(), ShardOf("jump_02", kShards));
  }
  {
    v1::GetMotionRequest request;
    request.set_id("no_such_take");
    v1::Motion response;
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
    grpc::Status st = stub_->GetMotion(&context, request, &response);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_THAT(st.error_message(), HasSubstr("no motion 'no_such_take' in the index"));
  }

  // Malformed searches: INVALID_ARGUMENT (or NOT_FOUND), with a message that says what.
  auto expect_error = [&](v1::SearchRequest request, grpc::StatusCode code, const std::string& what) {
    v1::SearchResponse response;
    grpc::Status st = Search(request, &response);
    EXPECT_EQ(st.error_code(), code) << what << ": " << st.error_message();
    EXPECT_THAT(st.error_message(), HasSubstr(what));
  };
  v1::SearchRequest r;
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, "exactly one of query");
  *r.mutable_query() = StoredSource("walk_01");
  r.set_top_n(100001);
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, "top_n must be from 1 to 100000");
  r.set_top_n(0);
  (*r.mutable_weights())["elbow"] = 1;
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, "unknown body node 'elbow'");
  r.clear_weights();
  r.set_preset("tail");
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, "unknown preset 'tail'");
  r.clear_preset();
  *r.mutable_query() = StoredSource("walk_01", FrameRange{100000, 100010});
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, "are outside motion walk_01");
  *r.mutable_query() = StoredSource("nobody");
  expect_error(r, grpc::StatusCode::NOT_FOUND, "no motion 'nobody' in the index");
  *r.mutable_query() = FileSource(Take("walk_01"));
  r.mutable_query()->mutable_file()->set_content("HIERARCHY\nnonsense");
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, Take("walk_01"));
  r.mutable_query()->mutable_file()->set_name("walk.fbx");
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, "walk.fbx: expected a readable FBX file, assimp says '");
  r.mutable_query()->mutable_file()->set_name("walk.obj");
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, "walk.obj: expected a .bvh, .amc, .fbx, .glb or .gltf file");
  r.mutable_query()->mutable_file()->set_name("walk.amc");
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, "needs its .asf skeleton in asf_content");
  r.clear_query();
  v1::QueryPart* part = r.add_parts();
  part->set_node("tail");
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, "parts[0].node: unknown body node 'tail'");
  part->set_node("upper_body");
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, "parts[0].source: give a motion_id or a file");
  r.add_rig_maps("not a rig map");
  *part->mutable_source() = StoredSource("walk_01");
  expect_error(r, grpc::StatusCode::INVALID_ARGUMENT, "rig_maps[0]");
}

TEST_F(ClusterTest, ShardServiceChecksEveryRequestItGets) {
  StartCluster();
  auto shard = v1::ShardService::NewStub(rpc::MakeChannel(cluster_->replica(1).address()));
  auto call = [&](const v1::ShardSearchRequest& request) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
    v1::ShardSearchResponse response;
    return shard->Search(&context, request, &response);
  };
  v1::ShardSearchRequest good;
  good.set_library_id(index_->library().id());
  wire::ToWire(StoredQuery("walk_01"), good.mutable_query());
  wire::ToWire(SearchOptions(), &good);
  EXPECT_TRUE(call(good).ok());

  v1::ShardSearchRequest r = good;
  r.mutable_query()->mutable_lists()->RemoveLast();
  EXPECT_EQ(call(r).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  r = good;
  r.mutable_query()->mutable_lists(3)->add_entries()->set_pattern(1 << 30);
  EXPECT_THAT(call(r).error_message(), HasSubstr("is not in the library"));
  r = good;
  r.mutable_query()->mutable_lists(0)->add_entries()->set_pattern(-5);
  EXPECT_EQ(call(r).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  r = good;
  r.mutable_weights()->RemoveLast();
  EXPECT_EQ(call(r).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  r = good;
  r.set_top_n(0);
  EXPECT_EQ(call(r).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  r = good;
  r.set_min_con_num(0);
  EXPECT_EQ(call(r).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  r = good;
  r.set_mode(v1::MATCH_MODE_WHOLE);
  r.set_salience(true);
  EXPECT_THAT(call(r).error_message(), HasSubstr("salience applies to subsequence mode only"));
  r = good;
  r.set_library_id("another");
  EXPECT_EQ(call(r).error_code(), grpc::StatusCode::FAILED_PRECONDITION);

  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
  v1::ShardListMotionsRequest list;
  list.set_library_id(index_->library().id());
  list.set_limit(0);
  v1::ShardListMotionsResponse listed;
  EXPECT_EQ(shard->ListMotions(&context, list, &listed).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

// ---- b. A shard down: partial, or UNAVAILABLE when strict ----

TEST_F(ClusterTest, AKilledShardMakesAnswersPartialAndStrictOnesFail) {
  StartCluster();
  cluster_->replica(1).Kill();
  v1::SearchResponse response;
  grpc::Status status = Search(UploadRequest(), &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_TRUE(response.partial());
  EXPECT_EQ(response.shards_total(), kShards);
  EXPECT_EQ(response.shards_answered(), kShards - 1);
  ASSERT_EQ(response.shard_errors_size(), 1);
  EXPECT_THAT(response.shard_errors(0), StartsWith("shard 1: UNAVAILABLE"));
  EXPECT_EQ(response.motions_searched(), index_->num_motions() - index_->shards()[1]->num_motions());
  ExpectSameHits(response.hits(), SearchShards(FileQuery(Take("walk_02")), UploadOptions(), {0, 2, 3}));

  v1::SearchRequest strict = UploadRequest();
  strict.set_strict(true);
  status = Search(strict, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_THAT(status.error_message(), HasSubstr("strict: 1 of 4 shards did not answer"));

  absl::StatusOr<cluster::CompletedRun> cli = cluster::RunToCompletion(
      MS_CLI_BINARY, {"status", "--server", cluster_->coordinator_address(), "--insecure"}, work_->path());
  ASSERT_TRUE(cli.ok());
  EXPECT_EQ(cli->exit_code, 1);
  EXPECT_THAT(cli->out, HasSubstr("NOT HEALTHY"));
}

// Killed while queries are in flight: no query fails or hangs. Shard 1 has
// one replica, so after its kill the answers lack it (partial, and equal to
// the other shards' merge); shard 2 loses one of two replicas and is never
// missing. Answers before the kill are complete.
TEST_F(ClusterTest, ShardsKilledUnderLoadGivePartialAnswersNeverFailures) {
  StartCluster({1, 1, 2, 1});
  const std::vector<SearchHit> complete = index_->Search(FileQuery(Take("walk_02")), UploadOptions());
  const std::vector<SearchHit> without_1 = SearchShards(FileQuery(Take("walk_02")), UploadOptions(), {0, 2, 3});
  std::atomic<bool> killed{false}, stop{false};
  std::atomic<int> answers_after_kill{0};
  std::vector<std::string> problems;
  absl::Mutex mu;
  auto client = [&] {
    while (!stop.load()) {
      const bool after_kill = killed.load();  // read before the call: the kill happened before it started
      v1::SearchResponse response;
      const grpc::Status status = Search(UploadRequest(), &response, milliseconds(5000));
      absl::MutexLock lock(&mu);
      if (!status.ok()) {
        problems.push_back(absl::StrCat("failed: ", status.error_message()));
      } else if (response.partial() && (response.shards_answered() != kShards - 1 ||
                                        !absl::StartsWith(response.shard_errors(0), "shard 1:"))) {
        problems.push_back(absl::StrCat("partial without shard 1 only: ", absl::StrJoin(response.shard_errors(), "; ")));
      } else if (after_kill && !response.partial()) {
        problems.push_back("complete after shard 1 was killed");
      } else {
        std::vector<SearchHit> hits;
        for (const v1::SearchHit& h : response.hits()) hits.push_back(*wire::HitFromWire(h));
        const std::vector<SearchHit>& want = response.partial() ? without_1 : complete;
        if (hits.size() != want.size() || !std::equal(hits.begin(), hits.end(), want.begin(), [](auto& a, auto& b) {
              return a.motion_id == b.motion_id && a.score == b.score;
            })) {
          problems.push_back("a ranking that is neither the complete nor the partial one");
        }
        if (after_kill) ++answers_after_kill;
      }
    }
  };
  std::vector<std::thread> clients;
  for (int c = 0; c < 3; ++c) clients.emplace_back(client);
  std::this_thread::sleep_for(milliseconds(300));
  cluster_->replica(1).Kill();
  cluster_->replica(2, 0).Kill();
  killed = true;
  std::this_thread::sleep_for(milliseconds(700));
  stop = true;
  for (std::thread& t : clients) t.join();
  EXPECT_THAT(problems, ::testing::IsEmpty());
  EXPECT_GT(answers_after_kill.load(), 3);
}

// ---- c. A replica down or hung: its sibling answers ----

TEST_F(ClusterTest, AKilledReplicaIsReplacedByItsSibling) {
  StartCluster({1, 1, 2, 1});
  cluster_->replica(2, 0).Kill();
  const std::vector<SearchHit> want = index_->Search(FileQuery(Take("walk_02")), UploadOptions());
  for (int i = 0; i < 6; ++i) {
    v1::SearchResponse response;
    grpc::Status status = Search(UploadRequest(), &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_FALSE(response.partial()) << i;
    ExpectSameHits(response.hits(), want);
  }
}

TEST_F(ClusterTest, AHungReplicaCostsOneAttemptTimeoutThenItsSiblingAnswers) {
  StartCluster({1, 1, 2, 1}, {"--attempt-timeout-ms", "300"});
  cluster_->replica(2, 1).Pause();
  const std::vector<SearchHit> want = index_->Search(FileQuery(Take("walk_02")), UploadOptions());
  const Clock::time_point start = Clock::now();
  for (int i = 0; i < 6; ++i) {
    v1::SearchResponse response;
    grpc::Status status = Search(UploadRequest(), &response, milliseconds(5000));
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_FALSE(response.partial()) << i;
    ExpectSameHits(response.hits(), want);
  }
  // At most one or two calls wait out the 300 ms attempt on the hung replica.
  EXPECT_LT(Clock::now() - start, milliseconds(3000));
  cluster_->replica(2, 1).Resume();
}

// ---- d. A restarted shard serves again ----

TEST_F(ClusterTest, ARestartedShardServesAgainWithinAFewSeconds) {
  StartCluster();
  cluster_->replica(3).Kill();
  v1::SearchResponse response;
  ASSERT_TRUE(Search(UploadRequest(), &response).ok());
  EXPECT_TRUE(response.partial());

  ASSERT_TRUE(cluster_->Restart(3).ok());
  const Clock::time_point restarted = Clock::now();
  bool whole = false;
  while (!whole && Clock::now() - restarted < milliseconds(10000)) {
    response.Clear();
    ASSERT_TRUE(Search(UploadRequest(), &response).ok());
    whole = !response.partial();
    if (!whole) std::this_thread::sleep_for(milliseconds(50));
  }
  ASSERT_TRUE(whole) << "still partial 10 s after the restart";
  EXPECT_LT(Clock::now() - restarted, milliseconds(3000));  // reconnect backoff is at most 1 s
  ExpectSameHits(response.hits(), index_->Search(FileQuery(Take("walk_02")), UploadOptions()));
}

TEST_F(ClusterTest, ACoordinatorStartedBeforeItsShardsServesOnceTheyComeUp) {
  StartCluster();
  // Every shard down, then a fresh coordinator for their addresses.
  std::vector<std::string> args = {"--library", IndexDir() + "/" + kLibraryFileName, "--readiness-interval-ms", "200",
                                   "--insecure", "--shard-insecure"};
  for (int s = 0; s < kShards; ++s) {
    args.insert(args.end(), {"--shard", cluster_->replica(s).address()});
    cluster_->replica(s).Kill();
  }
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> coordinator =
      cluster::ServerProcess::Start(MS_COORDINATOR_BINARY, args, work_->File("servers"), "early-coordinator");
  ASSERT_TRUE(coordinator.ok()) << coordinator.status();
  auto stub = v1::MotionSearch::NewStub(rpc::MakeChannel((*coordinator)->address()));
  auto search = [&](v1::SearchResponse* response) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + milliseconds(3000));
    return stub->Search(&context, UploadRequest(), response);
  };
  v1::SearchResponse response;
  grpc::Status st = search(&response);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_THAT(st.error_message(), HasSubstr("no shard answered"));
  // Alive, but not ready: no shard to answer with.
  const std::string address = (*coordinator)->address();
  EXPECT_EQ(HealthOf(address, ""), kServing);
  EXPECT_EQ(HealthOf(address, "motionsearch.v1.MotionSearch"), kNotServing);

  for (int s = 0; s < kShards; ++s) ASSERT_TRUE(cluster_->Restart(s).ok());
  const Clock::time_point up = Clock::now();
  bool whole = false;
  while (!whole && Clock::now() - up < milliseconds(10000)) {
    response.Clear();
    whole = search(&response).ok() && !response.partial();
    if (!whole) std::this_thread::sleep_for(milliseconds(50));
  }
  ASSERT_TRUE(whole) << "not whole 10 s after the shards came up";
  // Ready once the next readiness check (every 200 ms here) finds them.
  const Clock::time_point answered = Clock::now();
  while (HealthOf(address, "motionsearch.v1.MotionSearch") != kServing && Clock::now() - answered < milliseconds(5000)) {
    std::this_thread::sleep_for(milliseconds(50));
  }
  EXPECT_EQ(HealthOf(address, "motionsearch.v1.MotionSearch"), kServing);
  ExpectSameHits(response.hits(), index_->Search(FileQuery(Take("walk_02")), UploadOptions()));
}

// ---- e. Deadlines: a hung shard never hangs the caller ----

TEST_F(ClusterTest, AHungShardEndsInTimeWithDeadlineOrPartialAnswer) {
  StartCluster();
  cluster_->replica(0).Pause();

  v1::SearchRequest strict = UploadRequest();
  strict.set_strict(true);
  v1::SearchResponse response;
  Clock::time_point start = Clock::now();
  grpc::Status status = Search(strict, &response, milliseconds(500));
  EXPECT_TRUE(status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED ||
              status.error_code() == grpc::StatusCode::UNAVAILABLE)
      << status.error_code() << ": " << status.error_message();
  EXPECT_LT(Clock::now() - start, milliseconds(1500));

  // Not strict: the coordinator keeps time back to answer with what it has.
  start = Clock::now();
  status = Search(UploadRequest(), &response, milliseconds(1500));
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_TRUE(response.partial());
  ASSERT_EQ(response.shard_errors_size(), 1);
  // DEADLINE_EXCEEDED, or UNAVAILABLE when the connection was still being
  // made (the hung server never sends its HTTP/2 settings).
  EXPECT_THAT(response.shard_errors(0), StartsWith("shard 0: "));
  EXPECT_LT(Clock::now() - start, milliseconds(2500));

  // A take held by the hung shard cannot be fetched, promptly.
  std::string held;
  for (const EncodedMotion& m : index_->shards()[0]->shard().motions) held = m.info.id;
  ASSERT_FALSE(held.empty());
  v1::SearchRequest by_id;
  *by_id.mutable_query() = StoredSource(held);
  start = Clock::now();
  status = Search(by_id, &response, milliseconds(500));
  EXPECT_TRUE(status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED ||
              status.error_code() == grpc::StatusCode::UNAVAILABLE)
      << status.error_message();
  EXPECT_LT(Clock::now() - start, milliseconds(1500));

  cluster_->replica(0).Resume();
  response.Clear();
  ASSERT_TRUE(Search(UploadRequest(), &response).ok());
  EXPECT_FALSE(response.partial());
}

// ---- f. A shard of another library ----

TEST_F(ClusterTest, AShardOfAnotherLibraryIsRefusedAndReportedNotServing) {
  // Another library: the same kind of takes, fewer of them.
  const std::string other = work_->File("other-index");
  IndexBuildOptions options;
  options.num_shards = kShards;
  std::vector<std::string> some(files_->begin(), files_->begin() + 12);
  absl::StatusOr<IndexBuildReport> report = BuildIndex(some, other, options);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_NE(report->library_id, index_->library().id());

  StartCluster();
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> foreign = cluster::ServerProcess::Start(
      MS_SHARD_BINARY, {"--index", other, "--shard", "1", "--insecure"}, work_->File("servers"), "foreign");
  ASSERT_TRUE(foreign.ok()) << foreign.status();

  // Asked about the coordinator's library, the foreign shard refuses, naming both.
  auto shard = v1::ShardService::NewStub(rpc::MakeChannel((*foreign)->address()));
  v1::ShardSearchRequest request;
  request.set_library_id(index_->library().id());
  wire::ToWire(StoredQuery("walk_01"), request.mutable_query());
  wire::ToWire(SearchOptions(), &request);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
  v1::ShardSearchResponse shard_response;
  grpc::Status st = shard->Search(&context, request, &shard_response);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(st.error_message(), HasSubstr(report->library_id));
  EXPECT_THAT(st.error_message(), HasSubstr(index_->library().id()));

  // A coordinator whose shard 1 is the foreign server.
  std::vector<std::string> args = {"--library", IndexDir() + "/" + kLibraryFileName, "--insecure", "--shard-insecure"};
  for (int s = 0; s < kShards; ++s) {
    args.insert(args.end(), {"--shard", s == 1 ? (*foreign)->address() : cluster_->replica(s).address()});
  }
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> coordinator =
      cluster::ServerProcess::Start(MS_COORDINATOR_BINARY, args, work_->File("servers"), "mixed-coordinator");
  ASSERT_TRUE(coordinator.ok()) << coordinator.status();
  auto stub = v1::MotionSearch::NewStub(rpc::MakeChannel((*coordinator)->address()));

  grpc::ClientContext search_context;
  search_context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
  v1::SearchResponse response;
  ASSERT_TRUE(stub->Search(&search_context, UploadRequest(), &response).ok());
  EXPECT_TRUE(response.partial());
  ASSERT_EQ(response.shard_errors_size(), 1);
  EXPECT_THAT(response.shard_errors(0), StartsWith("shard 1: FAILED_PRECONDITION"));

  grpc::ClientContext status_context;
  status_context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
  v1::ClusterStatus status;
  ASSERT_TRUE(stub->GetClusterStatus(&status_context, v1::ClusterStatusRequest(), &status).ok());
  EXPECT_FALSE(status.healthy());
  EXPECT_EQ(status.library_id(), index_->library().id());
  EXPECT_EQ(status.nodes_size(), kNumBodyNodes);
  ASSERT_EQ(status.shards_size(), kShards);
  for (const v1::ShardStatus& s : status.shards()) {
    ASSERT_EQ(s.replicas_size(), 1);
    EXPECT_EQ(s.replicas(0).serving(), s.shard() != 1) << s.shard();
  }
  EXPECT_THAT(status.shards(1).replicas(0).error(), HasSubstr("FAILED_PRECONDITION: serves library " + report->library_id));
  EXPECT_EQ(status.num_motions(), index_->num_motions() - index_->shards()[1]->num_motions());
}

TEST_F(ClusterTest, ATopologyWithTheWrongShardCountIsRefused) {
  StartCluster();
  // Three of the index's four shards: shard 3's motions would be missed silently.
  std::vector<std::string> args = {"--library", IndexDir() + "/" + kLibraryFileName, "--insecure", "--shard-insecure"};
  for (int s = 0; s < 3; ++s) args.insert(args.end(), {"--shard", cluster_->replica(s).address()});
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> coordinator =
      cluster::ServerProcess::Start(MS_COORDINATOR_BINARY, args, work_->File("servers"), "three-coordinator");
  ASSERT_TRUE(coordinator.ok()) << coordinator.status();
  auto stub = v1::MotionSearch::NewStub(rpc::MakeChannel((*coordinator)->address()));
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
  v1::SearchResponse response;
  grpc::Status st = stub->Search(&context, UploadRequest(), &response);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_THAT(st.error_message(), HasSubstr("answered as shard 0 of 4, but the topology lists it as shard 0 of 3"));
}

// ---- g. Health, and a graceful SIGTERM ----

TEST_F(ClusterTest, HealthSaysServingAndSigtermExitsCleanly) {
  StartCluster();
  const auto check = HealthOf;
  EXPECT_EQ(check(cluster_->coordinator_address(), ""), kServing);
  EXPECT_EQ(check(cluster_->coordinator_address(), "motionsearch.v1.MotionSearch"), kServing);
  EXPECT_EQ(check(cluster_->replica(2).address(), ""), kServing);
  EXPECT_EQ(check(cluster_->replica(2).address(), "motionsearch.v1.ShardService"), kServing);

  // Terminate fails when the process is still running 5 s after SIGTERM (its
  // grace is shorter); how much sooner it goes is not asserted, as the machine
  // may be loaded.
  for (cluster::ServerProcess* p : {&cluster_->coordinator(), &cluster_->replica(2)}) {
    absl::StatusOr<int> code = p->Terminate(absl::Seconds(5));
    ASSERT_TRUE(code.ok()) << code.status();
    EXPECT_EQ(*code, 0) << p->LogTail();
    EXPECT_THAT(p->LogTail(), HasSubstr("shutting down"));
  }
}

}  // namespace
}  // namespace motionsearch
