// The soak test: four clients send every query form and bad inputs to a
// cluster whose shard replicas are killed, stopped and restarted at random,
// for a bounded time ($MS_SOAK_SECONDS, default 30). Every answer must be
// one of three things:
//   - complete, and equal bit for bit to the embedded engine's answer;
//   - flagged partial, and equal to the merge of the shards that answered;
//   - a clean error: a code the request can get (UNAVAILABLE, DEADLINE_EXCEEDED
//     or RESOURCE_EXHAUSTED for a good request; the expected code for a bad
//     one) with a message of bounded length.
// Never a wrong answer, never a call that outlives its deadline by more than
// a second or two, no server process lost, and the coordinator's resident
// memory bounded. The totals are printed for the closing notes.
#include <signal.h>
#include <sys/wait.h>

#include <atomic>
#include <bit>
#include <chrono>
#include <fstream>
#include <map>
#include <random>
#include <thread>

#include <grpcpp/client_context.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/support/byte_buffer.h>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/strip.h"
#include "absl/strings/ascii.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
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

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr int kShards = 4;
constexpr milliseconds kCallDeadline{4000};
// How much later than its deadline a call may return and still not count as a hang.
constexpr milliseconds kHangSlack{2000};
// The coordinator's resident memory may never exceed this during the soak.
constexpr int64_t kMaxCoordinatorRssMb = 512;
constexpr size_t kMaxErrorMessageBytes = 2048;

int SoakSeconds() {
  int seconds = 30;
  if (const char* env = std::getenv("MS_SOAK_SECONDS")) {
    if (!absl::SimpleAtoi(env, &seconds) || seconds < 1) seconds = 30;
  }
  return seconds;
}

// A query form: a request and what a correct answer to it is.
struct Form {
  std::string name;
  v1::SearchRequest request;
  // Good forms: what the embedded engine searches with.
  EncodedQuery query;
  SearchOptions options;
  // Bad forms: the one code they must get (OK for a good form).
  grpc::StatusCode bad_code = grpc::StatusCode::OK;
  // Sent as these bytes instead of `request` when not empty (undecodable requests).
  std::string raw_bytes;
};

Form Named(std::string name) {
  Form f;
  f.name = std::move(name);
  return f;
}

// The ranking as it travels, for comparing bit for bit.
bool SameRanking(const v1::SearchResponse& got, const std::vector<SearchHit>& want) {
  if (got.hits_size() != static_cast<int>(want.size())) return false;
  for (size_t i = 0; i < want.size(); ++i) {
    const v1::SearchHit& g = got.hits(static_cast<int>(i));
    const SearchHit& w = want[i];
    if (g.motion_id() != w.motion_id || std::bit_cast<uint32_t>(g.score()) != std::bit_cast<uint32_t>(w.score) ||
        g.frames().begin() != w.frames.begin || g.frames().end() != w.frames.end || g.shard() != w.shard) {
      return false;
    }
  }
  return true;
}

// The shards a response names in shard_errors ("shard 2: ...").
std::vector<bool> ShardsThatFailed(const v1::SearchResponse& response) {
  std::vector<bool> failed(kShards, false);
  for (const std::string& line : response.shard_errors()) {
    int shard = -1;
    const size_t colon = line.find(':');
    if (absl::StartsWith(line, "shard ") && colon != std::string::npos &&
        absl::SimpleAtoi(line.substr(6, colon - 6), &shard) && shard >= 0 && shard < kShards) {
      failed[shard] = true;
    }
  }
  return failed;
}

int64_t ResidentMb(pid_t pid) {
  std::ifstream status(absl::StrCat("/proc/", pid, "/status"));
  std::string line;
  while (std::getline(status, line)) {
    int64_t kb = 0;
    if (absl::StartsWith(line, "VmRSS:") &&
        absl::SimpleAtoi(absl::StripAsciiWhitespace(absl::StripSuffix(line.substr(6), "kB")), &kb)) {
      return kb / 1024;
    }
  }
  return -1;
}

