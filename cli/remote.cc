#include "cli/remote.h"

#include <chrono>
#include <filesystem>

#include <grpcpp/client_context.h>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/body/rig_map.h"
#include "common/import/import.h"
#include "common/import/limits.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "proto/wire.h"
#include "rpc/serve.h"

namespace motionsearch::cli {
namespace {

absl::StatusOr<std::string> ReadMotionFile(const std::string& path) {
  return ReadFileToString(path, ImportLimits().max_file_bytes, "max_file_bytes");
}

absl::Status SourceToWire(const QuerySource& source, v1::MotionSource* out) {
  if (source.stored) {
    out->set_motion_id(source.name);
  } else {
    v1::MotionFile* file = out->mutable_file();
    file->set_name(source.name);
    absl::StatusOr<std::string> content = ReadMotionFile(source.name);
    if (!content.ok()) return content.status();
    file->set_content(*std::move(content));
    if (absl::AsciiStrToLower(std::filesystem::path(source.name).extension().string()) == ".amc") {
      absl::StatusOr<std::string> asf_path = FindAsfForAmc(source.name);
      if (!asf_path.ok()) return asf_path.status();
      absl::StatusOr<std::string> asf = ReadMotionFile(*asf_path);
      if (!asf.ok()) return asf.status();
      file->set_asf_content(*std::move(asf));
    }
  }
  wire::FramesToWire(source.range, out);
  return absl::OkStatus();
}

std::unique_ptr<grpc::ClientContext> ContextWithDeadline(int deadline_ms) {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(deadline_ms));
  return context;
}

absl::Status WithServer(const std::string& server, const grpc::Status& status) {
  const absl::Status st = wire::FromGrpcStatus(status);
  return absl::Status(st.code(), absl::StrCat(server, ": ", absl::StatusCodeToString(st.code()), ": ", st.message()));
}

}  // namespace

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
  request.set_no_refine(!plan.options.refine);
  request.set_strict(strict);
  return request;
}

absl::StatusOr<v1::SearchResponse> SearchRemote(const RemoteOptions& remote, const v1::SearchRequest& request) {
  std::unique_ptr<v1::MotionSearch::Stub> stub = v1::MotionSearch::NewStub(rpc::MakeChannel(remote.server));
  std::unique_ptr<grpc::ClientContext> context = ContextWithDeadline(remote.deadline_ms);
  v1::SearchResponse response;
  grpc::Status status = stub->Search(context.get(), request, &response);
  if (!status.ok()) return WithServer(remote.server, status);
  return response;
}

absl::StatusOr<v1::ClusterStatus> ClusterStatusRemote(const RemoteOptions& remote) {
  std::unique_ptr<v1::MotionSearch::Stub> stub = v1::MotionSearch::NewStub(rpc::MakeChannel(remote.server));
  std::unique_ptr<grpc::ClientContext> context = ContextWithDeadline(remote.deadline_ms);
  v1::ClusterStatus response;
  grpc::Status status = stub->GetClusterStatus(context.get(), v1::ClusterStatusRequest(), &response);
  if (!status.ok()) return WithServer(remote.server, status);
  return response;
}

}  // namespace motionsearch::cli
