// The writing process the crash test kills (ingest_crash_test.cc): opens the
// index's writer and streams adds and deletes until killed, printing a line
// before each commit and one after it is acknowledged, flushed at once:
//   BEGIN add id1,id2     BEGIN remove id3     BEGIN reindex all
//   ACK <generation>
// Takes come from the files in TAKES (chosen at random); ids are fresh, from
// "r<ROUND>-<n>"; deletes pick any live take. Usage: ms_ingest_driver INDEX TAKES ROUND
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/import/import.h"
#include "common/index/index_writer.h"
#include "common/util/files.h"

namespace motionsearch {
namespace {

int Run(const std::string& index, const std::string& takes_dir, int round) {
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({takes_dir});
  if (!files.ok() || files->empty()) {
    std::fprintf(stderr, "ms_ingest_driver: no takes in %s\n", takes_dir.c_str());
    return 2;
  }
  std::vector<std::string> contents;
  for (const std::string& f : *files) contents.push_back(*ReadFileToString(f, int64_t{1} << 26));
  // The writer killed just before may still hold the lock for a moment.
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer;
  for (int attempt = 0; attempt < 200; ++attempt) {
    writer = IndexWriter::Open(index);
    if (writer.ok() || writer.status().code() != absl::StatusCode::kFailedPrecondition) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (!writer.ok()) {
    std::fprintf(stderr, "ms_ingest_driver: %s\n", std::string(writer.status().message()).c_str());
    return 1;
  }
  std::vector<std::string> live = (*writer)->LiveIds();
  std::mt19937_64 rng(static_cast<uint64_t>(round) * 7919 + 1);
  std::printf("READY\n");
  std::fflush(stdout);
  for (int n = 0;; ++n) {
    // Now and then a reindex: a new library and every shard rewritten in one commit.
    if (rng() % 20 == 0) {
      std::printf("BEGIN reindex all\n");
      std::fflush(stdout);
      absl::StatusOr<ReindexResult> result = (*writer)->Reindex();
      if (!result.ok()) return std::fprintf(stderr, "%s\n", std::string(result.status().message()).c_str()), 1;
      std::printf("ACK %lld\n", static_cast<long long>(result->generation));
      std::fflush(stdout);
      continue;
    }
    // Removes and adds (of 1 to 3 takes each) balance near 30 live takes.
    const bool remove = !live.empty() && rng() % (live.size() > 30 ? 2 : 4) == 0;
    if (remove) {
      std::vector<std::string> ids;
      for (int b = 0, count = 1 + static_cast<int>(rng() % 3); b < count && !live.empty(); ++b) {
        const size_t k = rng() % live.size();
        ids.push_back(live[k]);
        live.erase(live.begin() + static_cast<long>(k));
      }
      std::printf("BEGIN remove %s\n", absl::StrJoin(ids, ",").c_str());
      std::fflush(stdout);
      absl::StatusOr<CommitResult> result = (*writer)->Remove(ids);
      if (!result.ok()) return std::fprintf(stderr, "%s\n", std::string(result.status().message()).c_str()), 1;
      std::printf("ACK %lld\n", static_cast<long long>(result->generation));
    } else {
      std::vector<NewTake> batch;
      std::vector<std::string> ids;
      for (int b = 0, count = 1 + static_cast<int>(rng() % 3); b < count; ++b) {
        const size_t f = rng() % files->size();
        ids.push_back(absl::StrCat("r", round, "-", n, "-", b));
        NewTake take{ids.back(), std::filesystem::path((*files)[f]).filename().string(), contents[f], "", {}};
        take.metadata.description = ids.back();  // what the test checks came back with the take
        take.metadata.attributes["round"] = std::to_string(round);
        batch.push_back(std::move(take));
      }
      std::printf("BEGIN add %s\n", absl::StrJoin(ids, ",").c_str());
      std::fflush(stdout);
      absl::StatusOr<CommitResult> result = (*writer)->Add(std::move(batch));
      if (!result.ok()) return std::fprintf(stderr, "%s\n", std::string(result.status().message()).c_str()), 1;
      live.insert(live.end(), ids.begin(), ids.end());
      std::printf("ACK %lld\n", static_cast<long long>(result->generation));
    }
    std::fflush(stdout);
    if (absl::StatusOr<int> merged = (*writer)->MergeIfNeeded(); !merged.ok()) {
      std::fprintf(stderr, "%s\n", std::string(merged.status().message()).c_str());
      return 1;
    }
  }
}

}  // namespace
}  // namespace motionsearch

int main(int argc, char** argv) {
  int round = 0;
  if (argc != 4 || !absl::SimpleAtoi(argv[3], &round)) {
    std::fprintf(stderr, "usage: ms_ingest_driver INDEX TAKES ROUND\n");
    return 2;
  }
  return motionsearch::Run(argv[1], argv[2], round);
}
