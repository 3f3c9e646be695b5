// The page in a real browser (issue 12): a small synthetic index behind a
// LocalCluster, motionsearch-web --server in front of it as a real process on
// 127.0.0.1:0, and browser_test.mjs driving headless Chromium through the
// page. The hits the page lists (by take, hybrid, upload) are checked against the gRPC answer, got here
// with `motionsearch query --server ... --json`. Screenshots of every state go
// to build/test-artifacts/web/. Skips, saying why, without chromium, the
// build's node_modules or the motionsearch-web binary.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"
#include "web/server/http.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;

constexpr char kChromium[] = "/usr/bin/chromium";

// The first missing piece the test needs, or "" when all are there.
std::string MissingPrerequisite() {
  if (!fs::exists(kChromium)) return absl::StrCat("no ", kChromium, " (Debian's chromium package)");
  if (!fs::exists(MS_WEB_NODE)) return absl::StrCat("no node at ", MS_WEB_NODE);
  if (!fs::exists(fs::path(MS_WEB_NODE_MODULES) / "puppeteer-core")) {
    return absl::StrCat("no puppeteer-core in ", MS_WEB_NODE_MODULES, " (the build's npm ci)");
  }
  if (!fs::exists(MS_WEB_BINARY)) return absl::StrCat("no ", MS_WEB_BINARY, " (web/server not built)");
  if (!fs::exists(fs::path(MS_WEB_STATIC) / "index.html")) return absl::StrCat("no page in ", MS_WEB_STATIC);
  return "";
}

std::string Stem(const std::string& path) { return fs::path(path).stem().string(); }

// `motionsearch query --server ADDR --insecure ARGS... --json` into `out_file`.
void WriteGrpcAnswer(const std::string& coordinator, std::vector<std::string> query_args, const std::string& work_dir,
                     const std::string& out_file) {
  std::vector<std::string> args = {"query", "--server", coordinator, "--insecure", "--json"};
  args.insert(args.end(), query_args.begin(), query_args.end());
  absl::StatusOr<cluster::CompletedRun> run = cluster::RunToCompletion(MS_CLI_BINARY, args, work_dir);
  ASSERT_TRUE(run.ok()) << run.status();
  ASSERT_EQ(run->exit_code, 0) << run->out;
  std::ofstream(out_file) << run->out;
}

// Waits until the web server answers /api/status with 200, that is until it
// reaches the coordinator: a loaded machine can make the first connection
// attempts time out, and the page is not the place to test that. A bound
// of 30 s, then the last answer as the error.
void WaitUntilTheWebReachesTheCluster(const std::string& web_address) {
  const size_t colon = web_address.rfind(':');
  httplib::Client client(web_address.substr(0, colon), std::stoi(web_address.substr(colon + 1)));
  client.set_read_timeout(12, 0);
  std::string last = "no answer";
  const absl::Time deadline = absl::Now() + absl::Seconds(30);
  while (absl::Now() < deadline) {
    httplib::Result r = client.Get("/api/status");
    if (r && r->status == 200) return;
    last = r ? absl::StrCat("HTTP ", r->status, ": ", r->body) : "no answer";
    absl::SleepFor(absl::Milliseconds(200));
  }
  FAIL() << "motionsearch-web did not reach the cluster within 30 s: " << last;
}

// Runs browser_test.mjs for one phase; its output goes to the test's log.
void RunPage(const std::string& phase, std::vector<std::string> extra, const std::string& work_dir) {
  std::vector<std::string> args = {MS_WEB_TEST_SCRIPT, "--phase", phase, "--node-modules", MS_WEB_NODE_MODULES,
                                   "--chromium", kChromium, "--artifacts", MS_WEB_ARTIFACTS_DIR};
  args.insert(args.end(), extra.begin(), extra.end());
  absl::StatusOr<cluster::CompletedRun> run = cluster::RunToCompletion(MS_WEB_NODE, args, work_dir, absl::Seconds(240));
  ASSERT_TRUE(run.ok()) << run.status();
  std::cout << "---- browser_test.mjs --phase " << phase << " ----\n" << run->out << std::flush;
  EXPECT_EQ(run->exit_code, 0) << "the page failed a check in phase " << phase << " (see the FAIL line above)";
}

