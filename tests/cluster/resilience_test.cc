// The coordinator's serving model under trouble, with real motionsearch-shard
// and -coordinator processes on loopback: a stopped shard costs a
// query at most its budget, hedging routes around a stopped replica, a
// changed topology file is used without a restart (and a bad one refused),
// undecodable requests answer INVALID_ARGUMENT, a caller who cancels frees
// the call, and a deadline past the cap is cut. Every bound is generous:
// the shared CI machine is slow, the failures tested are seconds long.
#include <atomic>
#include <chrono>
#include <cstdio>
#include <map>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <thread>

#include <grpcpp/client_context.h>
#include <grpcpp/generic/generic_stub.h>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "common/index/manifest.h"
#include "common/search/match_defaults.h"
#include "common/search/searcher.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "proto/wire.h"
#include "rpc/serve.h"
#include "tests/support/test_support.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr int kShards = 4;

class ResilienceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    synth::SetOptions set;
    set.out_dir = dir_->File("takes");
    set.per_class = 2;
    set.seed = 23;
    set.fps = 60;
    absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(set, dir_->File("index"), kShards);
    ASSERT_TRUE(files.ok()) << files.status();
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir_->File("index"));
    ASSERT_TRUE(index.ok()) << index.status();
    index_ = index->release();
  }
  static void TearDownTestSuite() {
    delete index_;
    delete dir_;
  }
  void SetUp() override { work_ = std::make_unique<testing::TempDir>(); }
  void TearDown() override {
    stub_.reset();
    coordinator_.reset();
    cluster_.reset();
    extra_.clear();
    work_.reset();
  }

  static std::string IndexDir() { return dir_->File("index"); }
  static std::string LibraryPath() { return IndexDir() + "/" + kLibraryFileName; }
  static std::string Take(const std::string& id) { return dir_->File("takes/" + id + ".bvh"); }
  std::string ServersDir() const { return work_->File("servers"); }

  void StartCluster(std::vector<int> replicas, std::vector<std::string> coordinator_flags) {
    cluster::ClusterLayout layout;
    layout.shard_binary = MS_SHARD_BINARY;
    layout.coordinator_binary = MS_COORDINATOR_BINARY;
    layout.index_dir = IndexDir();
    layout.work_dir = ServersDir();
    layout.replicas = std::move(replicas);
    layout.coordinator_flags = std::move(coordinator_flags);
    absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> c = cluster::LocalCluster::Start(layout);
    ASSERT_TRUE(c.ok()) << c.status();
    cluster_ = *std::move(c);
    stub_ = v1::MotionSearch::NewStub(rpc::MakeChannel(cluster_->coordinator_address()));
  }

  // A shard replica of our own (for topology files).
  cluster::ServerProcess* StartShard(int shard, const std::string& name) {
    absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> p = cluster::ServerProcess::Start(
        MS_SHARD_BINARY, {"--index", IndexDir(), "--shard", absl::StrCat(shard), "--insecure"}, ServersDir(), name);
    EXPECT_TRUE(p.ok()) << p.status();
    if (!p.ok()) return nullptr;
    extra_.push_back(*std::move(p));
    return extra_.back().get();
  }

  grpc::Status Search(const v1::SearchRequest& request, v1::SearchResponse* response,
                      milliseconds deadline = milliseconds(10000)) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + deadline);
    return stub_->Search(&context, request, response);
  }

  static v1::SearchRequest UploadRequest() {
    v1::SearchRequest r;
    r.mutable_query()->mutable_file()->set_name(Take("walk_02"));
    r.mutable_query()->mutable_file()->set_content(testing::ReadFileForTest(Take("walk_02")));
    r.set_top_n(20);
    return r;
  }
  static EncodedQuery UploadQuery() {
    absl::StatusOr<Motion> motion = LoadMotion(Take("walk_02"));
    EXPECT_TRUE(motion.ok());
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, {});
    EXPECT_TRUE(rig.ok());
    absl::StatusOr<EncodedQuery> q = QueryFromMotion(*motion, *rig, index_->library(), std::nullopt);
    EXPECT_TRUE(q.ok());
    return q.ok() ? *q : EncodedQuery{};
  }
  static SearchOptions UploadOptions() {
    SearchOptions o;
    o.match = BuiltInMatchDefaults();
    o.top_n = 20;
    return o;
  }
  // The embedded ranking over `shards` only: what a partial answer must be.
  static std::vector<SearchHit> Expected(std::vector<int> shards) {
    std::vector<ShardAnswer> parts;
    for (int s : shards) parts.push_back(index_->shards()[s]->SearchPart(UploadQuery(), UploadOptions()));
    return MergeShardAnswers(std::move(parts), UploadOptions().top_n);
  }
  static void ExpectHits(const v1::SearchResponse& response, const std::vector<SearchHit>& want) {
    ASSERT_EQ(response.hits_size(), static_cast<int>(want.size()));
    for (size_t i = 0; i < want.size(); ++i) {
      absl::StatusOr<SearchHit> got = wire::HitFromWire(response.hits(static_cast<int>(i)));
      ASSERT_TRUE(got.ok());
      EXPECT_EQ(got->motion_id, want[i].motion_id) << i;
      EXPECT_EQ(got->score, want[i].score) << i;  // the same float, bit for bit
      EXPECT_EQ(got->frames.begin, want[i].frames.begin) << i;
    }
  }

  // How many lines of `log` hold every one of `parts`.
  static int LinesWithAll(const std::string& log, const std::vector<std::string>& parts) {
    int n = 0;
    for (absl::string_view line : absl::StrSplit(log, '\n')) {
      bool all = true;
      for (const std::string& p : parts) all = all && absl::StrContains(line, p);
      n += all ? 1 : 0;
    }
    return n;
  }

  // Writes a topology file atomically, as a config management tool would.
  static void WriteTopology(const std::string& path, const std::string& text) {
    const std::string tmp = path + ".tmp";
    testing::WriteFileOrDie(tmp, text);
    std::filesystem::rename(tmp, path);
  }

  static testing::TempDir* dir_;
  static EmbeddedIndex* index_;
  std::unique_ptr<testing::TempDir> work_;
  std::unique_ptr<cluster::LocalCluster> cluster_;
  std::vector<std::unique_ptr<cluster::ServerProcess>> extra_;
  std::unique_ptr<cluster::ServerProcess> coordinator_;
  std::unique_ptr<v1::MotionSearch::Stub> stub_;
};
testing::TempDir* ResilienceTest::dir_ = nullptr;
EmbeddedIndex* ResilienceTest::index_ = nullptr;

