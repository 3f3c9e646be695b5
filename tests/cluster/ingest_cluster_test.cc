// Ingestion through the cluster (docs/repository.md, "Serving a living
// index"): real motionsearch-shard and -coordinator processes on loopback
// over a 2-shard living index of synthetic takes. The writer coordinator
// (--writer) commits AddMotions and RemoveMotions; the shards refresh every
// 100 ms. Checked: adds and removes become searchable and gone, and answers
// name generations at least the commit's; with 2 replicas per shard, while
// adds stream in no search fails and no answer mixes two generations of a
// shard (its motion count is the live count of the generations it names);
// a replica killed and restarted serves the newest generation; one writer
// per folder; a read-only coordinator refuses adds; bad input (a bad id, a
// file that does not import, a batch over --max-message-mb, an unknown id to
// remove) refuses the whole batch; `motionsearch add|remove --server`.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/client_context.h>

#include "absl/strings/str_cat.h"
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

using ::testing::HasSubstr;
using std::chrono::milliseconds;

constexpr int kShards = 2;
constexpr int kRefreshMs = 100;
constexpr double kFps = 60;
// Waits for what a refresh brings are bounded by this, far above a few refresh intervals.
constexpr milliseconds kConvergeWait{30000};

// A synthetic take as the BVH bytes a client would upload.
std::string TakeBytes(const std::string& class_name, uint64_t seed) {
  absl::StatusOr<synth::TakeParams> params = synth::SampleTakeParams(class_name, seed, kFps);
  EXPECT_TRUE(params.ok()) << params.status();
  if (!params.ok()) return "";
  absl::StatusOr<Motion> take = synth::GenerateTake(*params);
  EXPECT_TRUE(take.ok()) << take.status();
  return take.ok() ? WriteBvh(*take) : "";
}

v1::AddedTake Take(const std::string& id, const std::string& bytes) {
  v1::AddedTake take;
  take.set_id(id);
  take.mutable_file()->set_name(id + ".bvh");
  take.mutable_file()->set_content(bytes);
  return take;
}

// Polls `done` every 20 ms until it holds or `wait` passes; whether it held.
bool WaitFor(const std::function<bool()>& done, milliseconds wait = kConvergeWait) {
  const auto until = std::chrono::steady_clock::now() + wait;
  while (std::chrono::steady_clock::now() < until) {
    if (done()) return true;
    std::this_thread::sleep_for(milliseconds(20));
  }
  return done();
}

class IngestClusterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    synth::SetOptions set;
    set.out_dir = dir_.File("takes");
    set.per_class = 2;
    set.seed = 13;
    set.fps = kFps;
    set.classes = {"walk", "kick", "wave"};
    absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(set, Index(), kShards);
    ASSERT_TRUE(files.ok()) << files.status();
    initial_takes_ = static_cast<int>(files->size());
  }
  void TearDown() override {
    stubs_.clear();  // before the servers: their graceful stop waits for clients
    cluster_.reset();
  }

  std::string Index() const { return dir_.File("index"); }

  void StartCluster(int replicas, std::vector<std::string> coordinator_flags = {"--writer"}) {
    cluster::ClusterLayout layout;
    layout.shard_binary = MS_SHARD_BINARY;
    layout.coordinator_binary = MS_COORDINATOR_BINARY;
    layout.index_dir = Index();
    layout.work_dir = dir_.File("servers");
    layout.replicas = std::vector<int>(kShards, replicas);
    layout.coordinator_index = true;
    layout.coordinator_flags = std::move(coordinator_flags);
    layout.shard_flags = {"--refresh-ms", absl::StrCat(kRefreshMs)};
    absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> c = cluster::LocalCluster::Start(layout);
    ASSERT_TRUE(c.ok()) << c.status();
    cluster_ = *std::move(c);
    stubs_.push_back(v1::MotionSearch::NewStub(rpc::MakeChannel(cluster_->coordinator_address())));
  }
  v1::MotionSearch::Stub& Writer() { return *stubs_.front(); }

  static void SetDeadline(grpc::ClientContext* context, milliseconds ms = milliseconds(30000)) {
    context->set_deadline(std::chrono::system_clock::now() + ms);
  }

  grpc::Status Add(const std::vector<v1::AddedTake>& takes, v1::AddMotionsResponse* response,
                   v1::MotionSearch::Stub* stub = nullptr) {
    v1::AddMotionsRequest request;
    for (const v1::AddedTake& t : takes) *request.add_takes() = t;
    grpc::ClientContext context;
    SetDeadline(&context);
    return (stub != nullptr ? stub : &Writer())->AddMotions(&context, request, response);
  }
  grpc::Status Remove(const std::vector<std::string>& ids, v1::RemoveMotionsResponse* response) {
    v1::RemoveMotionsRequest request;
    for (const std::string& id : ids) request.add_ids(id);
    grpc::ClientContext context;
    SetDeadline(&context);
    return Writer().RemoveMotions(&context, request, response);
  }
  grpc::Status SearchFile(const std::string& bytes, v1::SearchResponse* response) {
    v1::SearchRequest request;
    request.mutable_query()->mutable_file()->set_name("query.bvh");
    request.mutable_query()->mutable_file()->set_content(bytes);
    request.set_top_n(100);
    request.set_strict(true);
    grpc::ClientContext context;
    SetDeadline(&context, milliseconds(10000));
    return Writer().Search(&context, request, response);
  }
  static bool HasHit(const v1::SearchResponse& response, const std::string& id) {
    return std::any_of(response.hits().begin(), response.hits().end(),
                       [&](const v1::SearchHit& h) { return h.motion_id() == id; });
  }
  std::set<std::string> ListedIds() {
    v1::ListMotionsRequest request;
    request.set_page_size(10000);
    v1::ListMotionsResponse response;
    grpc::ClientContext context;
    SetDeadline(&context, milliseconds(10000));
    grpc::Status st = Writer().ListMotions(&context, request, &response);
    EXPECT_TRUE(st.ok()) << st.error_message();
    EXPECT_FALSE(response.partial());
    std::set<std::string> ids;
    for (const v1::MotionInfo& m : response.motions()) ids.insert(m.id());
    return ids;
  }
  // Every replica's info, asked of the replica itself.
  absl::StatusOr<v1::ShardInfo> ReplicaInfo(int shard, int r) {
    auto stub = v1::ShardService::NewStub(rpc::MakeChannel(cluster_->replica(shard, r).address()));
    grpc::ClientContext context;
    SetDeadline(&context, milliseconds(3000));
    v1::ShardInfo info;
    grpc::Status st = stub->GetInfo(&context, v1::ShardInfoRequest(), &info);
    if (!st.ok()) return absl::UnavailableError(st.error_message());
    return info;
  }

  testing::TempDir dir_;
  int initial_takes_ = 0;
  std::unique_ptr<cluster::LocalCluster> cluster_;
  std::vector<std::unique_ptr<v1::MotionSearch::Stub>> stubs_;
};

