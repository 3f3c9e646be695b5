#include "bench/bench_client.h"

#include <algorithm>
#include <cmath>

#include <grpcpp/client_context.h>
#include <grpcpp/create_channel.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/support/channel_arguments.h>

#include "absl/strings/str_format.h"

namespace motionsearch::bench {

BenchClient::BenchClient(const std::string& address) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetMaxSendMessageSize(64 << 20);
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  stub_ = v1::MotionSearch::NewStub(grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args));
}

bool BenchClient::Search(const v1::SearchRequest& request, const char* program, v1::SearchResponse* response) const {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  v1::SearchResponse local;
  if (response == nullptr) response = &local;
  const grpc::Status st = stub_->Search(&context, request, response);
  if (!st.ok()) absl::FPrintF(stderr, "%s: Search failed: %s\n", program, st.error_message());
  return st.ok() && !response->partial();
}

double Millis(std::chrono::steady_clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

double Percentile(std::vector<double> samples, double p) {
  if (samples.empty()) return 0;
  std::sort(samples.begin(), samples.end());
  const size_t rank = static_cast<size_t>(std::ceil(p / 100.0 * static_cast<double>(samples.size())));
  return samples[std::clamp<size_t>(rank, 1, samples.size()) - 1];
}

}  // namespace motionsearch::bench
