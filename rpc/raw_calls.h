// Unary calls taken as raw bytes (the generated WithRawCallbackMethod_*
// methods), so that a request that does not decode gets INVALID_ARGUMENT
// with a message naming the message type and what was wrong, instead of
// gRPC's own INTERNAL with an empty message. Also silences protobuf's
// per-request ERROR line for invalid UTF-8 (it is the request's fault and
// goes back to the caller instead), and a small bounded pool of worker
// threads that callback handlers hand CPU work to.
//
// Thread-safety: ParseRequest, SerializeResponse and WorkerPool are safe to
// use from many threads at once.
#ifndef MOTIONSEARCH_RPC_RAW_CALLS_H_
#define MOTIONSEARCH_RPC_RAW_CALLS_H_

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include <google/protobuf/message.h>
#include <grpcpp/support/byte_buffer.h>

#include "absl/status/status.h"

namespace motionsearch::rpc {

// Installs (once per process) a protobuf log handler that keeps parse
// diagnostics of ParseRequest for its error message and lets other protobuf
// warnings through at most once a second. Called by ParseRequest; call it
// early to cover other parsing too.
void InstallProtobufLogFilter();

// Parses `buffer` into `message`. InvalidArgument "the request is not a
// valid motionsearch.v1.SearchRequest: ..." when it does not decode (the
// reason is protobuf's own when it gives one, e.g. the string field holding
// invalid UTF-8).
absl::Status ParseRequest(const grpc::ByteBuffer& buffer, google::protobuf::Message* message);

// `message` serialized into `buffer`; Internal when it cannot be.
absl::Status SerializeResponse(const google::protobuf::Message& message, grpc::ByteBuffer* buffer);

// A fixed number of threads taking tasks from a bounded queue. TrySubmit
// refuses (returns false) when `max_queued` tasks already wait; Submit
// always queues (for the second half of a call already admitted, which must
// not be dropped). The destructor runs what is queued, then joins.
class WorkerPool {
 public:
  WorkerPool(int threads, int max_queued);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  bool TrySubmit(std::function<void()> task);
  void Submit(std::function<void()> task);
  int threads() const { return static_cast<int>(threads_.size()); }
  int max_queued() const { return max_queued_; }

 private:
  void Run();

  const int max_queued_;
  std::mutex mu_;
  std::condition_variable ready_;
  std::deque<std::function<void()>> queue_;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

// The number of cores, at least 1: the default worker count.
int DefaultWorkerCount();

}  // namespace motionsearch::rpc

#endif  // MOTIONSEARCH_RPC_RAW_CALLS_H_
