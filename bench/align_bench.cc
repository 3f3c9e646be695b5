// The frame alignment of one refinement candidate (docs/refinement.md, "What
// it costs"), at the shape search_bench's 10-second query gives it: 300 query
// frames against a window of 1500 canonical rows (the region padded by two
// query lengths on each side), 20 feature dimensions.
//   bench/align_bench [--benchmark_filter=...]
// code 0: AlignSubsequence over HalfFrameRows (the generic program in
// doubles); 1: AlignOnHalfFrames' baseline (SSE2) build; 2: its AVX2 build
// (the baseline's again on a CPU without AVX2). RefineCandidate runs 2.
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "benchmark/benchmark.h"
#include "common/search/half_frame_align.h"
#include "common/search/refine.h"

namespace motionsearch {
namespace {

constexpr int kDims = 20;

// Smooth motion quantized like frame features: per dimension a sum of two
// sines, so that costs and give-ups behave as on real takes.
std::vector<float> Motion(int frames, double begin, double step, unsigned seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> uniform(0, 1);
  std::vector<double> rate(2 * kDims), phase(2 * kDims);
  for (int v = 0; v < 2 * kDims; ++v) {
    rate[v] = 0.02 + 0.3 * uniform(random);
    phase[v] = 6.3 * uniform(random);
  }
  std::vector<float> out;
  for (int f = 0; f < frames; ++f) {
    for (int d = 0; d < kDims; ++d) {
      const double t = begin + f * step;
      const double v = std::sin(rate[2 * d] * t + phase[2 * d]) + 0.5 * std::sin(rate[2 * d + 1] * t + phase[2 * d + 1]);
      out.push_back(static_cast<float>(std::round(v * 40) / 40));
    }
  }
  return out;
}

void BM_Align(benchmark::State& state) {
  const int code = static_cast<int>(state.range(0));
  const int n = static_cast<int>(state.range(1));
  const int m = static_cast<int>(state.range(2));
  const std::vector<float> take = Motion(m, 0, 1, 7);
  const std::vector<float> query = Motion(n, m / 3 + 0.5, 1.1, 7);
  const double unbounded = std::numeric_limits<double>::infinity();
  for (auto _ : state) {
    const FrameAlignment a =
        code == 0 ? AlignSubsequence(query, HalfFrameRows(take, kDims), kDims, 4)
                  : AlignOnHalfFramesWith(code == 1 ? AlignCode::kBaseline : AlignCode::kAvx2, query, take, kDims,
                                          unbounded);
    benchmark::DoNotOptimize(a);
  }
  state.SetLabel(code == 0 ? "plain" : code == 1 ? "baseline" : (CpuHasAvx2() ? "avx2" : "baseline (no avx2)"));
  state.counters["ns_per_cell"] = benchmark::Counter(static_cast<double>(n) * (2 * m - 1) * state.iterations(),
                                                      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Align)
    ->ArgNames({"code", "n", "m"})
    ->Args({0, 300, 1500})
    ->Args({1, 300, 1500})
    ->Args({2, 300, 1500})
    ->Args({2, 60, 300})
    ->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace motionsearch

BENCHMARK_MAIN();