// Alive and not a zombie.
bool ProcessAlive(pid_t pid) {
  if (pid <= 0 || kill(pid, 0) != 0) return false;
  std::ifstream stat(absl::StrCat("/proc/", pid, "/stat"));
  std::string all((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
  const size_t paren = all.rfind(')');
  return paren != std::string::npos && paren + 2 < all.size() && all[paren + 2] != 'Z';
}

class SoakTest : public ::testing::Test {
 protected:
  void SetUp() override {
    synth::SetOptions set;
    set.out_dir = dir_.File("takes");
    set.per_class = 2;
    set.seed = 23;
    set.fps = 60;
    absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(set, dir_.File("index"), kShards);
    ASSERT_TRUE(files.ok()) << files.status();
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir_.File("index"));
    ASSERT_TRUE(index.ok()) << index.status();
    index_ = *std::move(index);
  }

  std::string Take(const std::string& id) const { return dir_.File("takes/" + id + ".bvh"); }

  static v1::MotionSource Stored(const std::string& id, std::optional<FrameRange> range = std::nullopt) {
    v1::MotionSource s;
    s.set_motion_id(id);
    wire::FramesToWire(range, &s);
    return s;
  }
  v1::MotionSource File(const std::string& id, std::optional<FrameRange> range = std::nullopt) const {
    v1::MotionSource s;
    s.mutable_file()->set_name(id + ".bvh");
    s.mutable_file()->set_content(testing::ReadFileForTest(Take(id)));
    wire::FramesToWire(range, &s);
    return s;
  }
  EncodedQuery StoredQuery(const std::string& id, std::optional<FrameRange> range = std::nullopt) const {
    absl::StatusOr<EncodedQuery> q = QueryFromEncoded(*index_->FindMotion(id), range);
    EXPECT_TRUE(q.ok()) << q.status();
    return q.ok() ? *q : EncodedQuery{};
  }
  EncodedQuery FileQuery(const std::string& id, std::optional<FrameRange> range = std::nullopt) const {
    absl::StatusOr<Motion> motion = LoadMotion(Take(id));
    EXPECT_TRUE(motion.ok()) << motion.status();
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, {});
    EXPECT_TRUE(rig.ok()) << rig.status();
    absl::StatusOr<EncodedQuery> q = QueryFromMotion(*motion, *rig, index_->library(), range);
    EXPECT_TRUE(q.ok()) << q.status();
    return q.ok() ? *q : EncodedQuery{};
  }
  static SearchOptions Options(int top_n) {
    SearchOptions o;
    o.match = BuiltInMatchDefaults();
    o.top_n = top_n;
    return o;
  }

  std::vector<Form> GoodForms() const {
    std::vector<Form> forms;
    {
      Form f = Named("stored take");
      *f.request.mutable_query() = Stored("walk_01");
      f.request.set_top_n(20);
      f.query = StoredQuery("walk_01");
      f.options = Options(20);
      f.options.exclude_regions = {OwnRegion("walk_01", std::nullopt)};
      forms.push_back(f);
    }
    {
      Form f = Named("stored range, self kept, not refined");
      *f.request.mutable_query() = Stored("run_02", FrameRange{20, 120});
      f.request.set_include_self(true);
      f.request.set_no_refine(true);
      f.request.set_top_n(5);
      f.query = StoredQuery("run_02", FrameRange{20, 120});
      f.options = Options(5);
      f.options.refine = false;
      forms.push_back(f);
    }
    {
      Form f = Named("file upload");
      *f.request.mutable_query() = File("kick_02");
      f.request.set_top_n(30);
      f.query = FileQuery("kick_02");
      f.options = Options(30);
      forms.push_back(f);
    }
    {
      Form f = Named("file range, whole mode");
      *f.request.mutable_query() = File("squat_01", FrameRange{30, -1});
      f.request.mutable_match()->set_mode(v1::MATCH_MODE_WHOLE);
      f.query = FileQuery("squat_01", FrameRange{30, -1});
      f.options = Options(10);
      f.options.match.mode = MatchMode::kWhole;
      f.options.match.salience = false;
      forms.push_back(f);
    }
    {
      Form f = Named("hybrid of a stored take and a file range");
      v1::QueryPart* upper = f.request.add_parts();
      upper->set_node("upper_body");
      *upper->mutable_source() = Stored("punch_01");
      v1::QueryPart* lower = f.request.add_parts();
      lower->set_node("lower_body");
      *lower->mutable_source() = File("walk_02", FrameRange{0, 200});
      f.request.set_top_n(15);
      f.query = HybridQuery({{BodyNode::kUpperBody, StoredQuery("punch_01")},
                             {BodyNode::kLowerBody, FileQuery("walk_02", FrameRange{0, 200})}},
                            FeatureLayoutOf(index_->library()));
      f.options = Options(15);
      forms.push_back(f);
    }
    {
      Form f = Named("preset and weights");
      *f.request.mutable_query() = Stored("wave_01");
      f.request.set_preset("upper-body");
      (*f.request.mutable_weights())["left_hand"] = 2.5f;
      f.request.set_top_n(12);
      f.query = StoredQuery("wave_01");
      f.options = Options(12);
      f.options.weights = *WeightsPreset("upper-body");
      f.options.weights[NodeIndex(BodyNode::kLeftHand)] = 2.5f;
      f.options.exclude_regions = {OwnRegion("wave_01", std::nullopt)};
      forms.push_back(f);
    }
    return forms;
  }

  std::vector<Form> BadForms() const {
    std::vector<Form> forms;
    auto bad = [&](std::string name, grpc::StatusCode code, auto fill) {
      Form f = Named(std::move(name));
      f.bad_code = code;
      fill(&f.request);
      forms.push_back(f);
    };
    bad("unknown take", grpc::StatusCode::NOT_FOUND,
        [](v1::SearchRequest* r) { *r->mutable_query() = Stored("no_such_take"); });
    bad("unknown body node", grpc::StatusCode::INVALID_ARGUMENT, [this](v1::SearchRequest* r) {
      v1::QueryPart* p = r->add_parts();
      p->set_node(std::string(5000, 'x'));
      *p->mutable_source() = File("walk_02");
    });
    bad("broken BVH", grpc::StatusCode::INVALID_ARGUMENT, [](v1::SearchRequest* r) {
      r->mutable_query()->mutable_file()->set_name("broken.bvh");
      r->mutable_query()->mutable_file()->set_content("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n");
    });
    bad("every weight 0", grpc::StatusCode::INVALID_ARGUMENT, [](v1::SearchRequest* r) {
      *r->mutable_query() = Stored("walk_01");
      for (int n = 0; n < kNumBodyNodes; ++n) (*r->mutable_weights())[std::string(NodeName(NodeAt(n)))] = 0;
    });
    bad("no source", grpc::StatusCode::INVALID_ARGUMENT, [](v1::SearchRequest* r) { r->set_top_n(3); });
    bad("top_n too large", grpc::StatusCode::INVALID_ARGUMENT, [](v1::SearchRequest* r) {
      *r->mutable_query() = Stored("walk_01");
      r->set_top_n(wire::kMaxTopN + 1);
    });
    // Many frames of joints without channels: small to send, huge to expand.
    bad("amplification", grpc::StatusCode::RESOURCE_EXHAUSTED, [](v1::SearchRequest* r) {
      std::string bvh = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition "
                        "Zrotation Xrotation Yrotation\n";
      for (int j = 0; j < 30; ++j) bvh += absl::StrCat("  JOINT j", j, "\n  {\n    OFFSET 0 1 0\n    CHANNELS 0\n");
      bvh += "    End Site\n    {\n      OFFSET 0 1 0\n    }\n";
      for (int j = 0; j < 30; ++j) bvh += "  }\n";
      bvh += "}\nMOTION\nFrames: 1500000\nFrame Time: 0.008333\n";
      bvh.reserve(bvh.size() + 1500000 * 12);
      for (int f = 0; f < 1500000; ++f) bvh += "0 0 0 0 0 0\n";
      r->mutable_query()->mutable_file()->set_name("amplify.bvh");
      r->mutable_query()->mutable_file()->set_content(std::move(bvh));
    });
    {
      // A motion id of invalid UTF-8: the bytes of a valid request with its id replaced.
      Form f = Named("undecodable request");
      f.bad_code = grpc::StatusCode::INVALID_ARGUMENT;
      v1::SearchRequest r;
      *r.mutable_query() = Stored("ABCDEF");
      f.raw_bytes = absl::StrReplaceAll(r.SerializeAsString(), {{"ABCDEF", "\xff\xfe\xfd\xfc\xfb\xfa"}});
      forms.push_back(f);
    }
    return forms;
  }

  testing::TempDir dir_;
  std::unique_ptr<EmbeddedIndex> index_;
};

