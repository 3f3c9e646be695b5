// For tests of servers with --metrics-listen: a plain HTTP GET on loopback
// and the samples of Prometheus' text format, to assert on what /metrics
// answers exactly as a scraper sees it.
#ifndef MOTIONSEARCH_RPC_METRICS_TESTING_H_
#define MOTIONSEARCH_RPC_METRICS_TESTING_H_

#include <map>
#include <optional>
#include <string>
#include <utility>

#include "absl/status/statusor.h"

namespace motionsearch::rpc::testing {

using Labels = std::map<std::string, std::string>;

struct HttpAnswer {
  std::string status_line;  // "HTTP/1.1 200 OK"
  std::string body;
};
// GET http://127.0.0.1:PORT/PATH over a plain socket (HTTP/1.0, the server
// closes); every read and write is bounded by 10 s.
absl::StatusOr<HttpAnswer> HttpGet(int port, const std::string& path);

// The text format's samples: name -> (labels, value), comments skipped.
// InvalidArgument, naming the line, for a line that is not a sample.
using Samples = std::multimap<std::string, std::pair<Labels, double>>;
absl::StatusOr<Samples> ParseSamples(const std::string& text);

// The value of the one sample name{labels} (exactly that label set), or nullopt.
std::optional<double> Sample(const Samples& samples, const std::string& name, const Labels& labels);
double SampleOr0(const Samples& samples, const std::string& name, const Labels& labels);

// GET /metrics, checked for a 200 and parsed.
absl::StatusOr<Samples> Scrape(int port);

}  // namespace motionsearch::rpc::testing

#endif  // MOTIONSEARCH_RPC_METRICS_TESTING_H_
