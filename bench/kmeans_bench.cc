// AdaptiveKMeans on synthetic data shaped like one body node's PCA-reduced
// segment vectors: 40,000 points in 32 dimensions around 300 blob centers,
// with variance falling off along the dimensions as after PCA (by 0.7 per
// dimension, about 4 effective dimensions) and per-blob spreads. max_error is
// set so that K ends near 1,000 (1,031 with the default parameters).
// Argument: thread count. Counters: final K, K values tried, largest error.
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include "benchmark/benchmark.h"
#include "common/stats/kmeans.h"

namespace motionsearch {
namespace {

constexpr int kPoints = 40000;
constexpr int kDims = 32;
constexpr int kBlobs = 300;
constexpr double kDecay = 0.7;
constexpr double kMaxError = 0.87;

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

RowMatrixXf MakePoints() {
  Random random(2009);
  std::vector<double> centers(kBlobs * kDims);
  std::vector<double> spreads(kBlobs);
  for (int b = 0; b < kBlobs; ++b) {
    for (int j = 0; j < kDims; ++j) centers[b * kDims + j] = 4 * std::pow(kDecay, j) * random.Gaussian();
  }
  for (double& s : spreads) s = 0.3 + 0.7 * random.Uniform();
  RowMatrixXf points(kPoints, kDims);
  for (int i = 0; i < kPoints; ++i) {
    const int b = static_cast<int>(random.Uniform() * kBlobs);
    for (int j = 0; j < kDims; ++j) {
      points(i, j) = static_cast<float>(centers[b * kDims + j] + spreads[b] * std::pow(kDecay, j) * random.Gaussian());
    }
  }
  return points;
}

void BM_AdaptiveKMeans(benchmark::State& state) {
  static const RowMatrixXf points = MakePoints();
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
