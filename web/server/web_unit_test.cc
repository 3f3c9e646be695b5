// The web server's pure parts: the upload store's bounds, query-string
// parsing, the HTTP status of each gRPC code, static files' types.
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "web/server/api_json.h"
#include "web/server/routes.h"
#include "web/server/uploads.h"

namespace motionsearch::web {
namespace {

using ::testing::HasSubstr;

Upload Sized(const std::string& name, size_t bytes) {
  Upload u;
  u.name = name;
  u.content = std::string(bytes, 'x');
  return u;
}

TEST(UploadStoreTest, KeepsTheMostRecentUploadsAndDropsTheOldest) {
  UploadStore store(/*max_uploads=*/3, /*max_bytes=*/1000);
  const std::string first = store.Add(Sized("a.bvh", 10))->id;
  EXPECT_EQ(first, "u1");
  EXPECT_EQ(store.Add(Sized("b.bvh", 10))->id, "u2");
  EXPECT_EQ(store.Add(Sized("c.bvh", 10))->id, "u3");
  ASSERT_NE(store.Find("u1"), nullptr);
  EXPECT_EQ(store.Find("u1")->name, "a.bvh");
  store.Add(Sized("d.bvh", 10));
  EXPECT_EQ(store.Find("u1"), nullptr) << "the fourth upload drops the first";
  EXPECT_NE(store.Find("u2"), nullptr);
  EXPECT_NE(store.Find("u4"), nullptr);
  EXPECT_EQ(store.Find("u99"), nullptr);
  EXPECT_EQ(store.Find(""), nullptr);
}

TEST(UploadStoreTest, BytesBoundDropsTheOldestButKeepsTheNewest) {
  UploadStore store(/*max_uploads=*/16, /*max_bytes=*/100);
  store.Add(Sized("a.bvh", 40));
  store.Add(Sized("b.bvh", 40));
  store.Add(Sized("c.bvh", 40));  // 120 bytes: a goes
  EXPECT_EQ(store.Find("u1"), nullptr);
  EXPECT_NE(store.Find("u2"), nullptr);
  EXPECT_NE(store.Find("u3"), nullptr);
  store.Add(Sized("huge.bvh", 500));  // over the bound alone: kept, every other goes
  EXPECT_EQ(store.Find("u2"), nullptr);
  EXPECT_EQ(store.Find("u3"), nullptr);
  ASSERT_NE(store.Find("u4"), nullptr);
  EXPECT_EQ(store.Find("u4")->bytes(), 500);
}

TEST(UploadStoreTest, DefaultsAreSixteenUploadsAnd256Mb) {
  UploadStore store;
  for (int i = 0; i < 17; ++i) store.Add(Sized("a.bvh", 1));
  EXPECT_EQ(store.Find("u1"), nullptr);
  EXPECT_NE(store.Find("u2"), nullptr);
  EXPECT_EQ(UploadStore::kDefaultMaxBytes, int64_t{256} << 20);
}

TEST(FramesParamTest, TakesEitherSideLeftOut) {
  absl::StatusOr<v1::FrameRange> r = ParseFramesParam("frames", "10:40");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->begin(), 10);
  EXPECT_EQ(r->end(), 40);
  r = ParseFramesParam("frames", "10:");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->begin(), 10);
  EXPECT_EQ(r->end(), 0) << "0: to the end";
  r = ParseFramesParam("frames", ":7");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->begin(), 0);
  EXPECT_EQ(r->end(), 7);
  r = ParseFramesParam("frames", ":");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->begin(), 0);
  EXPECT_EQ(r->end(), 0);
}

TEST(FramesParamTest, RefusesAnythingElse) {
  for (const char* bad : {"", "10", "a:b", "-1:5", "+1:5", "5:5", "9:3", "1:2:3", "1.5:3", "99999999999:"}) {
    absl::StatusOr<v1::FrameRange> r = ParseFramesParam("frames", bad);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_THAT(r.status().message(), HasSubstr("frames: expected")) << bad;
  }
}

TEST(BoolParamTest, OneTrueZeroFalseOrAbsent) {
  EXPECT_FALSE(*ParseBoolParam("mirror", std::nullopt));
  EXPECT_TRUE(*ParseBoolParam("mirror", "1"));
  EXPECT_TRUE(*ParseBoolParam("mirror", "true"));
  EXPECT_FALSE(*ParseBoolParam("mirror", "0"));
  EXPECT_FALSE(*ParseBoolParam("mirror", "false"));
  EXPECT_EQ(ParseBoolParam("mirror", "yes").status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(HttpStatusTest, FollowsDocsWebTable) {
  EXPECT_EQ(HttpStatusFor(absl::StatusCode::kInvalidArgument), 400);
  EXPECT_EQ(HttpStatusFor(absl::StatusCode::kNotFound), 404);
  EXPECT_EQ(HttpStatusFor(absl::StatusCode::kFailedPrecondition), 409);
  EXPECT_EQ(HttpStatusFor(absl::StatusCode::kResourceExhausted), 429);
  EXPECT_EQ(HttpStatusFor(absl::StatusCode::kUnauthenticated), 502);
  EXPECT_EQ(HttpStatusFor(absl::StatusCode::kPermissionDenied), 502);
  EXPECT_EQ(HttpStatusFor(absl::StatusCode::kUnavailable), 503);
  EXPECT_EQ(HttpStatusFor(absl::StatusCode::kDeadlineExceeded), 504);
  EXPECT_EQ(HttpStatusFor(absl::StatusCode::kInternal), 500);
  EXPECT_EQ(HttpStatusFor(absl::StatusCode::kUnimplemented), 500);
  EXPECT_EQ(ErrorJson(absl::NotFoundError("no motion 'x'")).dump(),
            R"({"error":{"message":"no motion 'x'","status":"NOT_FOUND"}})");
}

TEST(ContentTypeTest, ModulesAreJavascript) {
  EXPECT_EQ(ContentTypeFor("/s/index.html"), "text/html; charset=utf-8");
  EXPECT_EQ(ContentTypeFor("/s/vendor/three.module.js"), "text/javascript; charset=utf-8");
  EXPECT_EQ(ContentTypeFor("/s/app.MJS"), "text/javascript; charset=utf-8");
  EXPECT_EQ(ContentTypeFor("/s/style.css"), "text/css; charset=utf-8");
  EXPECT_EQ(ContentTypeFor("/s/x.json"), "application/json");
  EXPECT_EQ(ContentTypeFor("/s/LICENSE"), "application/octet-stream");
}

}  // namespace
}  // namespace motionsearch::web
