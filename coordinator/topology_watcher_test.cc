#include "coordinator/topology_watcher.h"

#include <filesystem>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch::coordinator {
namespace {

TEST(TopologyWatcherTest, AppliesChangesAndSkipsBadOrUnchangedFiles) {
  testing::TempDir dir;
  const std::string path = dir.File("cluster.topology");
  const std::string first = "0 a:1\n1 b:1\n";
  testing::WriteFileOrDie(path, first);
  std::vector<Topology> applied;
  absl::Status answer = absl::OkStatus();
  TopologyWatcher watcher(path, first, std::chrono::milliseconds(1000), [&](const Topology& t) {
    applied.push_back(t);
    return answer;
  });
  watcher.CheckOnce();
  EXPECT_TRUE(applied.empty());  // unchanged

  testing::WriteFileOrDie(path, "0 a:1\n1 c:1 d:1\n");
  watcher.CheckOnce();
  ASSERT_EQ(applied.size(), 1u);
  EXPECT_THAT(applied[0].shards[1], ::testing::ElementsAre("c:1", "d:1"));
  watcher.CheckOnce();
  EXPECT_EQ(applied.size(), 1u);  // once per change

  testing::WriteFileOrDie(path, "0 a:1\n1 nonsense\n");
  watcher.CheckOnce();
  EXPECT_EQ(applied.size(), 1u);  // does not parse: never offered

  std::filesystem::remove(path);
  watcher.CheckOnce();
  EXPECT_EQ(applied.size(), 1u);  // missing for a moment: not a change

  answer = absl::FailedPreconditionError("refused");
  testing::WriteFileOrDie(path, "0 a:1\n");
  watcher.CheckOnce();
  EXPECT_EQ(applied.size(), 2u);  // offered, refused by the service
}

}  // namespace
}  // namespace motionsearch::coordinator
