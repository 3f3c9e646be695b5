#include "cli/remote.h"

#include <chrono>
#include <filesystem>

#include <grpcpp/client_context.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/support/byte_buffer.h>

#include <condition_variable>
#include <mutex>

#include "absl/strings/ascii.h"
#include "absl/strings/str_split.h"
#include "absl/strings/str_cat.h"
#include "common/body/rig_map.h"
#include "common/import/import.h"
#include "common/util/files.h"
#include "common/import/limits.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "proto/wire.h"
#include "rpc/serve.h"

namespace motionsearch::cli {
namespace {

using rpc::ChannelFor;
using rpc::ContextFor;
using rpc::WithServer;

absl::StatusOr<std::string> ReadMotionFile(const std::string& path) {
  return ReadFileToString(path, ImportLimits().max_file_bytes, "max_file_bytes");
}

absl::Status SourceToWire(const QuerySource& source, v1::MotionSource* out) {
  if (source.stored) {
    out->set_motion_id(source.name);
  } else if (absl::Status st = MotionFileToWire(source.name, out->mutable_file()); !st.ok()) {
    return st;
  }
  wire::FramesToWire(source.range, out);
  return absl::OkStatus();
}

}  // namespace

absl::Status MotionFileToWire(const std::string& path, v1::MotionFile* file) {
  file->set_name(path);
  absl::StatusOr<std::string> content = ReadMotionFile(path);
  if (!content.ok()) return content.status();
  file->set_content(*std::move(content));
  if (absl::AsciiStrToLower(std::filesystem::path(path).extension().string()) == ".amc") {
    absl::StatusOr<std::string> asf_path = FindAsfForAmc(path);
    if (!asf_path.ok()) return asf_path.status();
    absl::StatusOr<std::string> asf = ReadMotionFile(*asf_path);
    if (!asf.ok()) return asf.status();
    file->set_asf_content(*std::move(asf));
  }
  return absl::OkStatus();
}

absl::StatusOr<v1::SearchRequest> SearchRequestFor(const QueryPlan& plan, bool strict) {
  v1::SearchRequest request;
  for (const std::string& path : plan.rig_map_paths) {
    absl::StatusOr<std::string> text = ReadFileToString(path, int64_t{1} << 20);
    if (!text.ok()) return text.status();
    // Parsed here too, so that a bad map is reported against its file.
    if (absl::StatusOr<RigMap> map = ParseRigMap(*text, path); !map.ok()) return map.status();
    request.add_rig_maps(*std::move(text));
  }
  if (plan.single) {
    if (absl::Status st = SourceToWire(*plan.single, request.mutable_query()); !st.ok()) return st;
  }
  for (const auto& [node, source] : plan.parts) {
    v1::QueryPart* part = request.add_parts();
    part->set_node(std::string(NodeName(node)));
    if (absl::Status st = SourceToWire(source, part->mutable_source()); !st.ok()) return st;
  }
  request.set_top_n(plan.options.top_n);
  // The weights as the CLI worked them out (preset, then --weights), all 18.
  wire::WeightsToWire(plan.options.weights, request.mutable_weights());
  // Only the constants the flags set: the coordinator applies its index's defaults to the rest.
  v1::MatchParams* match = request.mutable_match();
  if (plan.match.mode) match->set_mode(wire::ModeToWire(*plan.match.mode));
  if (plan.match.max_tolerance) match->set_max_tolerance(*plan.match.max_tolerance);
  if (plan.match.min_con_num) match->set_min_con_num(*plan.match.min_con_num);
  if (plan.match.alpha) match->set_alpha(*plan.match.alpha);
  if (plan.match.salience) match->set_salience(*plan.match.salience);
  request.set_include_self(plan.include_self);
  request.mutable_exclude_ids()->Assign(plan.options.exclude_ids.begin(), plan.options.exclude_ids.end());
  request.mutable_where()->Assign(plan.options.filter.expressions().begin(), plan.options.filter.expressions().end());
  request.set_no_refine(!plan.options.refine);
  if (plan.mirror) request.set_mirror(*plan.mirror);
  request.set_strict(strict);
  return request;
}

absl::StatusOr<v1::SearchResponse> SearchRemote(const RemoteOptions& remote, const v1::SearchRequest& request) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ChannelFor(remote);
  if (!channel.ok()) return channel.status();
  std::unique_ptr<v1::MotionSearch::Stub> stub = v1::MotionSearch::NewStub(*channel);
  std::unique_ptr<grpc::ClientContext> context = ContextFor(remote);
  v1::SearchResponse response;
  grpc::Status status = stub->Search(context.get(), request, &response);
  if (!status.ok()) return WithServer(remote.server, status);
  return response;
}

absl::StatusOr<v1::ListMotionsResponse> ListRemote(const RemoteOptions& remote, const v1::ListMotionsRequest& request) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ChannelFor(remote);
  if (!channel.ok()) return channel.status();
  std::unique_ptr<v1::MotionSearch::Stub> stub = v1::MotionSearch::NewStub(*channel);
  std::unique_ptr<grpc::ClientContext> context = ContextFor(remote);
  v1::ListMotionsResponse response;
  grpc::Status status = stub->ListMotions(context.get(), request, &response);
  if (!status.ok()) return WithServer(remote.server, status);
  return response;
}

