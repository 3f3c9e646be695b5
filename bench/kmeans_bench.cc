// AdaptiveKMeans on synthetic clustered data shaped like one body node's
// PCA-reduced segment vectors: 40,000 points in 32 dimensions, drawn around
// 400 blob centers with per-blob scales and variance falling off along the
// dimensions, as after PCA. max_error is set so that K ends near 1,000.
// Arguments: thread count. Counters: final K and the number of K values tried.
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include "benchmark/benchmark.h"
#include "common/cluster/kmeans.h"

namespace motionsearch {
namespace {

constexpr int kPoints = 40000;
constexpr int kDims = 32;
constexpr int kBlobs = 400;
constexpr double kMaxError = 1.05;

// Same numbers with every standard library: no std distributions.
class Random {
 public:
  explicit Random(uint64_t seed) : rng_(seed) {}
  double Uniform() { return static_cast<double>(rng_() >> 11) * 0x1.0p-53; }
  double Gaussian() {  // Box-Muller
    const double radius = std::sqrt(-2 * std::log(1 - Uniform()));
    return radius * std::cos(2 * std::numbers::pi * Uniform());
  }

 private:
  std::mt19937_64 rng_;
};

const RowMatrixXf& ClusteredPoints() {
  static const RowMatrixXf* const points = [] {
    Random random(2009);
    std::vector<double> centers(kBlobs * kDims);
    std::vector<double> scales(kBlobs);
    for (double& c : centers) c = 8 * random.Uniform();
    for (double& s : scales) s = 0.5 + random.Uniform();
    auto* rows = new RowMatrixXf(kPoints, kDims);
    for (int i = 0; i < kPoints; ++i) {
      const int blob = static_cast<int>(random.Uniform() * kBlobs);
      for (int j = 0; j < kDims; ++j) {
        const double spread = scales[blob] / (1 + j / 8.0);
        (*rows)(i, j) = static_cast<float>(centers[blob * kDims + j] + spread * random.Gaussian());
      }
    }
    return rows;
  }();
  return *points;
}

void BM_AdaptiveKMeans(benchmark::State& state) {
  const RowMatrixXf& points = ClusteredPoints();
  AdaptiveKMeansParams params;
  params.initial_k = 10;
  params.max_error = kMaxError;
  params.threads = static_cast<int>(state.range(0));
  Clustering result;
  for (auto _ : state) {
    result = AdaptiveKMeans(points, params);
    benchmark::DoNotOptimize(result.assignment.data());
  }
  state.counters["K"] = static_cast<double>(result.centers.rows());
  state.counters["steps"] = result.steps;
  state.counters["max_error"] = result.max_error;
}
BENCHMARK(BM_AdaptiveKMeans)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace motionsearch

BENCHMARK_MAIN();
