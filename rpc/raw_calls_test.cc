#include "rpc/raw_calls.h"

#include <atomic>
#include <string>
#include <thread>

#include <grpcpp/impl/codegen/proto_utils.h>

#include "absl/synchronization/notification.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "motionsearch/v1/motionsearch.pb.h"

namespace motionsearch::rpc {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

grpc::ByteBuffer Bytes(const std::string& bytes) {
  grpc::Slice slice(bytes);
  return grpc::ByteBuffer(&slice, 1);
}

TEST(ParseRequestTest, AValidRequestRoundTrips) {
  v1::SearchRequest request;
  request.mutable_query()->set_motion_id("walk_01");
  request.set_top_n(7);
  grpc::ByteBuffer buffer;
  ASSERT_TRUE(SerializeResponse(request, &buffer).ok());
  v1::SearchRequest parsed;
  ASSERT_TRUE(ParseRequest(buffer, &parsed).ok());
  EXPECT_EQ(parsed.query().motion_id(), "walk_01");
  EXPECT_EQ(parsed.top_n(), 7);
}

TEST(ParseRequestTest, InvalidUtf8IsInvalidArgumentNamingTheField) {
  v1::SearchRequest parsed;
  absl::Status st = ParseRequest(Bytes(std::string("\x0a\x04\x0a\x02\xff\xfe", 6)), &parsed);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(st.message()), StartsWith("the request is not a valid motionsearch.v1.SearchRequest: "));
  EXPECT_THAT(std::string(st.message()), HasSubstr("motion_id"));
  EXPECT_THAT(std::string(st.message()), HasSubstr("invalid UTF-8"));
}

TEST(ParseRequestTest, TruncatedBytesAreInvalidArgument) {
  v1::ListMotionsRequest parsed;
  absl::Status st = ParseRequest(Bytes(std::string("\x0a\x09\x41", 3)), &parsed);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(st.message()), HasSubstr("motionsearch.v1.ListMotionsRequest: the bytes are not a protobuf encoding"));
}

TEST(WorkerPoolTest, RunsTasksAndRefusesPastItsQueue) {
  WorkerPool pool(1, 2);
  absl::Notification release, started;
  std::atomic<int> ran{0};
  ASSERT_TRUE(pool.TrySubmit([&] {
    started.Notify();
    release.WaitForNotification();
    ++ran;
  }));
  started.WaitForNotification();  // the worker is busy; the queue is empty
  EXPECT_TRUE(pool.TrySubmit([&] { ++ran; }));
  EXPECT_TRUE(pool.TrySubmit([&] { ++ran; }));
  EXPECT_FALSE(pool.TrySubmit([&] { ++ran; }));  // two wait already
  pool.Submit([&] { ++ran; });                   // a continuation is never refused
  release.Notify();
  while (ran.load() < 4) std::this_thread::yield();
  EXPECT_EQ(ran.load(), 4);
}

}  // namespace
}  // namespace motionsearch::rpc
