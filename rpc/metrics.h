// A server process's Prometheus metrics (docs/observability.md): every RPC's
// count and latency by method and gRPC code, recorded by a server
// interceptor that StartServer installs, plus what the coordinator and shard
// code report through the functions below. Served as Prometheus text on
// http://HOST:PORT/metrics when the server has --metrics-listen HOST:PORT.
//
// The Prometheus client library stays behind this header (pimpl): callers
// see plain types only. Every function is thread-safe and cheap (a hash
// lookup and an atomic add), so hot paths may call them per request.
#ifndef MOTIONSEARCH_RPC_METRICS_H_
#define MOTIONSEARCH_RPC_METRICS_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>
#include "absl/strings/string_view.h"

#include <grpcpp/support/status.h>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "rpc/serve.h"

namespace grpc::experimental {
class ServerInterceptorFactoryInterface;
}  // namespace grpc::experimental

namespace motionsearch::rpc {

class ServerMetrics {
 public:
  // Metrics that are recorded but not served: a server without
  // --metrics-listen, or a service under test. The functions below work
  // the same; nothing listens.
  ServerMetrics();
  // Recorded and served on `listen` (HOST:PORT; port 0 picks a free one).
  // Unavailable when the address cannot be bound.
  static absl::StatusOr<std::unique_ptr<ServerMetrics>> Serve(const std::string& listen);
  ~ServerMetrics();
  ServerMetrics(const ServerMetrics&) = delete;
  ServerMetrics& operator=(const ServerMetrics&) = delete;

  bool serving() const;         // listening for scrapes
  int port() const;             // the bound port; 0 when not serving
  const std::string& address() const;  // HOST:PORT as bound; "" when not serving

  // ---- RPCs (the interceptor calls this; nothing else needs to) ----
  // motionsearch_requests_total{method,code} and
  // motionsearch_request_duration_seconds{method,code}. `method` is the full
  // name without its leading slash ("motionsearch.v1.MotionSearch/Search").
  void RecordRequest(absl::string_view method, grpc::StatusCode code, absl::Duration elapsed);
  // A factory for StartServer's builder: one interceptor per call. Methods
  // of the services named ("motionsearch.v1.ShardService"; their methods
  // are found in the linked protobuf descriptors), of health and of
  // reflection are counted under their own name; any other method a client
  // calls (gRPC answers UNIMPLEMENTED) under method "unknown", so that
  // clients cannot grow the label set.
  std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> NewInterceptorFactory(
      const std::vector<std::string>& service_names);

  // ---- Coordinator: the fan-out ----
  // motionsearch_shard_answer_duration_seconds{shard,outcome}: how long shard
  // `shard` took to answer one fan-out call (all its attempts and hedges),
  // with outcome "ok" or the gRPC code in lower case ("unavailable",
  // "deadline_exceeded", ...).
  void RecordShardAnswer(int shard, grpc::StatusCode code, absl::Duration elapsed);
  // The same with outcome "budget_exceeded": the shard was left out of the
  // answer because it had not answered within its per-shard budget.
  void RecordShardOverBudget(int shard, absl::Duration elapsed);
  // motionsearch_partial_answers_total: answers sent without every shard.
  void CountPartialAnswer();
  // motionsearch_hedged_requests_total{shard}: second requests sent to
  // another replica of `shard` because the first was slow.
  void CountHedgedRequest(int shard);
  // motionsearch_replica_serving{shard,address} (1 serving, 0 failing) and,
  // when the state differs from the last one set for that replica,
  // motionsearch_replica_state_changes_total{shard,address,state} with the
  // new state ("serving" or "failing").
  void SetReplicaState(int shard, absl::string_view address, bool serving);
  // Drops a replica that left the topology from the gauge.
  void ForgetReplica(int shard, absl::string_view address);

  // ---- Both servers: admission ----
  // motionsearch_refused_requests_total{reason}: a request refused before
  // any work. `reason` is one of a small fixed set the code chooses, never
  // client input: "cost", "inflight", "queue_full", "unauthenticated",
  // "invalid", "deadline", ... (lower case letters and '_'; anything else is
  // counted as "other").
  void CountRefused(absl::string_view reason);
  // motionsearch_inflight_bytes: memory held by requests in progress, as
  // the admission limit accounts it. Either set it as it changes, or give a
  // source that is asked at every scrape (it must be fast and thread-safe;
  // it replaces any set value). An empty function removes the source.
  void SetInFlightBytes(int64_t bytes);
  void SetInFlightBytesSource(std::function<int64_t()> source);

  // Everything in Prometheus' text format, as /metrics answers (also with
  // process_resident_memory_bytes, read at the call).
  std::string Scrape() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A server process's metrics from its ServeOptions: with
// options.metrics_listen set, served there, the bound port written to
// options.metrics_port_file (if any, atomically) and "metrics on
// http://HOST:PORT/metrics" printed on stdout; without, recorded only. Put
// the result in options.metrics for StartServer and ServeUntilSignal, and
// keep it alive until they return.
absl::StatusOr<std::unique_ptr<ServerMetrics>> StartMetrics(const ServeOptions& options);

}  // namespace motionsearch::rpc

#endif  // MOTIONSEARCH_RPC_METRICS_H_