// Defect 6: a hung single-replica shard cost every query its full deadline.
TEST_F(ResilienceTest, AStoppedSingleReplicaShardCostsAQueryAtMostItsBudget) {
  StartCluster({}, {"--shard-budget-ms", "500"});
  cluster_->replica(1).Pause();
  const std::vector<SearchHit> without_1 = Expected({0, 2, 3});
  for (int i = 0; i < 3; ++i) {
    v1::SearchResponse response;
    const Clock::time_point start = Clock::now();
    grpc::Status status = Search(UploadRequest(), &response, milliseconds(10000));
    ASSERT_TRUE(status.ok()) << status.error_message();
    // 10 s before; the budget is 500 ms.
    EXPECT_LT(Clock::now() - start, milliseconds(3000)) << i;
    EXPECT_TRUE(response.partial());
    EXPECT_EQ(response.shards_answered(), kShards - 1);
    ASSERT_EQ(response.shard_errors_size(), 1);
    EXPECT_THAT(response.shard_errors(0), StartsWith("shard 1: DEADLINE_EXCEEDED: no answer within the shard budget"));
    ExpectHits(response, without_1);
  }
  cluster_->replica(1).Resume();
  // Whole again once it answers; the log says it failed, then recovered, once each.
  bool whole = false;
  for (int i = 0; i < 50 && !whole; ++i) {
    v1::SearchResponse response;
    whole = Search(UploadRequest(), &response).ok() && !response.partial();
    if (whole) ExpectHits(response, Expected({0, 1, 2, 3}));
  }
  EXPECT_TRUE(whole);
  // One line per transition, not per query (whatever else the JSON line holds).
  const std::string log = cluster_->coordinator().LogTail(100000);
  const std::string address = absl::StrCat("\"", cluster_->replica(1).address(), "\"");
  EXPECT_EQ(LinesWithAll(log, {"\"event\":\"replica_state\"", "\"shard\":1", address, "\"state\":\"failing\""}), 1)
      << log;
  EXPECT_EQ(LinesWithAll(log, {"\"event\":\"replica_state\"", "\"shard\":1", address, "\"state\":\"serving\""}), 1)
      << log;
}