TEST_F(IngestClusterTest, AddsAndRemovesBecomeSearchableAndGoneWithTheirGenerations) {
  StartCluster(1);
  const std::string jump = TakeBytes("jump", 901);
  const std::string wave = TakeBytes("wave", 902);
  v1::AddMotionsResponse added;
  grpc::Status st = Add({Take("new/jump_901", jump), Take("wave_902", wave)}, &added);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(added.takes_size(), 2);
  EXPECT_GT(added.generation(), 1);
  for (int i = 0; i < 2; ++i) {
    const v1::AddedTakeResult& t = added.takes(i);
    EXPECT_EQ(t.shard(), ShardOf(t.id(), kShards)) << t.id();
    EXPECT_FALSE(t.replaced()) << t.id();
    EXPECT_GT(t.frames(), 0) << t.id();
    EXPECT_NEAR(t.seconds(), t.frames() / kFps, 1e-6) << t.id();
    EXPECT_GT(t.fit().segments(), 0) << t.id();
    EXPECT_GE(t.fit().mean_fit(), 0) << t.id();
  }
  EXPECT_EQ(added.takes(0).id(), "new/jump_901");

  // Once both shards serve the commit, the take finds itself.
  v1::SearchResponse found;
  ASSERT_TRUE(WaitFor([&] {
    found.Clear();
    if (!SearchFile(jump, &found).ok() || found.shard_generations_size() != kShards) return false;
    return std::all_of(found.shard_generations().begin(), found.shard_generations().end(),
                       [&](int64_t g) { return g >= added.generation(); });
  })) << "the shards never served generation " << added.generation();
  EXPECT_TRUE(HasHit(found, "new/jump_901"));
  EXPECT_EQ(found.motions_searched(), initial_takes_ + 2);
  EXPECT_TRUE(ListedIds().count("wave_902"));

  // Adding an id again replaces the take.
  v1::AddMotionsResponse again;
  st = Add({Take("wave_902", TakeBytes("wave", 903))}, &again);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_TRUE(again.takes(0).replaced());
  EXPECT_GT(again.generation(), added.generation());

  v1::RemoveMotionsResponse removed;
  st = Remove({"new/jump_901"}, &removed);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_THAT(removed.removed(), ::testing::ElementsAre("new/jump_901"));
  EXPECT_GT(removed.generation(), again.generation());
  v1::SearchResponse after;
  ASSERT_TRUE(WaitFor([&] {
    after.Clear();
    if (!SearchFile(jump, &after).ok() || after.shard_generations_size() != kShards) return false;
    return std::all_of(after.shard_generations().begin(), after.shard_generations().end(),
                       [&](int64_t g) { return g >= removed.generation(); });
  })) << "the shards never served generation " << removed.generation();
  EXPECT_FALSE(HasHit(after, "new/jump_901"));
  EXPECT_EQ(after.motions_searched(), initial_takes_ + 1);
  EXPECT_FALSE(ListedIds().count("new/jump_901"));

  // Status names each replica's generation.
  v1::ClusterStatus status;
  grpc::ClientContext context;
  SetDeadline(&context, milliseconds(10000));
  ASSERT_TRUE(Writer().GetClusterStatus(&context, v1::ClusterStatusRequest(), &status).ok());
  for (const v1::ShardStatus& shard : status.shards()) {
    for (const v1::ReplicaStatus& replica : shard.replicas()) EXPECT_GE(replica.generation(), removed.generation());
  }
}

// The live count of each shard after each commit of adds, from the
// writer's answers: what an answer naming a generation must have searched.
class LiveCounts {
 public:
  LiveCounts(int64_t generation, std::vector<int> counts) { by_generation_[generation] = std::move(counts); }
  void Added(int64_t generation, const v1::AddMotionsResponse& response) {
    std::lock_guard<std::mutex> lock(mu_);
    std::vector<int> counts = std::prev(by_generation_.end())->second;
    for (const v1::AddedTakeResult& t : response.takes()) {
      if (!t.replaced()) ++counts[t.shard()];
    }
    by_generation_[generation] = std::move(counts);
  }
  // The count of `shard` at `generation`: that of the newest commit of adds
  // at or before it (merges in between change no count). -1 if unknown.
  int At(int shard, int64_t generation) const {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = by_generation_.upper_bound(generation);
    if (it == by_generation_.begin()) return -1;
    return std::prev(it)->second[shard];
  }

 private:
  mutable std::mutex mu_;
  std::map<int64_t, std::vector<int>> by_generation_;
};

