// Costs and limits against real server processes on loopback: an
// amplification file refused before work and with little memory, a flood
// answered RESOURCE_EXHAUSTED and never UNKNOWN, a deadline that stops the
// work (CPU stops being used), unfinished HTTP/2 streams closed within the
// stated time with RSS bounded, bounded error text, overlapping parts, zero
// weights and nameless files refused, and memory returned after a burst.
// docs/limits.md gives every limit.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <regex>
#include <sstream>
#include <thread>

#include <grpcpp/client_context.h>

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
using Clock = std::chrono::steady_clock;

// A field of /proc/PID/status in kB ("VmRSS", "VmHWM").
int64_t StatusKb(pid_t pid, const std::string& field) {
  std::ifstream in(absl::StrCat("/proc/", pid, "/status"));
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(field + ":", 0) == 0) return std::stoll(line.substr(field.size() + 1));
  }
  return -1;
}

// User plus system CPU of `pid`, seconds.
double CpuSeconds(pid_t pid) {
  std::ifstream in(absl::StrCat("/proc/", pid, "/stat"));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::istringstream fields(text.substr(text.rfind(')') + 2));
  std::string f;
  long long utime = 0, stime = 0;
  for (int i = 3; i <= 15 && fields >> f; ++i) {
    if (i == 14) utime = std::stoll(f);
    if (i == 15) stime = std::stoll(f);
  }
  return static_cast<double>(utime + stime) / sysconf(_SC_CLK_TCK);
}

class LimitsClusterTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    synth::SetOptions set;
    set.out_dir = dir_->File("takes");
    set.per_class = 2;
    set.seed = 5;
    set.fps = 60;
    absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(set, dir_->File("index"), 2);
    ASSERT_TRUE(files.ok()) << files.status();
    take_ = new std::string((*files)[0]);
  }
  static void TearDownTestSuite() {
    delete take_;
    delete dir_;
  }
  void TearDown() override {
    stub_.reset();
    cluster_.reset();
    work_.reset();
  }

  void StartCluster(std::vector<std::string> coordinator_flags = {}) {
    work_ = std::make_unique<testing::TempDir>();
    cluster::ClusterLayout layout;
    layout.shard_binary = MS_SHARD_BINARY;
    layout.coordinator_binary = MS_COORDINATOR_BINARY;
    layout.index_dir = dir_->File("index");
    layout.work_dir = work_->File("servers");
    layout.coordinator_flags = std::move(coordinator_flags);
    absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> c = cluster::LocalCluster::Start(layout);
    ASSERT_TRUE(c.ok()) << c.status();
    cluster_ = *std::move(c);
    stub_ = v1::MotionSearch::NewStub(rpc::MakeChannel(cluster_->coordinator_address()));
  }
  pid_t coordinator_pid() { return cluster_->coordinator().pid(); }

  // The synthetic take's hierarchy with CHANNELS 0 on every joint but the
  // root, and `frames` frame lines of 6 zeros: an amplification file.
  static std::string ZeroChannelFile(int frames) {
    const std::string text = testing::ReadFileForTest(*take_);
    std::string head = text.substr(0, text.find("MOTION"));
    bool first = true;
    std::string out;
    std::istringstream lines(head);
    std::string line;
    const std::regex channels(R"(^(\s*)CHANNELS\s+\d+.*$)");
    while (std::getline(lines, line)) {
      std::smatch m;
      if (std::regex_match(line, m, channels)) {
        line = m[1].str() + (first ? "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
                                   : "CHANNELS 0");
        first = false;
      }
      out += line + "\n";
    }
    absl::StrAppend(&out, "MOTION\nFrames: ", frames, "\nFrame Time: 0.008333\n");
    out.reserve(out.size() + static_cast<size_t>(frames) * 12);
    for (int f = 0; f < frames; ++f) out += "0 0 0 0 0 0\n";
    return out;
  }

  static v1::SearchRequest FileRequest(const std::string& name, std::string content) {
    v1::SearchRequest r;
    r.mutable_query()->mutable_file()->set_name(name);
    r.mutable_query()->mutable_file()->set_content(std::move(content));
    r.set_top_n(5);
    return r;
  }

  grpc::Status Search(const v1::SearchRequest& request, std::chrono::milliseconds deadline,
                      v1::SearchResponse* response = nullptr) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + deadline);
    v1::SearchResponse ignored;
    return stub_->Search(&context, request, response != nullptr ? response : &ignored);
  }

  static testing::TempDir* dir_;
  static std::string* take_;
  std::unique_ptr<testing::TempDir> work_;
  std::unique_ptr<cluster::LocalCluster> cluster_;
  std::unique_ptr<v1::MotionSearch::Stub> stub_;
};
testing::TempDir* LimitsClusterTest::dir_ = nullptr;
std::string* LimitsClusterTest::take_ = nullptr;

