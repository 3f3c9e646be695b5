#include "rpc/metrics.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <exception>
#include <fstream>
#include <map>
#include <thread>
#include <utility>
#include <vector>

#include <google/protobuf/descriptor.h>
#include <grpcpp/support/server_interceptor.h>
#include <prometheus/collectable.h>
#include <prometheus/counter.h>
#include <prometheus/exposer.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/strip.h"
#include "absl/synchronization/mutex.h"
#include "common/util/files.h"

namespace motionsearch::rpc {
namespace {

// Seconds, from half a millisecond (a cached shard lookup) to the longest
// deadline a caller is likely to give.
const std::vector<double>& LatencyBuckets() {
  static const std::vector<double> buckets = {0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1,
                                              0.25,   0.5,   1,      2.5,   5,    10,   30};
  return buckets;
}

// The canonical names gRPC gives its codes ("OK", "INVALID_ARGUMENT", ...).
absl::string_view CodeName(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK: return "OK";
    case grpc::StatusCode::CANCELLED: return "CANCELLED";
    case grpc::StatusCode::UNKNOWN: return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND: return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED: return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE: return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED: return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL: return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE: return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS: return "DATA_LOSS";
    case grpc::StatusCode::UNAUTHENTICATED: return "UNAUTHENTICATED";
    default: return "UNKNOWN";
  }
}

double Seconds(absl::Duration d) { return absl::ToDoubleSeconds(d); }

// A refusal reason is a label value chosen by the code; anything that does
// not look like one is counted as "other" so that a mistake cannot grow the
// label set without bound.
std::string ReasonLabel(absl::string_view reason) {
  if (reason.empty() || reason.size() > 32) return "other";
  for (char c : reason) {
    if (!(absl::ascii_islower(c) || c == '_')) return "other";
  }
  return std::string(reason);
}

// The process's resident set, from /proc/self/statm (pages); 0 if unreadable.
double ResidentBytes() {
  std::ifstream statm("/proc/self/statm");
  long total_pages = 0;
  long resident_pages = 0;
  if (!(statm >> total_pages >> resident_pages)) return 0;
  return static_cast<double>(resident_pages) * static_cast<double>(sysconf(_SC_PAGESIZE));
}

// Time series of one family, found by their label values without building a
// prometheus::Labels map per call (the family's own Add does, under its lock).
// V is what the caller keeps of a series: a pointer, or a few.
template <typename V>
class SeriesCache {
 public:
  template <typename Make>
  V Get(const std::string& key, Make make) {
    {
      absl::ReaderMutexLock lock(&mu_);
      if (auto it = series_.find(key); it != series_.end()) return it->second;
    }
    absl::MutexLock lock(&mu_);
    auto [it, inserted] = series_.try_emplace(key);
    if (inserted) it->second = make();
    return it->second;
  }

 private:
  absl::Mutex mu_;
  absl::flat_hash_map<std::string, V> series_ ABSL_GUARDED_BY(mu_);
};

std::string Key(absl::string_view a, absl::string_view b) { return absl::StrCat(a, "\x1f", b); }

}  // namespace

struct ServerMetrics::Impl {
  Impl();
  ~Impl() { StopExposer(); }
  void StopExposer();

  std::shared_ptr<prometheus::Registry> registry = std::make_shared<prometheus::Registry>();
  prometheus::Family<prometheus::Counter>& requests;
  prometheus::Family<prometheus::Histogram>& request_seconds;
  prometheus::Family<prometheus::Histogram>& shard_answer_seconds;
  prometheus::Family<prometheus::Counter>& partial_answers;
  prometheus::Family<prometheus::Counter>& hedged_requests;
  prometheus::Family<prometheus::Counter>& refused_requests;
  prometheus::Family<prometheus::Gauge>& inflight_bytes_family;
  prometheus::Family<prometheus::Gauge>& replica_serving;
  prometheus::Family<prometheus::Counter>& replica_state_changes;
  prometheus::Family<prometheus::Gauge>& resident_bytes_family;
  prometheus::Gauge& inflight_bytes;
  prometheus::Gauge& resident_bytes;
  prometheus::Counter& partial_answers_total;