TEST_F(IngestClusterTest, ReplicasNeverFailOrMixGenerationsWhileAddsStreamAndARestartedOneCatchesUp) {
  StartCluster(2);
  std::vector<int> counts(kShards, 0);
  int64_t start_generation = 0;
  for (int s = 0; s < kShards; ++s) {
    absl::StatusOr<v1::ShardInfo> info = ReplicaInfo(s, 0);
    ASSERT_TRUE(info.ok()) << info.status();
    counts[s] = info->num_motions();
    start_generation = info->generation();
  }
  ASSERT_EQ(counts[0] + counts[1], initial_takes_);
  LiveCounts live(start_generation, counts);

  constexpr int kCommits = 50;
  std::vector<std::string> bytes;
  const std::vector<std::string>& classes = synth::SyntheticClassNames();
  for (int i = 0; i < kCommits + 5; ++i) bytes.push_back(TakeBytes(classes[i % classes.size()], 1000 + i));
  const std::string query = TakeBytes("walk", 77);

  // What each answer named and counted, checked once every commit's counts are known (a shard
  // may serve a commit before its AddMotions answer reaches this thread).
  struct Observation {
    std::vector<int64_t> generations;
    int motions_searched;
  };
  std::vector<Observation> observed;
  std::atomic<bool> adding{true};
  int failures = 0;
  std::string first_failure;
  std::thread searcher([&] {
    while (adding.load()) {
      v1::SearchResponse response;
      grpc::Status st = SearchFile(query, &response);
      if (!st.ok() || response.partial() || response.shard_generations_size() != kShards) {
        if (failures++ == 0) first_failure = absl::StrCat(st.error_message(), " partial ", response.partial());
        continue;
      }
      observed.push_back({{response.shard_generations().begin(), response.shard_generations().end()},
                          response.motions_searched()});
    }
  });
  int64_t last = 0;
  for (int i = 0; i < kCommits; ++i) {
    v1::AddMotionsResponse response;
    grpc::Status st = Add({Take(absl::StrCat("stream/take_", i), bytes[i])}, &response);
    ASSERT_TRUE(st.ok()) << st.error_message();
    live.Added(response.generation(), response);
    last = response.generation();
  }
  // A last look once every replica serves the last commit.
  ASSERT_TRUE(WaitFor([&] {
    for (int s = 0; s < kShards; ++s) {
      for (int r = 0; r < 2; ++r) {
        absl::StatusOr<v1::ShardInfo> info = ReplicaInfo(s, r);
        if (!info.ok() || info->generation() < last) return false;
      }
    }
    return true;
  }));
  std::this_thread::sleep_for(milliseconds(3 * kRefreshMs));
  adding = false;
  searcher.join();
  EXPECT_EQ(failures, 0) << "searches failed while adds streamed in, the first: " << first_failure;
  EXPECT_GT(observed.size(), 10u);
  // Each commit adds one take, so neighbouring generations of a shard hold different counts: a
  // shard answer assembled from two generations would miss the sum of the ones it names.
  std::set<int64_t> generations_seen;
  int mixed = 0;
  for (const Observation& o : observed) {
    int expected = 0;
    for (int s = 0; s < kShards; ++s) {
      expected += live.At(s, o.generations[s]);
      generations_seen.insert(o.generations[s]);
    }
    if (o.motions_searched != expected && mixed++ == 0) {
      ADD_FAILURE() << "an answer searched " << o.motions_searched << " motions, the generations it names ("
                    << o.generations[0] << ", " << o.generations[1] << ") hold " << expected;
    }
  }
  EXPECT_EQ(mixed, 0) << "of " << observed.size() << " answers";
  std::printf("%zu answers while %d commits streamed in, naming %zu generations\n", observed.size(), kCommits,
              generations_seen.size());
  // The searches saw the index grow, not one generation throughout.
  EXPECT_GT(generations_seen.size(), 5u);

  // kill -9 one replica, add more while it is down, start it again.
  cluster_->replica(1, 1).Kill();
  for (int i = kCommits; i < kCommits + 5; ++i) {
    v1::AddMotionsResponse response;
    grpc::Status st = Add({Take(absl::StrCat("stream/take_", i), bytes[i])}, &response);
    ASSERT_TRUE(st.ok()) << st.error_message();
    live.Added(response.generation(), response);
    last = response.generation();
  }
  ASSERT_TRUE(cluster_->Restart(1, 1).ok());
  absl::StatusOr<v1::ShardInfo> info;
  EXPECT_TRUE(WaitFor([&] {
    info = ReplicaInfo(1, 1);
    return info.ok() && info->generation() >= last;
  })) << "the restarted replica serves generation " << (info.ok() ? info->generation() : -1) << ", not " << last;
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(info->num_motions(), live.At(1, info->generation()));
}