// With two replicas and one stopped, the hedge (after the p95, or 50 ms
// before there is one) answers; without it each query would wait out the
// 5 s attempt timeout whenever it asked the stopped replica first.
TEST_F(ResilienceTest, HedgingAnswersQuicklyAroundAStoppedReplica) {
  StartCluster({1, 2, 1, 1}, {"--attempt-timeout-ms", "5000", "--shard-budget-ms", "8000"});
  const std::vector<SearchHit> all = Expected({0, 1, 2, 3});
  // Some latency history for both replicas first.
  for (int i = 0; i < 6; ++i) {
    v1::SearchResponse response;
    ASSERT_TRUE(Search(UploadRequest(), &response).ok());
  }
  cluster_->replica(1, 0).Pause();
  for (int i = 0; i < 8; ++i) {
    v1::SearchResponse response;
    const Clock::time_point start = Clock::now();
    grpc::Status status = Search(UploadRequest(), &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_LT(Clock::now() - start, milliseconds(2500)) << i;
    EXPECT_FALSE(response.partial()) << absl::StrJoin(response.shard_errors(), "; ");
    ExpectHits(response, all);
  }
  cluster_->replica(1, 0).Resume();
}

// Defect 10: a replica restarted on another address is found once the
// topology file says so; a bad rewrite is refused and the old one serves.
TEST_F(ResilienceTest, AChangedTopologyFileIsUsedWithoutARestartAndABadOneRefused) {
  std::vector<cluster::ServerProcess*> shards;
  for (int s = 0; s < kShards; ++s) {
    shards.push_back(StartShard(s, absl::StrCat("t-shard", s)));
    ASSERT_NE(shards.back(), nullptr);
  }
  auto topology_text = [&] {
    std::string text = "# test topology\n";
    for (int s = 0; s < kShards; ++s) absl::StrAppend(&text, s, " ", shards[s]->address(), "\n");
    return text;
  };
  const std::string path = work_->File("cluster.topology");
  WriteTopology(path, topology_text());
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> c = cluster::ServerProcess::Start(
      MS_COORDINATOR_BINARY, {"--library", LibraryPath(), "--topology", path, "--topology-poll-ms", "200", "--insecure", "--shard-insecure"},
      ServersDir(), "t-coordinator");
  ASSERT_TRUE(c.ok()) << c.status();
  coordinator_ = *std::move(c);
  stub_ = v1::MotionSearch::NewStub(rpc::MakeChannel(coordinator_->address()));
  v1::SearchResponse response;
  ASSERT_TRUE(Search(UploadRequest(), &response).ok());
  EXPECT_FALSE(response.partial());

  // Shard 2 moves: killed, started again on a new port.
  const std::string old_address = shards[2]->address();
  shards[2]->Kill();
  shards[2] = StartShard(2, "t-shard2-moved");
  ASSERT_NE(shards[2], nullptr);
  ASSERT_NE(shards[2]->address(), old_address);
  response.Clear();
  ASSERT_TRUE(Search(UploadRequest(), &response).ok());
  EXPECT_TRUE(response.partial());  // the coordinator still calls the old address
  WriteTopology(path, topology_text());
  bool whole = false;
  const Clock::time_point written = Clock::now();
  while (!whole && Clock::now() - written < milliseconds(10000)) {
    response.Clear();
    whole = Search(UploadRequest(), &response).ok() && !response.partial();
    if (!whole) std::this_thread::sleep_for(milliseconds(50));
  }
  ASSERT_TRUE(whole) << "the moved replica is not used 10 s after the topology file names it";
  ExpectHits(response, Expected({0, 1, 2, 3}));

  // Bad rewrites: one that does not parse, one with another shard count.
  WriteTopology(path, "0 nonsense\n");
  std::this_thread::sleep_for(milliseconds(600));
  WriteTopology(path, absl::StrCat("0 ", shards[0]->address(), "\n1 ", shards[1]->address(), "\n"));
  std::this_thread::sleep_for(milliseconds(600));
  for (int i = 0; i < 3; ++i) {
    response.Clear();
    ASSERT_TRUE(Search(UploadRequest(), &response).ok());
    EXPECT_FALSE(response.partial()) << absl::StrJoin(response.shard_errors(), "; ");
  }
  const std::string log = coordinator_->LogTail(100000);
  EXPECT_THAT(log, HasSubstr("\"event\":\"topology_changed\""));
  EXPECT_THAT(log, HasSubstr("\"event\":\"topology_refused\""));
  EXPECT_THAT(log, HasSubstr("expected an address HOST:PORT, found 'nonsense'"));
  EXPECT_THAT(log, HasSubstr("the new topology has 2 shards, the index 4: refused"));
}

// Defect 4: bytes that are not the request answered INTERNAL with no message.
TEST_F(ResilienceTest, UndecodableRequestsAnswerInvalidArgumentWithAMessage) {
  StartCluster({}, {});
  auto call = [](const std::string& address, const std::string& method, const std::string& bytes) {
    grpc::GenericStub stub(rpc::MakeChannel(address));
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
    grpc::Slice slice(bytes);
    grpc::ByteBuffer request(&slice, 1), response;
    absl::Notification done;
    grpc::Status result;
    stub.UnaryCall(&context, method, grpc::StubOptions(), &request, &response, [&](grpc::Status st) {
      result = st;
      done.Notify();
    });
    done.WaitForNotification();
    return result;
  };
  // SearchRequest{query: {motion_id: "\xff\xfe"}}: a string field that is not UTF-8.
  const std::string bad_utf8("\x0a\x04\x0a\x02\xff\xfe", 6);
  for (int i = 0; i < 5; ++i) {
    grpc::Status st = call(cluster_->coordinator_address(), "/motionsearch.v1.MotionSearch/Search", bad_utf8);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(st.error_message(), StartsWith("the request is not a valid motionsearch.v1.SearchRequest: "));
    EXPECT_THAT(st.error_message(), HasSubstr("invalid UTF-8"));
  }
  // Truncated bytes.
  grpc::Status st = call(cluster_->coordinator_address(), "/motionsearch.v1.MotionSearch/ListMotions",
                         std::string("\x0a\x09\x41", 3));
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(st.error_message(), StartsWith("the request is not a valid motionsearch.v1.ListMotionsRequest: "));
  // The shard's own port likewise: ShardGetMotionRequest{id: "\xff"}.
  st = call(cluster_->replica(0).address(), "/motionsearch.v1.ShardService/GetMotion", std::string("\x12\x01\xff", 3));
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(st.error_message(), HasSubstr("motionsearch.v1.ShardGetMotionRequest"));
  // Still serving, and no log line per bad request.
  v1::SearchResponse response;
  ASSERT_TRUE(Search(UploadRequest(), &response).ok());
  EXPECT_THAT(cluster_->coordinator().LogTail(100000), ::testing::Not(HasSubstr("invalid UTF-8")));
  EXPECT_THAT(cluster_->replica(0).LogTail(100000), ::testing::Not(HasSubstr("invalid UTF-8")));
}

// A caller who gives up ends its call at once, and the coordinator, whose
// workers never wait for shards, keeps answering others meanwhile.
TEST_F(ResilienceTest, CancelledCallsEndAndTheCoordinatorKeepsAnswering) {
  StartCluster({}, {"--shard-budget-ms", "20000", "--workers", "1"});
  cluster_->replica(3).Pause();
  // More waiting calls than workers and queue slots would hold if they waited there.
  std::vector<std::unique_ptr<grpc::ClientContext>> contexts;
  std::vector<std::thread> callers;
  std::vector<grpc::Status> results(8);
  std::vector<Clock::duration> took(8);
  for (int i = 0; i < 8; ++i) contexts.push_back(std::make_unique<grpc::ClientContext>());
  for (int i = 0; i < 8; ++i) {
    callers.emplace_back([&, i] {
      contexts[i]->set_deadline(std::chrono::system_clock::now() + milliseconds(30000));
      v1::SearchResponse response;
      const Clock::time_point start = Clock::now();
      results[i] = stub_->Search(contexts[i].get(), UploadRequest(), &response);
      took[i] = Clock::now() - start;
    });
  }
  std::this_thread::sleep_for(milliseconds(800));
  // Shard 3 hangs every one of them; a query by a take of another shard and
  // ListMotions still answer (ListMotions partial, shard 3 out of budget later).
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
    v1::GetMotionRequest request;
    request.set_id(index_->shards()[0]->shard().motions.front().info.id);
    v1::Motion motion;
    const Clock::time_point start = Clock::now();
    EXPECT_TRUE(stub_->GetMotion(&context, request, &motion).ok());
    EXPECT_LT(Clock::now() - start, milliseconds(3000));
  }
  for (auto& c : contexts) c->TryCancel();
  for (std::thread& t : callers) t.join();
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(results[i].error_code(), grpc::StatusCode::CANCELLED) << i << ": " << results[i].error_message();
    EXPECT_LT(took[i], milliseconds(10000)) << i;
  }
  cluster_->replica(3).Resume();
  v1::SearchResponse response;
  ASSERT_TRUE(Search(UploadRequest(), &response).ok());
  EXPECT_FALSE(response.partial()) << absl::StrJoin(response.shard_errors(), "; ");
  ExpectHits(response, Expected({0, 1, 2, 3}));
  EXPECT_TRUE(cluster_->coordinator().running());
}