absl::StatusOr<v1::Motion> GetMotionRemote(const RemoteOptions& remote, const std::string& id) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ChannelFor(remote);
  if (!channel.ok()) return channel.status();
  std::unique_ptr<v1::MotionSearch::Stub> stub = v1::MotionSearch::NewStub(*channel);
  std::unique_ptr<grpc::ClientContext> context = ContextFor(remote);
  v1::GetMotionRequest request;
  request.set_id(id);
  v1::Motion response;
  grpc::Status status = stub->GetMotion(context.get(), request, &response);
  if (!status.ok()) return WithServer(remote.server, status);
  return response;
}

absl::StatusOr<v1::ClusterStatus> ClusterStatusRemote(const RemoteOptions& remote) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ChannelFor(remote);
  if (!channel.ok()) return channel.status();
  std::unique_ptr<v1::MotionSearch::Stub> stub = v1::MotionSearch::NewStub(*channel);
  std::unique_ptr<grpc::ClientContext> context = ContextFor(remote);
  v1::ClusterStatus response;
  grpc::Status status = stub->GetClusterStatus(context.get(), v1::ClusterStatusRequest(), &response);
  if (!status.ok()) return WithServer(remote.server, status);
  return response;
}

absl::StatusOr<v1::ExportMotionResponse> ExportRemote(const RemoteOptions& remote,
                                                      const v1::ExportMotionRequest& request) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ChannelFor(remote);
  if (!channel.ok()) return channel.status();
  std::unique_ptr<v1::MotionSearch::Stub> stub = v1::MotionSearch::NewStub(*channel);
  std::unique_ptr<grpc::ClientContext> context = ContextFor(remote);
  v1::ExportMotionResponse response;
  grpc::Status status = stub->ExportMotion(context.get(), request, &response);
  if (!status.ok()) return WithServer(remote.server, status);
  return response;
}

absl::StatusOr<v1::AddMotionsResponse> AddRemote(const RemoteOptions& remote, const v1::AddMotionsRequest& request) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ChannelFor(remote);
  if (!channel.ok()) return channel.status();
  std::unique_ptr<v1::MotionSearch::Stub> stub = v1::MotionSearch::NewStub(*channel);
  std::unique_ptr<grpc::ClientContext> context = ContextFor(remote);
  v1::AddMotionsResponse response;
  grpc::Status status = stub->AddMotions(context.get(), request, &response);
  if (!status.ok()) return WithServer(remote.server, status);
  return response;
}

absl::StatusOr<v1::RemoveMotionsResponse> RemoveRemote(const RemoteOptions& remote,
                                                       const v1::RemoveMotionsRequest& request) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ChannelFor(remote);
  if (!channel.ok()) return channel.status();
  std::unique_ptr<v1::MotionSearch::Stub> stub = v1::MotionSearch::NewStub(*channel);
  std::unique_ptr<grpc::ClientContext> context = ContextFor(remote);
  v1::RemoveMotionsResponse response;
  grpc::Status status = stub->RemoveMotions(context.get(), request, &response);
  if (!status.ok()) return WithServer(remote.server, status);
  return response;
}

absl::StatusOr<v1::ReindexResponse> ReindexRemote(const RemoteOptions& remote) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ChannelFor(remote);
  if (!channel.ok()) return channel.status();
  std::unique_ptr<v1::MotionSearch::Stub> stub = v1::MotionSearch::NewStub(*channel);
  std::unique_ptr<grpc::ClientContext> context = ContextFor(remote);
  v1::ReindexResponse response;
  grpc::Status status = stub->Reindex(context.get(), v1::ReindexRequest(), &response);
  if (!status.ok()) return WithServer(remote.server, status);
  return response;
}

absl::StatusOr<bool> HealthRemote(const RemoteOptions& remote, const std::string& service) {
  if (service.size() > 127) return absl::InvalidArgumentError("the service name is longer than 127 bytes");
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = ChannelFor(remote);
  if (!channel.ok()) return channel.status();
  // grpc.health.v1.HealthCheckRequest {string service = 1;}, encoded by hand:
  // the CLI does not link the health proto for one field.
  const std::string request_bytes =
      service.empty() ? "" : absl::StrCat("\x0a", std::string(1, static_cast<char>(service.size())), service);
  grpc::Slice slice(request_bytes);
  grpc::ByteBuffer request(&slice, 1), response;
  std::unique_ptr<grpc::ClientContext> context = ContextFor(remote);
  grpc::GenericStub stub(*channel);
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
  stub.UnaryCall(context.get(), "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request, &response,
                 [&](grpc::Status s) {
                   std::lock_guard<std::mutex> lock(mu);
                   status = std::move(s);
                   done = true;
                   cv.notify_all();
                 });
  {
    std::unique_lock<std::mutex> lock(mu);
    cv.wait(lock, [&] { return done; });  // the call's deadline bounds the wait
  }
  if (!status.ok()) return WithServer(remote.server, status);
  std::vector<grpc::Slice> slices;
  if (!response.Dump(&slices).ok()) return absl::InternalError("unreadable health answer");
  std::string bytes;
  for (const grpc::Slice& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  // HealthCheckResponse {ServingStatus status = 1;}: SERVING is 1; an empty message is UNKNOWN (0).
  return bytes.size() == 2 && bytes[0] == '\x08' && bytes[1] == '\x01';
}

}  // namespace motionsearch::cli