// A reindex while searches run through the writer and a read-only
// coordinator and adds stream in: no search fails, both coordinators end
// on the new library, the shards serve it, and the takes added meanwhile are
// in it.
TEST_F(IngestClusterTest, AReindexSwitchesTheClusterToANewLibraryWithoutAFailedQuery) {
  StartCluster(2);
  std::vector<std::string> args = cluster_->coordinator_args();
  args.erase(std::find(args.begin(), args.end(), "--writer"));
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> reader =
      cluster::ServerProcess::Start(MS_COORDINATOR_BINARY, args, dir_.File("servers"), "reader", absl::Seconds(20));
  ASSERT_TRUE(reader.ok()) << reader.status();
  stubs_.push_back(v1::MotionSearch::NewStub(rpc::MakeChannel((*reader)->address())));
  v1::MotionSearch::Stub& follower = *stubs_.back();
  // Takes of a class the library was not built from: the drift a reindex is for.
  for (int i = 0; i < 4; ++i) {
    v1::AddMotionsResponse response;
    ASSERT_TRUE(Add({Take(absl::StrCat("jump_", 10 + i), TakeBytes("jump", 10 + i))}, &response).ok());
  }
  const auto status_of = [&](v1::MotionSearch::Stub& stub) {
    v1::ClusterStatus status;
    grpc::ClientContext context;
    SetDeadline(&context, milliseconds(10000));
    EXPECT_TRUE(stub.GetClusterStatus(&context, v1::ClusterStatusRequest(), &status).ok());
    return status;
  };
  const std::string old_library = status_of(Writer()).library_id();
  EXPECT_TRUE(WaitFor([&] { return status_of(Writer()).drift().added().takes() == 4; }));

  const std::string query = TakeBytes("jump", 77);
  std::atomic<bool> running{true};
  std::atomic<int> answers_after{0};
  std::atomic<int64_t> reindexed_generation{0};
  std::mutex mu;
  std::vector<std::string> failures;
  std::vector<std::thread> searchers;
  for (v1::MotionSearch::Stub* stub : {&Writer(), &follower}) {
    searchers.emplace_back([&, stub] {
      while (running.load()) {
        v1::SearchRequest request;
        request.mutable_query()->mutable_file()->set_name("query.bvh");
        request.mutable_query()->mutable_file()->set_content(query);
        request.set_top_n(10);
        v1::SearchResponse response;
        grpc::ClientContext context;
        SetDeadline(&context, milliseconds(10000));
        grpc::Status st = stub->Search(&context, request, &response);
        if (!st.ok() || response.partial()) {
          std::lock_guard<std::mutex> lock(mu);
          failures.push_back(absl::StrCat(st.error_message(), " partial ", response.partial()));
          continue;
        }
        const int64_t g = reindexed_generation.load();
        if (g > 0 && response.shard_generations(0) >= g && response.library_id() != old_library) ++answers_after;
      }
    });
  }
  std::atomic<int> added_meanwhile{0};
  std::thread adder([&] {
    for (int i = 0; running.load() && i < 20; ++i) {
      v1::AddMotionsResponse response;
      if (Add({Take(absl::StrCat("during/take_", i), TakeBytes("wave", 500 + i))}, &response).ok()) ++added_meanwhile;
    }
  });

  v1::ReindexResponse reindex;
  grpc::ClientContext context;
  SetDeadline(&context, milliseconds(120000));
  grpc::Status st = Writer().Reindex(&context, v1::ReindexRequest(), &reindex);
  ASSERT_TRUE(st.ok()) << st.error_message();
  reindexed_generation = reindex.generation();
  EXPECT_EQ(reindex.old_library_id(), old_library);
  EXPECT_NE(reindex.library_id(), old_library);
  EXPECT_EQ(reindex.fit().takes(), reindex.takes());
  // Both coordinators and every replica end on the new library, and searches are answered from it.
  EXPECT_TRUE(WaitFor([&] {
    for (int s = 0; s < kShards; ++s) {
      for (int r = 0; r < 2; ++r) {
        absl::StatusOr<v1::ShardInfo> info = ReplicaInfo(s, r);
        if (!info.ok() || info->library_id() != reindex.library_id()) return false;
      }
    }
    return status_of(follower).library_id() == reindex.library_id() &&
           status_of(Writer()).library_id() == reindex.library_id() && answers_after.load() >= 10;
  })) << "answers from the new library: " << answers_after.load();
  running = false;
  adder.join();
  for (std::thread& t : searchers) t.join();
  EXPECT_TRUE(failures.empty()) << failures.size() << " searches failed during the switch, the first: "
                                << failures.front();
  // Every live take is in the new library's generations: the initial ones, the jumps and every
  // add (those after the reindex once the shards have refreshed to them).
  const int expected = initial_takes_ + 4 + added_meanwhile.load();
  EXPECT_TRUE(WaitFor([&] { return static_cast<int>(ListedIds().size()) == expected; }))
      << ListedIds().size() << " takes listed, " << expected << " added";
  const v1::ClusterStatus after = status_of(Writer());
  EXPECT_EQ(after.drift().built().takes() + reindex.caught_up(), reindex.takes());
  std::printf("reindexed %lld takes (%lld caught up) in %.2f s; fit %.2f -> %.2f; %d adds meanwhile\n",
              static_cast<long long>(reindex.takes()), static_cast<long long>(reindex.caught_up()), reindex.seconds(),
              reindex.fit_before().mean_fit(), reindex.fit().mean_fit(), added_meanwhile.load());
  stubs_.pop_back();
}

