#include "web/server/backend.h"

#include "absl/strings/str_cat.h"
#include "proto/wire.h"

namespace motionsearch::web {

absl::StatusOr<std::unique_ptr<Backend>> Backend::Connect(const rpc::RemoteOptions& remote) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = rpc::ChannelFor(remote);
  if (!channel.ok()) return channel.status();
  return std::unique_ptr<Backend>(new Backend(remote, v1::MotionSearch::NewStub(*channel)));
}

absl::Status Backend::CallStatus(const grpc::Status& status) const {
  const absl::Status st = wire::FromGrpcStatus(status);
  switch (st.code()) {
    case absl::StatusCode::kUnavailable:
    case absl::StatusCode::kDeadlineExceeded:
    case absl::StatusCode::kUnauthenticated:
    case absl::StatusCode::kPermissionDenied:
      // The coordinator's own words would not say which server: the page shows this one.
      return rpc::WithServer(remote_.server, status);
    default:
      return st;
  }
}

absl::StatusOr<v1::SearchResponse> Backend::Search(const v1::SearchRequest& request) const {
  std::unique_ptr<grpc::ClientContext> context = rpc::ContextFor(remote_);
  v1::SearchResponse response;
  if (grpc::Status st = stub_->Search(context.get(), request, &response); !st.ok()) return CallStatus(st);
  return response;
}

absl::StatusOr<v1::ListMotionsResponse> Backend::ListMotions(const v1::ListMotionsRequest& request) const {
  std::unique_ptr<grpc::ClientContext> context = rpc::ContextFor(remote_);
  v1::ListMotionsResponse response;
  if (grpc::Status st = stub_->ListMotions(context.get(), request, &response); !st.ok()) return CallStatus(st);
  return response;
}

absl::StatusOr<v1::ClusterStatus> Backend::GetClusterStatus() const {
  std::unique_ptr<grpc::ClientContext> context = rpc::ContextFor(remote_);
  v1::ClusterStatus response;
  if (grpc::Status st = stub_->GetClusterStatus(context.get(), v1::ClusterStatusRequest(), &response); !st.ok()) {
    return CallStatus(st);
  }
  return response;
}

absl::StatusOr<v1::ExportMotionResponse> Backend::ExportMotion(const v1::ExportMotionRequest& request) const {
  std::unique_ptr<grpc::ClientContext> context = rpc::ContextFor(remote_);
  v1::ExportMotionResponse response;
  if (grpc::Status st = stub_->ExportMotion(context.get(), request, &response); !st.ok()) return CallStatus(st);
  return response;
}

}  // namespace motionsearch::web
