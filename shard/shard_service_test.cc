#include "shard/shard_service.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch::shard {
namespace {

using ::testing::HasSubstr;

TEST(ShardFromHostnameTest, PodOrdinalModuloTheShardCount) {
  EXPECT_EQ(*ShardFromHostname("motionsearch-shard-0", 4), 0);
  EXPECT_EQ(*ShardFromHostname("motionsearch-shard-3", 4), 3);
  EXPECT_EQ(*ShardFromHostname("motionsearch-shard-6", 4), 2);  // a replica of shard 2
  EXPECT_EQ(*ShardFromHostname("node17", 1), 0);
}

TEST(ShardFromHostnameTest, ANameWithoutATrailingNumberIsRefused) {
  for (const char* name : {"motionsearch-shard", "", "shard-3a", "pod-99999999999999999999999"}) {
    absl::StatusOr<int> s = ShardFromHostname(name, 4);
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument) << name;
    EXPECT_THAT(s.status().message(), HasSubstr("ending in a number")) << name;
  }
}

TEST(LoadShardFromIndexTest, ANonIndexOrAShardOutOfRangeFailsClearly) {
  testing::TempDir dir;
  EXPECT_EQ(LoadShardFromIndex(dir.path(), 0).status().code(), absl::StatusCode::kNotFound);
  testing::WriteFileOrDie(dir.File("manifest.json"), R"({"library": {"id": "x", "file": "library.msl"},
      "shards": [{"file": "shard-0000-of-0001.mss"}]})");
  absl::StatusOr<LoadedShard> s = LoadShardFromIndex(dir.path(), 3);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.status().message(), HasSubstr("has shards 0 to 0"));
  testing::WriteFileOrDie(dir.File("manifest.json"), "{not json");
  EXPECT_EQ(LoadShardFromIndex(dir.path(), 0).status().code(), absl::StatusCode::kDataLoss);
}

}  // namespace
}  // namespace motionsearch::shard