TEST_F(IngestClusterTest, OneWriterPerFolderAndReadOnlyCoordinatorsRefuseAdds) {
  StartCluster(1);
  // A second writer on the same folder does not start.
  std::vector<std::string> args = cluster_->coordinator_args();
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> second = cluster::ServerProcess::Start(
      MS_COORDINATOR_BINARY, args, dir_.File("servers"), "second_writer", absl::Seconds(20));
  ASSERT_FALSE(second.ok()) << "a second --writer coordinator started on the same folder";
  EXPECT_THAT(std::string(second.status().message()), HasSubstr("write.lock"));

  // Without --writer it starts, serves searches and refuses adds.
  args.erase(std::find(args.begin(), args.end(), "--writer"));
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> reader =
      cluster::ServerProcess::Start(MS_COORDINATOR_BINARY, args, dir_.File("servers"), "reader", absl::Seconds(20));
  ASSERT_TRUE(reader.ok()) << reader.status();
  auto reader_stub = v1::MotionSearch::NewStub(rpc::MakeChannel((*reader)->address()));
  v1::AddMotionsResponse response;
  grpc::Status st = Add({Take("jump_5", TakeBytes("jump", 5))}, &response, reader_stub.get());
  EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(st.error_message(), HasSubstr("serves reads only; send adds to the writer (started with --writer)"));
  v1::RemoveMotionsRequest remove;
  remove.add_ids("walk_01");
  v1::RemoveMotionsResponse removed;
  grpc::ClientContext context;
  SetDeadline(&context);
  EXPECT_EQ(reader_stub->RemoveMotions(&context, remove, &removed).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
  reader_stub.reset();
}

TEST_F(IngestClusterTest, BadInputRefusesTheWholeBatch) {
  StartCluster(1, {"--writer", "--max-message-mb", "1"});
  v1::AddMotionsResponse response;
  // A batch over --max-message-mb: RESOURCE_EXHAUSTED, before any of it is read.
  {
    const std::string big = TakeBytes("walk", 21);
    std::vector<v1::AddedTake> batch;
    for (size_t bytes = 0; bytes <= (size_t{1} << 20); bytes += big.size()) {
      batch.push_back(Take(absl::StrCat("big_", batch.size()), big));
    }
    grpc::Status st = Add(batch, &response);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  }
  for (const std::string& id : {std::string("../escape"), std::string("a b"), std::string(201, 'x'), std::string()}) {
    grpc::Status st = Add({Take(id, TakeBytes("jump", 3))}, &response);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << "'" << id << "': " << st.error_message();
  }
  // A file that does not import, among good ones: nothing of the batch is applied.
  v1::AddedTake broken = Take("broken_1", "HIERARCHY\nROOT hips\n{ this is not a BVH file");
  grpc::Status st = Add({Take("good_1", TakeBytes("kick", 11)), broken, Take("good_2", TakeBytes("wave", 12))},
                        &response);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(st.error_message(), HasSubstr("broken_1"));
  // An empty batch is refused too.
  EXPECT_EQ(Add({}, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  // Unknown ids to remove: NOT_FOUND, and nothing removed, not even the live one named with them.
  v1::RemoveMotionsResponse removed;
  st = Remove({"walk_01", "no_such_take"}, &removed);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_THAT(st.error_message(), HasSubstr("no_such_take"));

  // A good commit after them; once it is served, the refused batch is nowhere.
  st = Add({Take("after_1", TakeBytes("jump", 13))}, &response);
  ASSERT_TRUE(st.ok()) << st.error_message();
  std::set<std::string> ids;
  ASSERT_TRUE(WaitFor([&] {
    ids = ListedIds();
    return ids.count("after_1") > 0;
  }));
  EXPECT_FALSE(ids.count("good_1"));
  EXPECT_FALSE(ids.count("good_2"));
  EXPECT_FALSE(ids.count("broken_1"));
  EXPECT_FALSE(ids.count("big_0"));
  EXPECT_TRUE(ids.count("walk_01"));
  EXPECT_EQ(static_cast<int>(ids.size()), initial_takes_ + 1);
}

TEST_F(IngestClusterTest, TheCommandAddsAndRemovesThroughTheWriter) {
  StartCluster(1);
  const std::string file = dir_.File("kick_77.bvh");
  testing::WriteFileOrDie(file, TakeBytes("kick", 77));
  auto run = [&](std::vector<std::string> args) {
    args.insert(args.end(), {"--server", cluster_->coordinator_address(), "--insecure"});
    absl::StatusOr<cluster::CompletedRun> r = cluster::RunToCompletion(MS_CLI_BINARY, args, dir_.path());
    EXPECT_TRUE(r.ok()) << r.status();
    return r.ok() ? *r : cluster::CompletedRun{};
  };
  // The id is the file's stem by default, or --id's.
  cluster::CompletedRun added = run({"add", file});
  EXPECT_EQ(added.exit_code, 0) << added.out;
  EXPECT_THAT(added.out, HasSubstr(absl::StrCat("added kick_77: shard ", ShardOf("kick_77", kShards), ",")));
  EXPECT_THAT(added.out, HasSubstr("committed generation "));
  cluster::CompletedRun named = run({"add", file, "--id", "shoot/kick_b", "--json"});
  EXPECT_EQ(named.exit_code, 0) << named.out;
  EXPECT_THAT(named.out, HasSubstr("\"id\": \"shoot/kick_b\""));
  EXPECT_THAT(named.out, HasSubstr("\"fit\""));
  EXPECT_THAT(named.out, HasSubstr("\"generation\""));
  const std::string other = dir_.File("wave_78.bvh");
  testing::WriteFileOrDie(other, TakeBytes("wave", 78));
  EXPECT_EQ(run({"add", file, other, "--id", "x"}).exit_code, 2);  // --id names one take
  EXPECT_EQ(run({"add", file, "--index", Index()}).exit_code, 2);   // --index or --server, not both
  cluster::CompletedRun removed = run({"remove", "kick_77", "shoot/kick_b"});
  EXPECT_EQ(removed.exit_code, 0) << removed.out;
  EXPECT_THAT(removed.out, HasSubstr("removed kick_77"));
  EXPECT_THAT(removed.out, HasSubstr("removed shoot/kick_b"));
  // Gone now: removing again fails with the server's NOT_FOUND (its message on stderr).
  EXPECT_EQ(run({"remove", "kick_77"}).exit_code, 1);

  // status shows the drift of the adds (three, the removed ones included); reindex through the
  // writer; the command's own, embedded, is refused while the coordinator holds the folder.
  ASSERT_EQ(run({"add", other}).exit_code, 0);
  EXPECT_TRUE(WaitFor([&] { return ::testing::Value(run({"status"}).out, ::testing::ContainsRegex("added since +3 takes")); }))
      << run({"status"}).out;
  cluster::CompletedRun reindexed = run({"reindex"});
  EXPECT_EQ(reindexed.exit_code, 0) << reindexed.out;
  EXPECT_THAT(reindexed.out, HasSubstr(absl::StrCat("reindexed ", initial_takes_ + 1, " takes")));
  EXPECT_THAT(reindexed.out, HasSubstr("committed generation "));
  absl::StatusOr<cluster::CompletedRun> embedded =
      cluster::RunToCompletion(MS_CLI_BINARY, {"reindex", "--index", Index()}, dir_.path());
  ASSERT_TRUE(embedded.ok()) << embedded.status();
  EXPECT_EQ(embedded->exit_code, 1);  // the folder's write.lock is the coordinator's
  absl::StatusOr<cluster::CompletedRun> folder =
      cluster::RunToCompletion(MS_CLI_BINARY, {"status", "--index", Index(), "--json"}, dir_.path());
  ASSERT_TRUE(folder.ok()) << folder.status();
  EXPECT_EQ(folder->exit_code, 0) << folder->out;
  EXPECT_THAT(folder->out, HasSubstr(absl::StrCat("\"num_motions\": ", initial_takes_ + 1)));
  EXPECT_THAT(folder->out, HasSubstr("\"library_file\": \"library-"));
}

}  // namespace
}  // namespace motionsearch
