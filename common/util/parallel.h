// Runs fn(0) .. fn(n-1) on `threads` threads (the caller's among them),
// handing out indices one at a time. Results are deterministic when fn(i)
// writes only to slot i of its output. Returns when all calls are done.
#ifndef MOTIONSEARCH_COMMON_UTIL_PARALLEL_H_
#define MOTIONSEARCH_COMMON_UTIL_PARALLEL_H_

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

namespace motionsearch {

template <typename Fn>
void ParallelFor(int64_t n, int threads, Fn&& fn) {
  std::atomic<int64_t> next{0};
  auto worker = [&] {
    for (int64_t i = next++; i < n; i = next++) fn(i);
  };
  std::vector<std::thread> pool;
  const int64_t extra = std::min<int64_t>(threads, n) - 1;
  for (int64_t t = 0; t < extra; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
}

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_UTIL_PARALLEL_H_
