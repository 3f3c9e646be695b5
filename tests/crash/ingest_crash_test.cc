// Crash safety of the living index (docs/repository.md, "Failure cases"):
// a writing process (ms_ingest_driver) streams adds, deletes and now and
// then a reindex, and is
// killed with SIGKILL at random moments, over and over; after each kill the
// index must load with every checksum verified, hold every acknowledged add
// (searchable) and none of the acknowledged deletes, and show the one commit
// in flight either whole or not at all. Every 20th round the newest file is
// also torn (truncated at random), as a disk that lost its last write would;
// the index must then load at an acknowledged state at most one commit old.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <filesystem>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "absl/strings/ascii.h"
#include "absl/strings/str_split.h"
#include "common/import/import.h"
#include "common/index/generations.h"
#include "common/index/index_builder.h"
#include "common/search/query.h"
#include "common/search/searcher.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/synth/synthetic_takes.h"

extern char** environ;

namespace motionsearch {
namespace {

namespace fs = std::filesystem;

constexpr int kKills = 200;
constexpr int kTearEvery = 20;

// One run of the driver: its output up to the kill, `delay_ms` after it
// said READY (its writer is open), or after its start when `during_open`.
std::string RunAndKill(const std::string& index, const std::string& takes, int round, int delay_ms,
                       bool during_open) {
  int out[2];
  if (::pipe2(out, O_CLOEXEC) != 0) return "";
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, out[1], STDOUT_FILENO);
  const std::string round_text = std::to_string(round);
  std::vector<char*> argv = {const_cast<char*>(MS_INGEST_DRIVER), const_cast<char*>(index.c_str()),
                             const_cast<char*>(takes.c_str()), const_cast<char*>(round_text.c_str()), nullptr};
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, MS_INGEST_DRIVER, &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(out[1]);
  if (spawned != 0) {
    ::close(out[0]);
    return "";
  }
  std::mutex mu;
  std::condition_variable ready_cv;
  bool ready = false;
  std::string output;
  std::thread reader([&] {
    char buffer[4096];
    ssize_t n;
    while ((n = ::read(out[0], buffer, sizeof(buffer))) > 0) {
      std::lock_guard<std::mutex> lock(mu);
      output.append(buffer, static_cast<size_t>(n));
      if (!ready && output.find("READY\n") != std::string::npos) {
        ready = true;
        ready_cv.notify_all();
      }
    }
  });
  if (!during_open) {
    std::unique_lock<std::mutex> lock(mu);
    ready_cv.wait_for(lock, std::chrono::seconds(30), [&] { return ready; });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  reader.join();
  ::close(out[0]);
  return output;
}

struct Op {
  bool add = true;
  std::vector<std::string> ids;
  bool reindex = false;
};

// The acknowledged ops of one run, and the one in flight at the kill, if any.
void ParseRun(const std::string& output, std::vector<Op>* acked, std::optional<Op>* in_flight) {
  std::optional<Op> open;
  for (absl::string_view line : absl::StrSplit(output, '\n')) {
    if (absl::StartsWith(line, "BEGIN ")) {
      std::vector<std::string> words = absl::StrSplit(line, ' ');
      if (words.size() != 3) continue;  // cut mid-line: the kill came while printing
      open = Op{words[1] == "add", {}, words[1] == "reindex"};
      // A reindex changes no take's liveness: an op of no ids.
      if (!open->reindex) open->ids = absl::StrSplit(words[2], ',');
    } else if (absl::StartsWith(line, "ACK ") && open) {
      acked->push_back(*open);
      open.reset();
    }
  }
  *in_flight = open;
}

void Apply(const Op& op, std::set<std::string>* live) {
  for (const std::string& id : op.ids) {
    if (op.add) {
      live->insert(id);
    } else {
      live->erase(id);
    }
  }
}

// The newest of the index's generation and segment files.
std::string NewestFile(const std::string& index) {
  std::string newest;
  fs::file_time_type when{};
  for (const fs::directory_entry& e : fs::directory_iterator(index)) {
    const std::string name = e.path().filename().string();
    if (!GenerationNumberOf(name) && !(absl::StartsWith(name, "seg-") && absl::EndsWith(name, ".mss"))) continue;
    if (newest.empty() || e.last_write_time() > when) newest = e.path().string(), when = e.last_write_time();
  }
  return newest;
}

TEST(IngestCrashTest, KilledWritersLoseNothingAcknowledged) {
  testing::TempDir dir;
  synth::SetOptions set;
  set.out_dir = dir.File("takes");
  set.per_class = 1;
  set.seed = 3;
  set.fps = 30;
  ASSERT_TRUE(synth::WriteSyntheticSet(set).ok());
  const std::string index = dir.File("index");
  IndexBuildOptions build;
  build.num_shards = 2;
  absl::StatusOr<IndexBuildReport> report = BuildIndex(*FindMotionFiles({set.out_dir}), index, build);
  ASSERT_TRUE(report.ok()) << report.status();

  std::set<std::string> live;
  {
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> loaded = EmbeddedIndex::Load(index);
    ASSERT_TRUE(loaded.ok());
    for (const auto& shard : (*loaded)->shards()) {
      for (const EncodedMotion& m : shard->shard().motions) live.insert(m.info.id);
    }
  }
  // The acknowledged state before the newest commit: what a torn newest file may take the index back to.
  std::set<std::string> before_last = live;
  std::mt19937_64 rng(17);
  int acked_total = 0, in_flight_applied = 0, in_flight_lost = 0, torn = 0, reindexes = 0, reindexes_cut = 0;
  const auto start = std::chrono::steady_clock::now();
  for (int round = 0; round < kKills; ++round) {
    // One kill in four while the writer opens (and cleans up), the rest during the stream.
    const bool during_open = rng() % 4 == 0;
    const std::string output =
        RunAndKill(index, set.out_dir, round, static_cast<int>(rng() % (during_open ? 150 : 400)), during_open);
    std::vector<Op> acked;
    std::optional<Op> in_flight;
    ParseRun(output, &acked, &in_flight);
    for (const Op& op : acked) {
      before_last = live;
      Apply(op, &live);
      reindexes += op.reindex ? 1 : 0;
    }
    reindexes_cut += in_flight && in_flight->reindex ? 1 : 0;
    acked_total += static_cast<int>(acked.size());
    std::set<std::string> with_in_flight = live;
    if (in_flight) Apply(*in_flight, &with_in_flight);

    const bool tear = round % kTearEvery == kTearEvery - 1;
    if (tear) {
      const std::string newest = NewestFile(index);
      ASSERT_FALSE(newest.empty());
      fs::resize_file(newest, rng() % fs::file_size(newest));
      ++torn;
    }
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> loaded = EmbeddedIndex::Load(index);
    ASSERT_TRUE(loaded.ok()) << "round " << round << ": " << loaded.status();
    std::set<std::string> found;
    for (const auto& shard : (*loaded)->shards()) {
      for (const EncodedMotion& m : shard->shard().motions) found.insert(m.info.id);
    }
    if (found == live) {
      in_flight_lost += in_flight ? 1 : 0;
    } else if (in_flight && found == with_in_flight) {
      ++in_flight_applied;
      before_last = live;
    } else {
      // Only a torn file may take the index back, and by one commit at most.
      ASSERT_TRUE(tear && found == before_last)
          << "round " << round << ": the index holds " << found.size() << " takes, " << live.size()
          << " acknowledged\n" << output;
    }
    live = found;
    // Every live take added by a driver is searchable, with its metadata: its own query finds it first.
    for (const std::string& id : found) {
      const bool from_driver = id.size() > 1 && id[0] == 'r' && absl::ascii_isdigit(id[1]);  // "r<round>-..."
      if (!from_driver || rng() % 8 != 0) continue;
      const EncodedMotion* m = (*loaded)->FindMotion(id);
      ASSERT_NE(m, nullptr) << id;
      EXPECT_EQ(m->info.metadata.description, id);  // its metadata came with it
      absl::StatusOr<EncodedQuery> query = QueryFromEncoded(*m, std::nullopt);
      ASSERT_TRUE(query.ok());
      SearchOptions options;
      options.top_n = 200;
      const std::vector<SearchHit> hits = (*loaded)->Search(*query, options);
      ASSERT_FALSE(hits.empty());
      bool top = false;
      for (const SearchHit& h : hits) top = top || (h.motion_id == id && h.score == hits[0].score);
      EXPECT_TRUE(top) << id << " is not among the best hits of its own query";
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("%d kills (%d torn) in %.1f s: %d acknowledged commits kept; the commit in flight was whole %d times "
              "and absent %d times; %d of them reindexes, and %d reindexes were cut by a kill; %zu takes live at the end\n",
              kKills, torn, seconds, acked_total, in_flight_applied, in_flight_lost, reindexes, reindexes_cut,
              live.size());
  EXPECT_GT(acked_total, kKills / 2);  // the kills came during streams, not only at start-up
}

}  // namespace
}  // namespace motionsearch