// More calls at once than the workers and their queue take: the rest are
// refused at once, saying why, and the ones taken are answered right.
TEST_F(ResilienceTest, AFullWorkerQueueAnswersResourceExhausted) {
  StartCluster({}, {"--workers", "1", "--worker-queue", "1"});
  const std::vector<SearchHit> all = Expected({0, 1, 2, 3});
  constexpr int kCallers = 12;
  std::vector<grpc::Status> results(kCallers);
  std::vector<v1::SearchResponse> responses(kCallers);
  std::vector<std::thread> callers;
  const v1::SearchRequest request = UploadRequest();
  for (int i = 0; i < kCallers; ++i) {
    callers.emplace_back([&, i] { results[i] = Search(request, &responses[i]); });
  }
  for (std::thread& t : callers) t.join();
  int refused = 0;
  for (int i = 0; i < kCallers; ++i) {
    if (results[i].error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
      ++refused;
      EXPECT_THAT(results[i].error_message(), HasSubstr("the coordinator is busy: its 1 workers and the 1 places in their queue are all taken"));
    } else {
      ASSERT_TRUE(results[i].ok()) << results[i].error_message();
      ExpectHits(responses[i], all);
    }
  }
  EXPECT_GT(refused, 0);
  EXPECT_LT(refused, kCallers);
}

