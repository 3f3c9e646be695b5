// What the cluster benchmarks share: a client of the coordinator on its own
// connection, and the percentiles they print.
#ifndef MOTIONSEARCH_BENCH_BENCH_CLIENT_H_
#define MOTIONSEARCH_BENCH_BENCH_CLIENT_H_

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "motionsearch/v1/motionsearch.grpc.pb.h"

namespace motionsearch::bench {

// A client with a connection of its own, as a separate client process would
// have (so concurrent clients do not share one HTTP/2 connection).
class BenchClient {
 public:
  explicit BenchClient(const std::string& address);
  // One Search with a 30 s deadline; false (the error on stderr, prefixed
  // with `program`) when it fails or is partial.
  bool Search(const v1::SearchRequest& request, const char* program, v1::SearchResponse* response = nullptr) const;
  v1::MotionSearch::Stub& stub() const { return *stub_; }

 private:
  std::unique_ptr<v1::MotionSearch::Stub> stub_;
};

// Milliseconds of a duration.
double Millis(std::chrono::steady_clock::duration d);
// The p-th percentile (p in [0, 100]) of `samples`, nearest rank; 0 when empty.
double Percentile(std::vector<double> samples, double p);

}  // namespace motionsearch::bench

#endif  // MOTIONSEARCH_BENCH_BENCH_CLIENT_H_
