#include "shard/shard_service.h"

#include "common/index/generations.h"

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
  Generation g;
  g.number = 1;
  g.library_file = "library.msl";
  g.library_id = std::string(32, '0');
  g.shards.resize(1);
  ASSERT_TRUE(WriteGeneration(dir.path(), g).ok());
  absl::StatusOr<LoadedShard> s = LoadShardFromIndex(dir.path(), 3);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.status().message(), HasSubstr("has shards 0 to 0"));
  testing::WriteFileOrDie(dir.File(GenerationFileName(1)), "not a generation");
  EXPECT_EQ(LoadShardFromIndex(dir.path(), 0).status().code(), absl::StatusCode::kDataLoss);
}

}  // namespace
}  // namespace motionsearch::shard