// Defect 1. Before: 6.6 GB of coordinator RSS and 52 s of CPU (docs/limits.md).
TEST_F(LimitsClusterTest, AmplificationFileIsRefusedBeforeWorkWithLittleMemory) {
  StartCluster();
  const v1::SearchRequest request = FileRequest("amp.bvh", ZeroChannelFile(1'600'000));
  EXPECT_LT(request.ByteSizeLong(), 20u << 20);
  const Clock::time_point start = Clock::now();
  const grpc::Status st = Search(request, std::chrono::seconds(60));
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  EXPECT_THAT(st.error_message(), HasSubstr("query file amp.bvh: 1,600,000 frames x "));
  EXPECT_THAT(st.error_message(), HasSubstr("(--max-request-mb)"));
  EXPECT_LT(seconds, 10) << "refused from the header, not after parsing";
  // The 19 MB request itself, gRPC's buffers and the library: far from GBs.
  EXPECT_LT(StatusKb(coordinator_pid(), "VmHWM"), 400 * 1024);
}

TEST_F(LimitsClusterTest, TooLongAQueryIsRefusedByTheFrameCap) {
  StartCluster({"--max-query-frames", "1000"});
  const grpc::Status st = Search(FileRequest("long.bvh", ZeroChannelFile(8000)), std::chrono::seconds(30));
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  EXPECT_THAT(st.error_message(), HasSubstr("(--max-query-frames)"));
}

// A flood of expensive requests: each admitted one runs, the others are told
// the server is busy; nothing answers UNKNOWN or brings the server down.
TEST_F(LimitsClusterTest, AFloodAnswersResourceExhaustedNeverUnknown) {
  // Each request is estimated at about 120 MB: one fits in 200 MB at a time.
  StartCluster({"--max-inflight-mb", "200", "--max-query-frames", "100000"});
  const v1::SearchRequest request = FileRequest("mid.bvh", ZeroChannelFile(45000));
  std::vector<grpc::Status> results(6);
  std::vector<std::thread> threads;
  for (size_t i = 0; i < results.size(); ++i) {
    threads.emplace_back([&, i] { results[i] = Search(request, std::chrono::seconds(120)); });
  }
  for (std::thread& t : threads) t.join();
  int ok = 0, busy = 0;
  for (const grpc::Status& st : results) {
    if (st.ok()) {
      ++ok;
    } else {
      EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
      if (st.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
        EXPECT_THAT(st.error_message(), HasSubstr("server busy"));
        ++busy;
      }
    }
  }
  EXPECT_GE(ok, 1);
  EXPECT_GE(busy, 1);
  EXPECT_TRUE(Search(FileRequest("take.bvh", testing::ReadFileForTest(*take_)), std::chrono::seconds(30)).ok());
}

