// ParseBvh throughput, in bytes of BVH text per second, over
//  - BM_ParseBvhCmu: every real CMU BVH file ($MS_CMU_DATA, else
//    ../shared/data/cmu beside the source tree), read into memory first;
//  - BM_ParseBvhSynthetic: a CMU-shaped BVH made here, so the number is
//    comparable on machines without the data.
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "benchmark/benchmark.h"
#include "common/import/bvh_reader.h"
#include "common/import/import.h"
#include "common/util/files.h"

namespace motionsearch {
namespace {

struct Corpus {
  std::vector<std::pair<std::string, std::string>> files;  // path, text
  int64_t bytes = 0;
  std::string error;  // why there are no files
};

std::string CmuDataDir() {
  const char* env = std::getenv("MS_CMU_DATA");
  return env != nullptr && *env != '\0' ? env : MS_SOURCE_DIR "/../shared/data/cmu";
}

Corpus LoadCmuCorpus() {
  Corpus corpus;
  const std::string dir = CmuDataDir();
  if (!std::filesystem::is_directory(dir)) {
    corpus.error = absl::StrCat("CMU data not found at ", dir, " (set MS_CMU_DATA)");
    return corpus;
  }
  absl::StatusOr<std::vector<std::string>> paths = FindMotionFiles({dir});
  if (!paths.ok()) {
    corpus.error = std::string(paths.status().message());
    return corpus;
  }
  for (const std::string& path : *paths) {
    if (std::filesystem::path(path).extension() != ".bvh") continue;
    absl::StatusOr<std::string> text = ReadFileToString(path, ImportLimits().max_file_bytes);
    if (!text.ok()) {
      corpus.error = std::string(text.status().message());
      return corpus;
    }
    corpus.bytes += static_cast<int64_t>(text->size());
    corpus.files.emplace_back(path, *std::move(text));
  }
  if (corpus.files.empty()) corpus.error = absl::StrCat("no .bvh files under ", dir);
  return corpus;
}

void BM_ParseBvhCmu(benchmark::State& state) {
  static const Corpus* const corpus = new Corpus(LoadCmuCorpus());
  if (!corpus->error.empty()) {
    state.SkipWithError(corpus->error.c_str());
    return;
  }
  for (auto _ : state) {
    for (const auto& [path, text] : corpus->files) {
      absl::StatusOr<Motion> motion = ParseBvh(text, path);
      if (!motion.ok()) {
        state.SkipWithError(std::string(motion.status().message()).c_str());
        return;
      }
      benchmark::DoNotOptimize(motion->rotations.data());
    }
  }
  state.SetBytesProcessed(state.iterations() * corpus->bytes);
  state.counters["files"] = static_cast<double>(corpus->files.size());
}
BENCHMARK(BM_ParseBvhCmu)->Unit(benchmark::kMillisecond);

// A chain of `joints` joints (root with 6 channels, the rest ZYX) and
// `frames` frames of pseudo-random angles printed like the CMU files (4 decimals).
std::string MakeSyntheticBvh(int joints, int frames) {
  std::string text =
      "HIERARCHY\nROOT j0\n{\n\tOFFSET 0 0 0\n"
      "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n";
  for (int j = 1; j < joints; ++j) {
    absl::StrAppend(&text, std::string(j, '\t'), "JOINT j", j, "\n", std::string(j, '\t'), "{\n",
                    std::string(j + 1, '\t'), "OFFSET 1.5 -2.25 0.125\n", std::string(j + 1, '\t'),
                    "CHANNELS 3 Zrotation Yrotation Xrotation\n");
  }
  absl::StrAppend(&text, std::string(joints, '\t'), "End Site\n", std::string(joints, '\t'), "{\n",
                  std::string(joints + 1, '\t'), "OFFSET 0 1 0\n", std::string(joints, '\t'), "}\n");
  for (int j = joints - 1; j >= 0; --j) absl::StrAppend(&text, std::string(j, '\t'), "}\n");
  absl::StrAppend(&text, "MOTION\nFrames: ", frames, "\nFrame Time: 0.0083333\n");
  uint64_t seed = 0x9E3779B97F4A7C15ull;
  const int values = 6 + 3 * (joints - 1);
  for (int f = 0; f < frames; ++f) {
    for (int v = 0; v < values; ++v) {
      seed = seed * 6364136223846793005ull + 1442695040888963407ull;
      const double x = static_cast<double>(seed >> 11) / static_cast<double>(uint64_t{1} << 53) * 360.0 - 180.0;
      absl::StrAppend(&text, v == 0 ? "" : " ", absl::StrFormat("%.4f", x));
    }
    text += '\n';
  }
  return text;
}

void BM_ParseBvhSynthetic(benchmark::State& state) {
  const std::string text = MakeSyntheticBvh(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  for (auto _ : state) {
    absl::StatusOr<Motion> motion = ParseBvh(text, "synthetic.bvh");
    if (!motion.ok()) {
      state.SkipWithError(std::string(motion.status().message()).c_str());
      return;
    }
    benchmark::DoNotOptimize(motion->rotations.data());
  }
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(text.size()));
}
// 31 joints like the CMU skeleton; 2000 frames is about 17 s at 120 fps.
BENCHMARK(BM_ParseBvhSynthetic)->Args({31, 2000})->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace motionsearch

BENCHMARK_MAIN();
