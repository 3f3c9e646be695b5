#include "coordinator/topology.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch::coordinator {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

TEST(ParseTopologyTest, ReadsShardsInAnyOrderWithCommentsAndReplicas) {
  absl::StatusOr<Topology> t = ParseTopology(
      "# two shards, the second with two replicas\n"
      "\n"
      "1 10.0.0.2:7000\t10.0.0.3:7000   # pods 1 and 3\n"
      "0 dns:///shard-0.shards:7000\r\n",
      "cluster.topology");
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->num_shards(), 2);
  EXPECT_THAT(t->shards[0], ElementsAre("dns:///shard-0.shards:7000"));
  EXPECT_THAT(t->shards[1], ElementsAre("10.0.0.2:7000", "10.0.0.3:7000"));
  EXPECT_EQ(DescribeTopology(*t), "0: dns:///shard-0.shards:7000; 1: 10.0.0.2:7000, 10.0.0.3:7000");
}

// Each bad input, with the file:line and the expectation its message names.
struct BadCase {
  const char* text;
  const char* message;
};

TEST(ParseTopologyTest, EveryBadInputNamesFileLineAndWhatWasExpected) {
  const BadCase cases[] = {
      {"0 a:1\nx b:2\n", "t.txt:2: expected a shard number from 0 to 4095, found 'x'"},
      {"-1 a:1\n", "t.txt:1: expected a shard number from 0 to 4095, found '-1'"},
      {"5000 a:1\n", "t.txt:1: expected a shard number"},
      {"0 a:1\n# c\n0 b:2\n", "t.txt:3: shard 0 is listed twice (first at line 1)"},
      {"0\n", "t.txt:1: expected 'S ADDR [ADDR ...]', shard 0 has no replica address"},
      {"0 a:1 # only\n1 nocolon\n", "t.txt:2: expected an address HOST:PORT, found 'nocolon'"},
      {"0 a:1\n1 host:\n", "t.txt:2: expected an address HOST:PORT, found 'host:'"},
      {"0 a:1\n1 a:1\n", "t.txt:2: address a:1 is listed twice (first at line 1)"},
      {"0 a:1\n2 c:3\n", "t.txt: shard 1 is missing (shards must be 0 to 2, each listed once)"},
      {"1 a:1\n", "t.txt: shard 0 is missing"},
      {"# nothing\n\n", "t.txt: no shards"},
  };
  for (const BadCase& c : cases) {
    absl::StatusOr<Topology> t = ParseTopology(c.text, "t.txt");
    ASSERT_FALSE(t.ok()) << c.text;
    EXPECT_EQ(t.status().code(), absl::StatusCode::kInvalidArgument) << c.text;
    EXPECT_THAT(t.status().message(), HasSubstr(c.message)) << c.text;
  }
}

TEST(ReadTopologyFileTest, ReadsAFileAndNamesItInErrors) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("good"), "0 127.0.0.1:1\n1 127.0.0.1:2,\n");
  EXPECT_THAT(ReadTopologyFile(dir.File("good")).status().message(),
              HasSubstr(dir.File("good") + ":2: expected an address HOST:PORT, found '127.0.0.1:2,'"));
  testing::WriteFileOrDie(dir.File("good"), "0 127.0.0.1:1\n1 127.0.0.1:2\n");
  absl::StatusOr<Topology> t = ReadTopologyFile(dir.File("good"));
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->num_shards(), 2);
  EXPECT_EQ(ReadTopologyFile(dir.File("absent")).status().code(), absl::StatusCode::kNotFound);
}

TEST(TopologyFromFlagsTest, OneFlagPerShardInOrder) {
  absl::StatusOr<Topology> t = TopologyFromFlags({"a:1", "b:1, b:2", "c:1"});
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->num_shards(), 3);
  EXPECT_THAT(t->shards[1], ElementsAre("b:1", "b:2"));
}

TEST(TopologyFromFlagsTest, BadFlagsSayWhichShard) {
  EXPECT_THAT(TopologyFromFlags({}).status().message(), HasSubstr("no shards"));
  EXPECT_THAT(TopologyFromFlags({"a:1", "b:1,,b:2"}).status().message(),
              HasSubstr("--shard #2 (shard 1): expected an address HOST:PORT, found ''"));
  EXPECT_THAT(TopologyFromFlags({"a:1", "a:1"}).status().message(),
              HasSubstr("--shard #2 (shard 1): address a:1 is listed twice (also for shard 0)"));
}

}  // namespace
}  // namespace motionsearch::coordinator