// A caller's deadline longer than --max-deadline-ms is cut to it.
TEST_F(ResilienceTest, ADeadlineBeyondTheCapIsCut) {
  StartCluster({}, {"--max-deadline-ms", "1500", "--shard-budget-ms", "60000"});
  cluster_->replica(2).Pause();
  v1::SearchResponse response;
  const Clock::time_point start = Clock::now();
  grpc::Status status = Search(UploadRequest(), &response, milliseconds(30000));
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_LT(Clock::now() - start, milliseconds(6000));  // 30 s asked for
  EXPECT_TRUE(response.partial());
  ASSERT_EQ(response.shard_errors_size(), 1);
  EXPECT_THAT(response.shard_errors(0), StartsWith("shard 2: DEADLINE_EXCEEDED"));
  ExpectHits(response, Expected({0, 1, 3}));
  cluster_->replica(2).Resume();
}

// A few seconds of four clients against replicas stopped and resumed at
// random: every answer is whole and right, or partial and equal to the
// answering shards' merge, or a clean DEADLINE_EXCEEDED / UNAVAILABLE;
// never wrong, never a hang, and the coordinator survives.
TEST_F(ResilienceTest, ClientsAgainstReplicasStoppedAtRandomGetRightOrPartialAnswers) {
  StartCluster({1, 2, 1, 2}, {"--shard-budget-ms", "400", "--attempt-timeout-ms", "300"});
  std::vector<std::pair<int, int>> replicas = {{0, 0}, {1, 0}, {1, 1}, {2, 0}, {3, 0}, {3, 1}};
  std::map<std::set<int>, std::vector<SearchHit>> expected;  // by the shards that answered
  absl::Mutex mu;
  std::vector<std::string> problems;
  std::atomic<int> answers{0}, partial{0}, errors{0};
  std::atomic<bool> stop{false};
  auto client = [&](int seed) {
    std::mt19937 rng(seed);
    while (!stop.load()) {
      const Clock::time_point start = Clock::now();
      if (rng() % 4 == 0) {
        v1::ListMotionsRequest request;
        v1::ListMotionsResponse response;
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() + milliseconds(5000));
        grpc::Status st = stub_->ListMotions(&context, request, &response);
        if (!st.ok() && st.error_code() != grpc::StatusCode::UNAVAILABLE &&
            st.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED) {
          absl::MutexLock lock(&mu);
          problems.push_back(absl::StrCat("ListMotions: ", st.error_code(), " ", st.error_message()));
        }
        continue;
      }
      v1::SearchResponse response;
      grpc::Status st = Search(UploadRequest(), &response, milliseconds(5000));
      if (Clock::now() - start > milliseconds(4000)) {
        absl::MutexLock lock(&mu);
        problems.push_back("an upload took more than 4 s with a 400 ms shard budget");
      }
      if (!st.ok()) {
        ++errors;
        if (st.error_code() != grpc::StatusCode::UNAVAILABLE && st.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED) {
          absl::MutexLock lock(&mu);
          problems.push_back(absl::StrCat("Search: ", st.error_code(), " ", st.error_message()));
        }
        continue;
      }
      std::set<int> answered = {0, 1, 2, 3};
      for (const std::string& e : response.shard_errors()) {
        for (int s = 0; s < kShards; ++s) {
          if (absl::StartsWith(e, absl::StrCat("shard ", s, ":"))) answered.erase(s);
        }
      }
      if (response.partial() != (answered.size() < kShards) || response.shards_answered() != static_cast<int>(answered.size())) {
        absl::MutexLock lock(&mu);
        problems.push_back(absl::StrCat("partial flags disagree: ", absl::StrJoin(response.shard_errors(), "; ")));
        continue;
      }
      std::vector<SearchHit> want;
      {
        absl::MutexLock lock(&mu);
        auto it = expected.find(answered);
        if (it == expected.end()) {
          it = expected.emplace(answered, Expected(std::vector<int>(answered.begin(), answered.end()))).first;
        }
        want = it->second;
      }
      bool same = response.hits_size() == static_cast<int>(want.size());
      for (int i = 0; same && i < response.hits_size(); ++i) {
        same = response.hits(i).motion_id() == want[i].motion_id && response.hits(i).score() == want[i].score;
      }
      if (!same) {
        absl::MutexLock lock(&mu);
        problems.push_back(absl::StrCat("a ranking that is not the merge of shards ", absl::StrJoin(answered, ",")));
      }
      ++answers;
      if (response.partial()) ++partial;
    }
  };
  std::vector<std::thread> clients;
  for (int c = 0; c < 4; ++c) clients.emplace_back(client, 100 + c);
  std::mt19937 chaos(7);
  std::set<std::pair<int, int>> paused;
  const Clock::time_point until = Clock::now() + milliseconds(6000);
  while (Clock::now() < until) {
    const auto& r = replicas[chaos() % replicas.size()];
    if (paused.count(r)) {
      cluster_->replica(r.first, r.second).Resume();
      paused.erase(r);
    } else {
      cluster_->replica(r.first, r.second).Pause();
      paused.insert(r);
    }
    std::this_thread::sleep_for(milliseconds(250));
  }
  for (const auto& r : paused) cluster_->replica(r.first, r.second).Resume();
  stop = true;
  for (std::thread& t : clients) t.join();
  EXPECT_THAT(problems, ::testing::IsEmpty());
  EXPECT_GT(answers.load(), 8);
  EXPECT_TRUE(cluster_->coordinator().running());
  // Whole again once every replica runs.
  bool whole = false;
  for (int i = 0; i < 50 && !whole; ++i) {
    v1::SearchResponse response;
    whole = Search(UploadRequest(), &response).ok() && !response.partial();
  }
  EXPECT_TRUE(whole);
  std::printf("stress: %d answers (%d partial), %d clean errors\n", answers.load(), partial.load(), errors.load());
}

}  // namespace
}  // namespace motionsearch