  struct RequestSeries {
    prometheus::Counter* count;
    prometheus::Histogram* seconds;
  };
  SeriesCache<RequestSeries> request_series;
  SeriesCache<prometheus::Histogram*> shard_series;
  SeriesCache<prometheus::Counter*> hedged_series;
  SeriesCache<prometheus::Counter*> refused_series;

  absl::Mutex mu;
  std::function<int64_t()> inflight_source ABSL_GUARDED_BY(mu);
  std::map<std::pair<int, std::string>, bool> replica_states ABSL_GUARDED_BY(mu);

  // What /metrics serves: the registry, after refreshing the gauges that are
  // read at scrape time.
  class Scraped : public prometheus::Collectable {
   public:
    explicit Scraped(Impl* impl) : impl_(impl) {}
    std::vector<prometheus::MetricFamily> Collect() const override {
      impl_->RefreshScrapeTimeGauges();
      return impl_->registry->Collect();
    }

   private:
    Impl* impl_;
  };
  std::shared_ptr<Scraped> scraped = std::make_shared<Scraped>(this);

  void RefreshScrapeTimeGauges() {
    resident_bytes.Set(ResidentBytes());
    std::function<int64_t()> source;
    {
      absl::MutexLock lock(&mu);
      source = inflight_source;
    }
    if (source) inflight_bytes.Set(static_cast<double>(source()));
  }

  // Declared last: destroyed first, so no scrape runs while the rest goes.
  std::unique_ptr<prometheus::Exposer> exposer;
  int port = 0;
  std::string address;
};

ServerMetrics::Impl::Impl()
    : requests(prometheus::BuildCounter()
                   .Name("motionsearch_requests_total")
                   .Help("RPCs this server finished, by full method name and gRPC status code.")
                   .Register(*registry)),
      request_seconds(prometheus::BuildHistogram()
                          .Name("motionsearch_request_duration_seconds")
                          .Help("Time from a call's arrival to its status being sent, by method and gRPC code.")
                          .Register(*registry)),
      shard_answer_seconds(
          prometheus::BuildHistogram()
              .Name("motionsearch_shard_answer_duration_seconds")
              .Help("Coordinator: time a shard took to answer one fan-out call (all attempts and hedges), by shard "
                    "and outcome (ok, a gRPC code in lower case, or budget_exceeded when it was left out).")
              .Register(*registry)),
      partial_answers(prometheus::BuildCounter()
                          .Name("motionsearch_partial_answers_total")
                          .Help("Coordinator: answers sent without every shard's part (flagged partial).")
                          .Register(*registry)),
      hedged_requests(prometheus::BuildCounter()
                          .Name("motionsearch_hedged_requests_total")
                          .Help("Coordinator: second requests sent to another replica of a shard that was slow.")
                          .Register(*registry)),
      refused_requests(prometheus::BuildCounter()
                           .Name("motionsearch_refused_requests_total")
                           .Help("Requests refused before any work, by reason (cost, inflight, queue_full, "
                                 "unauthenticated, invalid, ...).")
                           .Register(*registry)),
      inflight_bytes_family(prometheus::BuildGauge()
                                .Name("motionsearch_inflight_bytes")
                                .Help("Memory held by requests in progress, as the admission limit accounts it.")
                                .Register(*registry)),
      replica_serving(prometheus::BuildGauge()
                          .Name("motionsearch_replica_serving")
                          .Help("Coordinator: 1 while a shard replica serves, 0 while it fails, by shard and address.")
                          .Register(*registry)),
      replica_state_changes(prometheus::BuildCounter()
                                .Name("motionsearch_replica_state_changes_total")
                                .Help("Coordinator: replica state changes, by shard, address and the new state "
                                      "(serving or failing).")
                                .Register(*registry)),
      resident_bytes_family(prometheus::BuildGauge()
                                .Name("process_resident_memory_bytes")
                                .Help("Resident memory of this process, read at each scrape.")
                                .Register(*registry)),
      inflight_bytes(inflight_bytes_family.Add({})),
      resident_bytes(resident_bytes_family.Add({})),
      partial_answers_total(partial_answers.Add({})) {}