// An admitted but expensive file with a 200 ms deadline stops parsing and
// encoding soon after it: a small share of the CPU an unbounded run takes,
// and none once the call has ended.
TEST_F(LimitsClusterTest, ADeadlineStopsTheWorkAndItsCpu) {
  StartCluster({"--max-request-mb", "100000", "--max-query-frames", "100000000", "--max-inflight-mb", "100000"});
  const v1::SearchRequest request = FileRequest("slow.bvh", ZeroChannelFile(150000));
  const pid_t pid = coordinator_pid();
  double cpu = CpuSeconds(pid);
  const grpc::Status unbounded = Search(request, std::chrono::seconds(300));
  const double unbounded_cpu = CpuSeconds(pid) - cpu;
  ASSERT_TRUE(unbounded.ok()) << unbounded.error_message();
  ASSERT_GT(unbounded_cpu, 0.5) << "the file must be expensive for the comparison to mean anything";

  cpu = CpuSeconds(pid);
  const grpc::Status bounded = Search(request, std::chrono::milliseconds(200));
  EXPECT_EQ(bounded.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const double bounded_cpu = CpuSeconds(pid) - cpu;
  std::printf("coordinator CPU: %.2f s unbounded, %.2f s with a 200 ms deadline\n", unbounded_cpu, bounded_cpu);
  EXPECT_LT(bounded_cpu, 0.5 * unbounded_cpu) << "bounded " << bounded_cpu << " s, unbounded " << unbounded_cpu << " s";
  cpu = CpuSeconds(pid);
  std::this_thread::sleep_for(std::chrono::seconds(1));
  EXPECT_LT(CpuSeconds(pid) - cpu, 0.2) << "the stopped request still uses CPU";
}

// Defect 5: 100 KB of client input in a name comes back quoted short, with
// the real code, never RESOURCE_EXHAUSTED "metadata size exceeds limit".
TEST_F(LimitsClusterTest, ErrorTextQuotesClientInputShort) {
  StartCluster();
  const std::string huge(100000, 'x');
  v1::SearchRequest node;
  v1::QueryPart* part = node.add_parts();
  part->set_node(huge);
  part->mutable_source()->set_motion_id("a");
  v1::SearchRequest file = FileRequest(huge + ".bvh", "HIERARCHY\nROOT " + huge + "\n{\n");
  v1::SearchRequest motion;
  motion.mutable_query()->set_motion_id(huge);
  for (const auto& [request, code] : {std::pair{node, grpc::StatusCode::INVALID_ARGUMENT},
                                      std::pair{file, grpc::StatusCode::INVALID_ARGUMENT},
                                      std::pair{motion, grpc::StatusCode::NOT_FOUND}}) {
    const grpc::Status st = Search(request, std::chrono::seconds(30));
    EXPECT_EQ(st.error_code(), code) << st.error_message().substr(0, 300);
    EXPECT_LE(st.error_message().size(), 1024u);
    EXPECT_THAT(st.error_message(), HasSubstr("more bytes)"));
  }
}

// Defect 7.
TEST_F(LimitsClusterTest, OverlappingPartsZeroWeightsAndNamelessFilesAreRefused) {
  StartCluster();
  auto parts = [](std::vector<std::string> nodes) {
    v1::SearchRequest r;
    for (const std::string& n : nodes) {
      v1::QueryPart* p = r.add_parts();
      p->set_node(n);
      p->mutable_source()->set_motion_id("no_such_take");
    }
    return r;
  };
  struct Case {
    v1::SearchRequest request;
    std::string expected;
  };
  std::vector<Case> cases = {
      {parts({"upper_body", "upper_body"}), "name the same node"},
      {parts({"upper_body", "left_arm"}), "overlap: left_arm lies under upper_body"},
      {parts({"head", "whole_body"}), "overlap: head lies under whole_body"},
      {FileRequest("", "HIERARCHY"), "file.name is empty"},
      {FileRequest("walk", "HIERARCHY"), "expected a .bvh, .amc, .fbx, .glb or .gltf file"},
      {FileRequest(".bvh", "HIERARCHY"), "expected a .bvh, .amc, .fbx, .glb or .gltf file"},
      {FileRequest(" .bvh", "HIERARCHY"), "expected a name before the extension"},
  };
  v1::SearchRequest zero;
  zero.mutable_query()->set_motion_id("no_such_take");
  for (int n = 0; n < kNumBodyNodes; ++n) (*zero.mutable_weights())[std::string(NodeName(NodeAt(n)))] = 0;
  cases.push_back({zero, "every weight is 0: nothing would be scored"});
  for (const Case& c : cases) {
    const grpc::Status st = Search(c.request, std::chrono::seconds(30));
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.expected << ": " << st.error_message();
    EXPECT_THAT(st.error_message(), HasSubstr(c.expected));
  }
}

// Defect 8. Before: RSS stayed at 205 MB after such a burst (peak 1.16 GB).
TEST_F(LimitsClusterTest, MemoryIsReturnedAfterABurstOfLargeRequests) {
  StartCluster({"--max-query-frames", "100000", "--max-inflight-mb", "4000"});
  const v1::SearchRequest request = FileRequest("mid.bvh", ZeroChannelFile(80000));
  for (int round = 0; round < 2; ++round) {
    std::vector<std::thread> threads;
    for (int i = 0; i < 4; ++i) {
      threads.emplace_back([&] { EXPECT_TRUE(Search(request, std::chrono::seconds(120)).ok()); });
    }
    for (std::thread& t : threads) t.join();
  }
  const int64_t peak = StatusKb(coordinator_pid(), "VmHWM");
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const int64_t now = StatusKb(coordinator_pid(), "VmRSS");
  EXPECT_GT(peak, 300 * 1024) << "the burst must be large for the check to mean anything";
  EXPECT_LT(now, 120 * 1024) << "RSS after the burst, kB (peak " << peak << " kB)";
}

// Defect 2: 64 streams of a 16 MB message one byte short on one connection
// (a hand-written HTTP/2 client). Before: 1.04 GB held while the connection
// lived. Now the transport's memory is bounded and the connection closed at
// its age plus grace.
TEST_F(LimitsClusterTest, UnfinishedStreamsAreClosedAndTheirMemoryBounded) {
  StartCluster({"--transport-memory-mb", "128", "--max-connection-age-ms", "3000", "--connection-age-grace-ms",
                "2000"});
  absl::StatusOr<cluster::CompletedRun> run = cluster::RunToCompletion(
      "/usr/bin/python3",
      {MS_UNFINISHED_STREAMS_SCRIPT, "--server", cluster_->coordinator_address(), "--pid",
       absl::StrCat(coordinator_pid()), "--streams", "64", "--mb", "16", "--send-timeout-s", "30",
       "--closed-within-s", "15", "--max-rss-mb", "350"},
      work_->path(), absl::Seconds(90));
  ASSERT_TRUE(run.ok()) << run.status();
  std::cout << run->out;  // the RSS figures and when the server closed, for the log
  EXPECT_EQ(run->exit_code, 0) << run->out;
  EXPECT_THAT(run->out, HasSubstr("closed by the server"));
  // The server still answers.
  EXPECT_TRUE(Search(FileRequest("take.bvh", testing::ReadFileForTest(*take_)), std::chrono::seconds(30)).ok());
}

}  // namespace
}  // namespace motionsearch
