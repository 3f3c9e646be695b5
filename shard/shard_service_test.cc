#include "shard/shard_service.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "common/import/bvh_writer.h"
#include "common/index/index_writer.h"
#include "common/index/shard_index.h"
#include "tests/support/test_support.h"
#include "tools/synth/synthetic_takes.h"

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

// A 2-shard living index of a few synthetic takes (docs/repository.md).
std::string BuildTwoShardIndex(const testing::TempDir& dir) {
  synth::SetOptions set;
  set.out_dir = dir.File("takes");
  set.per_class = 1;
  set.fps = 60;
  set.classes = {"walk", "kick", "wave"};
  absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(set, dir.File("index"), 2);
  EXPECT_TRUE(files.ok()) << files.status();
  return dir.File("index");
}

TEST(LoadShardFromIndexTest, ANonIndexOrAShardOutOfRangeFailsClearly) {
  testing::TempDir dir;
  EXPECT_EQ(LoadShardFromIndex(dir.path(), 0).status().code(), absl::StatusCode::kNotFound);
  const std::string index = BuildTwoShardIndex(dir);
  EXPECT_TRUE(LoadShardFromIndex(index, 1).ok());
  absl::StatusOr<LoadedShard> s = LoadShardFromIndex(index, 3);
  EXPECT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("has shards 0 to 1"));
}

// Every answer comes from one snapshot and names its generation; a refresh
// moves the service to the next generation without a restart.
TEST(ShardServiceTest, AnswersNameTheGenerationOfTheSnapshotTheyCameFrom) {
  testing::TempDir dir;
  const std::string index = BuildTwoShardIndex(dir);
  absl::StatusOr<std::unique_ptr<LiveIndex>> live = LiveIndex::Open(index, 0);
  ASSERT_TRUE(live.ok()) << live.status();
  ShardService service(live->get());
  grpc::ServerContext context;
  v1::ShardInfo before;
  ASSERT_TRUE(service.DoGetInfo(&context, nullptr, &before).ok());
  EXPECT_EQ(before.shard(), 0);
  EXPECT_EQ(before.num_shards(), 2);

  // Adds to shard 0 and to shard 1 through the writer, then a refresh.
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  std::vector<NewTake> takes;
  for (const char* id : {"added_a", "added_b", "added_c", "added_d"}) {
    absl::StatusOr<synth::TakeParams> params = synth::SampleTakeParams("jump", takes.size() + 7, 60);
    ASSERT_TRUE(params.ok());
    absl::StatusOr<Motion> take = synth::GenerateTake(*params);
    ASSERT_TRUE(take.ok());
    takes.push_back({id, std::string(id) + ".bvh", WriteBvh(*take), ""});
  }
  int to_shard0 = 0;
  for (const NewTake& t : takes) to_shard0 += ShardOf(t.id, 2) == 0;
  absl::StatusOr<CommitResult> commit = (*writer)->Add(std::move(takes));
  ASSERT_TRUE(commit.ok()) << commit.status();

  v1::ShardInfo unchanged;  // until the refresh, the old snapshot serves
  ASSERT_TRUE(service.DoGetInfo(&context, nullptr, &unchanged).ok());
  EXPECT_EQ(unchanged.generation(), before.generation());
  EXPECT_EQ(unchanged.num_motions(), before.num_motions());
  absl::StatusOr<bool> changed = (*live)->Refresh();
  ASSERT_TRUE(changed.ok()) << changed.status();
  EXPECT_TRUE(*changed);
  v1::ShardInfo after;
  ASSERT_TRUE(service.DoGetInfo(&context, nullptr, &after).ok());
  EXPECT_EQ(after.generation(), commit->generation);
  EXPECT_EQ(after.num_motions(), before.num_motions() + to_shard0);

  // A list and a get answer from the new generation; another library is refused, naming both.
  v1::ShardListMotionsRequest list;
  list.set_library_id(after.library_id());
  list.set_limit(100);
  v1::ShardListMotionsResponse listed;
  ASSERT_TRUE(service.DoListMotions(&context, &list, &listed).ok());
  EXPECT_EQ(listed.motions_size(), after.num_motions());
  list.set_library_id("another-library");
  grpc::Status refused = service.DoListMotions(&context, &list, &listed);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(refused.error_message(), HasSubstr("another-library"));
  EXPECT_THAT(refused.error_message(), HasSubstr(after.library_id()));
}

}  // namespace
}  // namespace motionsearch::shard