TEST(BrowserTest, SearchWatchExportThenClusterDown) {
  if (const std::string missing = MissingPrerequisite(); !missing.empty()) {
    GTEST_SKIP() << "browser test skipped: " << missing;
  }
  testing::TempDir dir;
  synth::SetOptions set;
  set.out_dir = dir.File("takes");
  // Four of each class, so that a hit has others of its kind to match and the
  // screenshots show real scores and part bars (with two, every score is 0).
  set.per_class = 4;
  set.seed = 12;
  set.fps = 60;
  absl::StatusOr<std::vector<synth::WrittenTake>> written = synth::WriteSyntheticSet(set);
  ASSERT_TRUE(written.ok()) << written.status();
  // The last take stays out of the index: it is the uploaded query.
  const std::string upload = dir.File("upload/" + written->back().file);
  fs::create_directories(dir.File("upload"));
  fs::rename(dir.File("takes/" + written->back().file), upload);
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({set.out_dir});
  ASSERT_TRUE(files.ok()) << files.status();
  IndexBuildOptions options;
  options.num_shards = 2;
  absl::StatusOr<IndexBuildReport> report = BuildIndex(*files, dir.File("index"), options);
  ASSERT_TRUE(report.ok()) << report.status();

  cluster::ClusterLayout layout;
  layout.shard_binary = MS_SHARD_BINARY;
  layout.coordinator_binary = MS_COORDINATOR_BINARY;
  layout.index_dir = dir.File("index");
  layout.work_dir = dir.File("servers");
  absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> cluster = cluster::LocalCluster::Start(layout);
  ASSERT_TRUE(cluster.ok()) << cluster.status();
  const std::string coordinator = (*cluster)->coordinator_address();
  absl::StatusOr<std::unique_ptr<cluster::ServerProcess>> web = cluster::ServerProcess::Start(
      MS_WEB_BINARY, {"--server", coordinator, "--insecure", "--listen", "127.0.0.1:0", "--static-dir", MS_WEB_STATIC},
      dir.File("servers"), "web");
  ASSERT_TRUE(web.ok()) << web.status();
  const std::string url = absl::StrCat("http://", (*web)->address(), "/");

  const std::string take = Stem(files->front());
  WriteGrpcAnswer(coordinator, {"--motion", take}, dir.path(), dir.File("expected-take.json"));
  WriteGrpcAnswer(coordinator, {"--bvh", upload}, dir.path(), dir.File("expected-upload.json"));
  const std::string hybrid_take = Stem((*files)[files->size() / 2]);
  WriteGrpcAnswer(coordinator,
                  {"--part", absl::StrCat("lower_body=motion:", take), "--part", absl::StrCat("upper_body=motion:", hybrid_take)},
                  dir.path(), dir.File("expected-hybrid.json"));
  if (HasFatalFailure()) return;

  WaitUntilTheWebReachesTheCluster((*web)->address());
  if (HasFatalFailure()) return;
  fs::remove_all(MS_WEB_ARTIFACTS_DIR);
  RunPage("main",
          {"--url", url, "--take", take, "--upload", upload, "--expected-take", dir.File("expected-take.json"),
           "--expected-upload", dir.File("expected-upload.json"), "--hybrid-take", hybrid_take, "--expected-hybrid",
           dir.File("expected-hybrid.json"), "--downloads", dir.File("downloads")},
          dir.path());

  // Stop the whole cluster; the web server stays up and must say so.
  cluster->reset();
  RunPage("down", {"--url", url, "--take", take}, dir.path());
  EXPECT_TRUE((*web)->running()) << (*web)->LogTail();
}

}  // namespace
}  // namespace motionsearch