// What the soak saw, for the assertion and the printed totals.
struct Tally {
  absl::Mutex mu;
  int64_t calls = 0;
  // "complete", "partial", "good UNAVAILABLE", "bad INVALID_ARGUMENT", ...
  std::map<std::string, int64_t> outcomes;
  std::vector<std::string> problems;
  int64_t max_coordinator_rss_mb = 0;
  int64_t kills = 0, pauses = 0, restarts = 0;

  void Problem(std::string what) {
    absl::MutexLock lock(&mu);
    if (problems.size() < 50) problems.push_back(std::move(what));
  }
};

std::string CodeName(grpc::StatusCode code) {
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

TEST_F(SoakTest, EveryAnswerIsCorrectPartialAndExactOrACleanErrorUnderRandomFailures) {
  testing::TempDir work;
  cluster::ClusterLayout layout;
  layout.shard_binary = MS_SHARD_BINARY;
  layout.coordinator_binary = MS_COORDINATOR_BINARY;
  layout.index_dir = dir_.File("index");
  layout.work_dir = work.File("servers");
  layout.replicas = {1, 2, 1, 2};
  layout.coordinator_flags = {"--attempt-timeout-ms", "500", "--shard-budget-ms", "1000"};
  absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> started = cluster::LocalCluster::Start(layout);
  ASSERT_TRUE(started.ok()) << started.status();
  cluster::LocalCluster& cluster = **started;

  const std::vector<Form> good = GoodForms();
  const std::vector<Form> bad = BadForms();
  // Every good form's answer for each set of answering shards, computed on demand.
  absl::Mutex expected_mu;
  std::map<std::pair<int, int>, std::vector<SearchHit>> expected;  // (form, shard mask)
  auto expected_for = [&](int form, const std::vector<bool>& failed) {
    int mask = 0;
    for (int s = 0; s < kShards; ++s) mask |= failed[s] ? 0 : 1 << s;
    absl::MutexLock lock(&expected_mu);
    auto it = expected.find({form, mask});
    if (it != expected.end()) return it->second;
    std::vector<ShardAnswer> parts;
    for (int s = 0; s < kShards; ++s) {
      if (mask & (1 << s)) parts.push_back(index_->shards()[s]->SearchPart(good[form].query, good[form].options));
    }
    return expected[{form, mask}] = MergeShardAnswers(std::move(parts), good[form].options.top_n);
  };

  Tally tally;
  std::atomic<bool> stop{false};
  auto client = [&](int seed) {
    std::mt19937 rng(seed);
    auto channel = rpc::MakeChannel(cluster.coordinator_address());
    auto stub = v1::MotionSearch::NewStub(channel);
    grpc::GenericStub generic(channel);
    while (!stop.load()) {
      const bool send_bad = rng() % 4 == 0;
      const int index = static_cast<int>(rng() % (send_bad ? bad.size() : good.size()));
      const Form& form = send_bad ? bad[index] : good[index];
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + kCallDeadline);
      v1::SearchResponse response;
      grpc::Status status;
      const Clock::time_point start = Clock::now();
      if (!form.raw_bytes.empty()) {
        grpc::Slice slice(form.raw_bytes);
        grpc::ByteBuffer request(&slice, 1), reply;
        absl::Notification done;
        generic.UnaryCall(&context, "/motionsearch.v1.MotionSearch/Search", grpc::StubOptions(), &request, &reply,
                          [&](grpc::Status s) {
                            status = std::move(s);
                            done.Notify();
                          });
        done.WaitForNotification();
      } else {
        status = stub->Search(&context, form.request, &response);
      }
      const auto elapsed = Clock::now() - start;
      std::string outcome, problem;
      if (elapsed > kCallDeadline + kHangSlack) {
        problem = absl::StrCat("took ", elapsed / milliseconds(1), " ms, past its deadline");
      }
      if (!status.ok()) {
        outcome = absl::StrCat(send_bad ? "bad " : "good ", CodeName(status.error_code()));
        const grpc::StatusCode code = status.error_code();
        // A shard that is down may also keep a bad request from being judged
        // (the shard holding a named take, say).
        const bool shard_down = code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::DEADLINE_EXCEEDED;
        const bool allowed = send_bad ? code == form.bad_code || shard_down
                                      : shard_down || code == grpc::StatusCode::RESOURCE_EXHAUSTED;
        if (!allowed) {
          problem = absl::StrCat(CodeName(code), " ", status.error_message().substr(0, 300));
        } else if (status.error_message().empty() || status.error_message().size() > kMaxErrorMessageBytes) {
          problem = absl::StrCat("an error message of ", status.error_message().size(), " bytes");
        }
      } else if (send_bad) {
        outcome = "bad OK";
        problem = "answered OK";
      } else {
        const std::vector<bool> failed = ShardsThatFailed(response);
        const int answered = static_cast<int>(std::count(failed.begin(), failed.end(), false));
        outcome = response.partial() ? "partial" : "complete";
        if (response.partial() != (answered < kShards) || response.shards_answered() != answered) {
          problem = absl::StrCat("partial=", response.partial(), " with ", response.shards_answered(),
                                 " answered and errors ", absl::StrJoin(response.shard_errors(), "; "));
        } else if (!SameRanking(response, expected_for(index, failed))) {
          problem = absl::StrCat("a wrong ranking (", answered, " shards answered)");
        }
      }
      absl::MutexLock lock(&tally.mu);
      ++tally.calls;
      ++tally.outcomes[outcome];
      if (!problem.empty() && tally.problems.size() < 50) tally.problems.push_back(absl::StrCat(form.name, ": ", problem));
    }
  };

  // Kills, pauses and restarts replicas at random; at most two disturbed at once.
  auto chaos = [&] {
    std::mt19937 rng(7);
    struct Disturbed {
      int shard, replica;
      bool killed;
      Clock::time_point until;
    };
    std::vector<Disturbed> disturbed;
    auto heal = [&](const Disturbed& d) {
      if (d.killed) {
        absl::Status st = cluster.Restart(d.shard, d.replica);
        if (!st.ok()) tally.Problem(absl::StrCat("restart of shard ", d.shard, " failed: ", st.message()));
        absl::MutexLock lock(&tally.mu);
        ++tally.restarts;
      } else {
        cluster.replica(d.shard, d.replica).Resume();
      }
    };
    while (!stop.load()) {
      std::this_thread::sleep_for(milliseconds(200 + rng() % 600));
      const Clock::time_point now = Clock::now();
      for (auto it = disturbed.begin(); it != disturbed.end();) {
        if (it->until <= now) {
          heal(*it);
          it = disturbed.erase(it);
        } else {
          ++it;
        }
      }
      if (disturbed.size() >= 2) continue;
      const int shard = static_cast<int>(rng() % kShards);
      const int replica = static_cast<int>(rng() % layout.replicas[shard]);
      if (std::any_of(disturbed.begin(), disturbed.end(),
                      [&](const Disturbed& d) { return d.shard == shard && d.replica == replica; })) {
        continue;
      }
      const bool kill = rng() % 2 == 0;
      if (kill) {
        cluster.replica(shard, replica).Kill();
      } else {
        cluster.replica(shard, replica).Pause();
      }
      {
        absl::MutexLock lock(&tally.mu);
        ++(kill ? tally.kills : tally.pauses);
      }
      disturbed.push_back({shard, replica, kill, now + milliseconds(300 + rng() % 2500)});
    }
    for (const Disturbed& d : disturbed) heal(d);
  };

  auto watch_memory = [&] {
    while (!stop.load()) {
      const int64_t mb = ResidentMb(cluster.coordinator().pid());
      {
        absl::MutexLock lock(&tally.mu);
        tally.max_coordinator_rss_mb = std::max(tally.max_coordinator_rss_mb, mb);
      }
      std::this_thread::sleep_for(milliseconds(100));
    }
  };

  std::vector<std::thread> threads;
  for (int c = 0; c < 4; ++c) threads.emplace_back(client, 100 + c);
  threads.emplace_back(chaos);
  threads.emplace_back(watch_memory);
  std::this_thread::sleep_for(std::chrono::seconds(SoakSeconds()));
  stop = true;
  for (std::thread& t : threads) t.join();

  // Every server is still there (or back), and the whole cluster answers again.
  EXPECT_TRUE(ProcessAlive(cluster.coordinator().pid())) << cluster.coordinator().LogTail();
  for (int s = 0; s < kShards; ++s) {
    for (int r = 0; r < layout.replicas[s]; ++r) {
      EXPECT_TRUE(ProcessAlive(cluster.replica(s, r).pid())) << "shard " << s << " replica " << r;
    }
  }
  auto stub = v1::MotionSearch::NewStub(rpc::MakeChannel(cluster.coordinator_address()));
  bool whole = false;
  for (int attempt = 0; attempt < 40 && !whole; ++attempt) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + kCallDeadline);
    v1::SearchResponse response;
    whole = stub->Search(&context, good[2].request, &response).ok() && !response.partial() &&
            SameRanking(response, index_->Search(good[2].query, good[2].options));
    if (!whole) std::this_thread::sleep_for(milliseconds(250));
  }
  EXPECT_TRUE(whole) << "no complete, correct answer within 10 s after the soak";

  std::vector<std::string> outcome_lines;
  for (const auto& [what, count] : tally.outcomes) outcome_lines.push_back(absl::StrCat(what, " ", count));
  std::printf("soak: %d s, %lld calls {%s}; %lld kills, %lld pauses, %lld restarts; coordinator RSS at most %lld MB; "
              "%zu problems\n",
              SoakSeconds(), static_cast<long long>(tally.calls), absl::StrJoin(outcome_lines, ", ").c_str(),
              static_cast<long long>(tally.kills), static_cast<long long>(tally.pauses),
              static_cast<long long>(tally.restarts), static_cast<long long>(tally.max_coordinator_rss_mb),
              tally.problems.size());
  EXPECT_THAT(tally.problems, ::testing::IsEmpty());
  EXPECT_GT(tally.outcomes["complete"], 0);
  EXPECT_GT(tally.outcomes["partial"] + tally.outcomes["good UNAVAILABLE"] + tally.outcomes["good DEADLINE_EXCEEDED"], 0)
      << "the failures never showed: the soak tested nothing";
  EXPECT_LE(tally.max_coordinator_rss_mb, kMaxCoordinatorRssMb);
}

}  // namespace
}  // namespace motionsearch
