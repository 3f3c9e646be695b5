#include "rpc/raw_calls.h"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>

#include <google/protobuf/stubs/logging.h>
#include <grpcpp/impl/codegen/proto_utils.h>
#include <grpcpp/support/proto_buffer_reader.h>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace motionsearch::rpc {
namespace {

// While a thread parses a request, protobuf's diagnostics go here instead
// of the log: they are the caller's error message.
thread_local std::string* parse_diagnostics = nullptr;

std::atomic<int64_t> last_logged_ms{0};

int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void FilterProtobufLog(google::protobuf::LogLevel level, const char* filename, int line, const std::string& message) {
  if (parse_diagnostics != nullptr && level < google::protobuf::LOGLEVEL_FATAL) {
    if (parse_diagnostics->empty()) *parse_diagnostics = message;
    return;
  }
  // Anything else (not during a request's parse): at most one line a second,
  // so that no stream of bad input floods the log.
  const int64_t now = NowMs();
  int64_t last = last_logged_ms.load(std::memory_order_relaxed);
  if (level < google::protobuf::LOGLEVEL_FATAL &&
      (now - last < 1000 || !last_logged_ms.compare_exchange_strong(last, now))) {
    return;
  }
  absl::FPrintF(stderr, "[libprotobuf %s:%d] %s\n", filename, line, message);
}

// At most this much of protobuf's diagnostic goes into an error message.
constexpr size_t kMaxDiagnosticBytes = 200;

}  // namespace

void InstallProtobufLogFilter() {
  static std::once_flag once;
  std::call_once(once, [] { google::protobuf::SetLogHandler(&FilterProtobufLog); });
}

absl::Status ParseRequest(const grpc::ByteBuffer& buffer, google::protobuf::Message* message) {
  InstallProtobufLogFilter();
  // ProtoBufferReader reads the slices in place; it needs a mutable buffer
  // only to take a reference to them.
  grpc::ByteBuffer copy(buffer);
  std::string diagnostics;
  bool parsed = false;
  {
    grpc::ProtoBufferReader reader(&copy);
    if (reader.status().ok()) {
      parse_diagnostics = &diagnostics;
      parsed = message->ParseFromZeroCopyStream(&reader);
      parse_diagnostics = nullptr;
    }
  }
  if (parsed) return absl::OkStatus();
  diagnostics = std::string(absl::StripAsciiWhitespace(diagnostics));
  if (diagnostics.size() > kMaxDiagnosticBytes) diagnostics = absl::StrCat(diagnostics.substr(0, kMaxDiagnosticBytes), "...");
  if (diagnostics.empty()) diagnostics = "the bytes are not a protobuf encoding of it (truncated or malformed)";
  return absl::InvalidArgumentError(
      absl::StrCat("the request is not a valid ", message->GetDescriptor()->full_name(), ": ", diagnostics));
}

absl::Status SerializeResponse(const google::protobuf::Message& message, grpc::ByteBuffer* buffer) {
  bool own = false;
  grpc::Status st = grpc::GenericSerialize<grpc::ProtoBufferWriter, google::protobuf::Message>(message, buffer, &own);
  if (st.ok()) return absl::OkStatus();
  return absl::InternalError(absl::StrCat("cannot serialize the ", message.GetDescriptor()->full_name(), ": ",
                                          st.error_message()));
}

WorkerPool::WorkerPool(int threads, int max_queued) : max_queued_(max_queued) {
  for (int i = 0; i < std::max(1, threads); ++i) threads_.emplace_back([this] { Run(); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  ready_.notify_all();
  for (std::thread& t : threads_) t.join();
}

bool WorkerPool::TrySubmit(std::function<void()> task) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (static_cast<int>(queue_.size()) >= max_queued_) return false;
    queue_.push_back(std::move(task));
  }
  ready_.notify_one();
  return true;
}

void WorkerPool::Submit(std::function<void()> task) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    queue_.push_back(std::move(task));
  }
  ready_.notify_one();
}

void WorkerPool::Run() {
  while (true) {
    std::function<void()> task;
    {
      std::unique_lock<std::mutex> lock(mu_);
      ready_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping, and nothing left
      task = std::move(queue_.front());
      queue_.pop_front();
    }
    task();
  }
}

int DefaultWorkerCount() { return std::max(1u, std::thread::hardware_concurrency()); }

}  // namespace motionsearch::rpc