namespace {

// Opens and closes a TCP connection to HOST:PORT, or does nothing if HOST is
// not a numeric address; a wildcard host is reached on loopback.
void Poke(const std::string& host, int port) {
  std::string h(absl::StripSuffix(absl::StripPrefix(host, "["), "]"));
  if (h.empty() || h == "0.0.0.0" || h == "localhost") h = "127.0.0.1";
  if (h == "::") h = "::1";
  sockaddr_storage storage{};
  socklen_t length = 0;
  auto* v4 = reinterpret_cast<sockaddr_in*>(&storage);
  auto* v6 = reinterpret_cast<sockaddr_in6*>(&storage);
  if (inet_pton(AF_INET, h.c_str(), &v4->sin_addr) == 1) {
    v4->sin_family = AF_INET;
    v4->sin_port = htons(static_cast<uint16_t>(port));
    length = sizeof(*v4);
  } else if (inet_pton(AF_INET6, h.c_str(), &v6->sin6_addr) == 1) {
    v6->sin6_family = AF_INET6;
    v6->sin6_port = htons(static_cast<uint16_t>(port));
    length = sizeof(*v6);
  } else {
    return;
  }
  const int fd = socket(storage.ss_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return;
  connect(fd, reinterpret_cast<sockaddr*>(&storage), length);
  close(fd);
}

}  // namespace

// civetweb's listener polls with a 2 s timeout and checks for stop only
// between polls, so a plain stop takes up to 2 s (every server exit, every
// test). Connecting to it while it stops wakes it at once.
void ServerMetrics::Impl::StopExposer() {
  if (exposer == nullptr) return;
  const std::string host = address.substr(0, address.rfind(':'));
  std::atomic<bool> stopped{false};
  std::thread waker([&] {
    while (!stopped.load()) {
      Poke(host, port);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  exposer.reset();
  stopped.store(true);
  waker.join();
}

namespace {

// Times one call and records it once: when its status is sent, or, for a
// call that ends without one (the client went away first), as CANCELLED
// when gRPC destroys the interceptor at the call's end.
class MetricsInterceptor : public grpc::experimental::Interceptor {
 public:
  MetricsInterceptor(ServerMetrics* metrics, absl::string_view method)
      : metrics_(metrics), method_(method), start_(std::chrono::steady_clock::now()) {}
  ~MetricsInterceptor() override {
    if (!recorded_) metrics_->RecordRequest(method_, grpc::StatusCode::CANCELLED, Elapsed());
  }

  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (!recorded_ && methods->QueryInterceptionHookPoint(grpc::experimental::InterceptionHookPoints::PRE_SEND_STATUS)) {
      recorded_ = true;
      metrics_->RecordRequest(method_, methods->GetSendStatus().error_code(), Elapsed());
    }
    methods->Proceed();
  }

 private:
  absl::Duration Elapsed() const { return absl::FromChrono(std::chrono::steady_clock::now() - start_); }

  ServerMetrics* metrics_;
  absl::string_view method_;  // in the factory's set (alive as long as the server), or static
  std::chrono::steady_clock::time_point start_;
  bool recorded_ = false;
};

// "pkg.Service/Method" for every method of the services named, as far as the
// linked descriptors know them, plus those of the services gRPC adds.
absl::flat_hash_set<std::string> KnownMethods(const std::vector<std::string>& service_names) {
  absl::flat_hash_set<std::string> known = {"grpc.health.v1.Health/Check", "grpc.health.v1.Health/Watch",
                                            "grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                                            "grpc.reflection.v1.ServerReflection/ServerReflectionInfo"};
  for (const std::string& name : service_names) {
    const google::protobuf::ServiceDescriptor* service =
        google::protobuf::DescriptorPool::generated_pool()->FindServiceByName(name);
    if (service == nullptr) continue;
    for (int i = 0; i < service->method_count(); ++i) known.insert(absl::StrCat(name, "/", service->method(i)->name()));
  }
  return known;
}

class MetricsInterceptorFactory : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  MetricsInterceptorFactory(ServerMetrics* metrics, absl::flat_hash_set<std::string> known)
      : metrics_(metrics), known_(std::move(known)) {}
  grpc::experimental::Interceptor* CreateServerInterceptor(grpc::experimental::ServerRpcInfo* info) override {
    absl::string_view method = info->method() == nullptr ? "" : info->method();
    if (!method.empty() && method.front() == '/') method.remove_prefix(1);
    // The name points into the server's own tables when known; "unknown" is static.
    if (auto it = known_.find(method); it != known_.end()) return new MetricsInterceptor(metrics_, *it);
    return new MetricsInterceptor(metrics_, "unknown");
  }

 private:
  ServerMetrics* metrics_;
  const absl::flat_hash_set<std::string> known_;  // read-only after construction: no lock
};

}  // namespace

ServerMetrics::ServerMetrics() : impl_(std::make_unique<Impl>()) {}
ServerMetrics::~ServerMetrics() = default;

absl::StatusOr<std::unique_ptr<ServerMetrics>> ServerMetrics::Serve(const std::string& listen) {
  auto metrics = std::make_unique<ServerMetrics>();
  Impl& impl = *metrics->impl_;
  try {
    // Two threads: a scrape is rare and quick.
    impl.exposer = std::make_unique<prometheus::Exposer>(listen, 2);
  } catch (const std::exception& e) {
    // Debian's civetweb takes IPv4 addresses only; say so rather than "cannot bind".
    const std::string hint = listen.front() == '[' ? "; metrics take an IPv4 address, e.g. 0.0.0.0:9090" : "";
    return absl::UnavailableError(
        absl::StrCat("--metrics-listen: cannot listen on ", listen, " (", e.what(), ")", hint));
  }
  const std::vector<int> ports = impl.exposer->GetListeningPorts();
  if (ports.size() != 1 || ports[0] <= 0) {
    return absl::UnavailableError(absl::StrCat("--metrics-listen: no port bound for ", listen));
  }
  impl.exposer->RegisterCollectable(impl.scraped);
  impl.port = ports[0];
  impl.address = absl::StrCat(listen.substr(0, listen.rfind(':')), ":", impl.port);
  return metrics;
}

bool ServerMetrics::serving() const { return impl_->exposer != nullptr; }
int ServerMetrics::port() const { return impl_->port; }
const std::string& ServerMetrics::address() const { return impl_->address; }

void ServerMetrics::RecordRequest(absl::string_view method, grpc::StatusCode code, absl::Duration elapsed) {
  const absl::string_view code_name = CodeName(code);
  const Impl::RequestSeries s = impl_->request_series.Get(Key(method, code_name), [&] {
    const prometheus::Labels labels = {{"method", std::string(method)}, {"code", std::string(code_name)}};
    return Impl::RequestSeries{&impl_->requests.Add(labels), &impl_->request_seconds.Add(labels, LatencyBuckets())};
  });
  s.count->Increment();
  s.seconds->Observe(Seconds(elapsed));
}

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> ServerMetrics::NewInterceptorFactory(
    const std::vector<std::string>& service_names) {
  return std::make_unique<MetricsInterceptorFactory>(this, KnownMethods(service_names));
}

namespace {
std::string OutcomeOf(grpc::StatusCode code) { return absl::AsciiStrToLower(std::string(CodeName(code))); }
}  // namespace

void ServerMetrics::RecordShardAnswer(int shard, grpc::StatusCode code, absl::Duration elapsed) {
  const std::string outcome = OutcomeOf(code);
  const std::string shard_label = absl::StrCat(shard);
  impl_->shard_series
      .Get(Key(shard_label, outcome),
           [&] {
             return &impl_->shard_answer_seconds.Add({{"shard", shard_label}, {"outcome", outcome}}, LatencyBuckets());
           })
      ->Observe(Seconds(elapsed));
}

void ServerMetrics::RecordShardOverBudget(int shard, absl::Duration elapsed) {
  const std::string shard_label = absl::StrCat(shard);
  impl_->shard_series
      .Get(Key(shard_label, "budget_exceeded"),
           [&] {
             return &impl_->shard_answer_seconds.Add({{"shard", shard_label}, {"outcome", "budget_exceeded"}},
                                                     LatencyBuckets());
           })
      ->Observe(Seconds(elapsed));
}

void ServerMetrics::CountPartialAnswer() { impl_->partial_answers_total.Increment(); }

void ServerMetrics::CountHedgedRequest(int shard) {
  const std::string shard_label = absl::StrCat(shard);
  impl_->hedged_series
      .Get(shard_label, [&] { return &impl_->hedged_requests.Add({{"shard", shard_label}}); })
      ->Increment();
}

void ServerMetrics::CountRefused(absl::string_view reason) {
  const std::string label = ReasonLabel(reason);
  impl_->refused_series
      .Get(label, [&] { return &impl_->refused_requests.Add({{"reason", label}}); })
      ->Increment();
}

void ServerMetrics::SetInFlightBytes(int64_t bytes) { impl_->inflight_bytes.Set(static_cast<double>(bytes)); }

void ServerMetrics::SetInFlightBytesSource(std::function<int64_t()> source) {
  absl::MutexLock lock(&impl_->mu);
  impl_->inflight_source = std::move(source);
}

void ServerMetrics::SetReplicaState(int shard, absl::string_view address, bool serving) {
  const prometheus::Labels labels = {{"shard", absl::StrCat(shard)}, {"address", std::string(address)}};
  absl::MutexLock lock(&impl_->mu);
  auto [it, first] = impl_->replica_states.try_emplace({shard, std::string(address)}, serving);
  impl_->replica_serving.Add(labels).Set(serving ? 1 : 0);
  if (!first && it->second != serving) {
    prometheus::Labels change = labels;
    change["state"] = serving ? "serving" : "failing";
    impl_->replica_state_changes.Add(change).Increment();
  }
  it->second = serving;
}

void ServerMetrics::ForgetReplica(int shard, absl::string_view address) {
  absl::MutexLock lock(&impl_->mu);
  if (impl_->replica_states.erase({shard, std::string(address)}) == 0) return;
  prometheus::Gauge& gauge = impl_->replica_serving.Add({{"shard", absl::StrCat(shard)}, {"address", std::string(address)}});
  impl_->replica_serving.Remove(&gauge);
}

std::string ServerMetrics::Scrape() const {
  return prometheus::TextSerializer().Serialize(impl_->scraped->Collect());
}

absl::StatusOr<std::unique_ptr<ServerMetrics>> StartMetrics(const ServeOptions& options) {
  if (options.metrics_listen.empty()) return std::make_unique<ServerMetrics>();
  absl::StatusOr<std::unique_ptr<ServerMetrics>> metrics = ServerMetrics::Serve(options.metrics_listen);
  if (!metrics.ok()) return metrics.status();
  if (!options.metrics_port_file.empty()) {
    if (absl::Status st = WriteFileAtomically(options.metrics_port_file, absl::StrCat((*metrics)->port(), "\n"));
        !st.ok()) {
      return st;
    }
  }
  absl::PrintF("metrics on http://%s/metrics\n", (*metrics)->address());
  std::fflush(stdout);
  return metrics;
}

}  // namespace motionsearch::rpc
