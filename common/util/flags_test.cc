#include "common/util/flags.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch::flags {
namespace {

using ::testing::HasSubstr;

const VerbSpec kSpec = {"demo", "X", "Demo.", {{"out", "DIR", "where"}, {"json", "", "json"}, {"map", "M", "maps"}}};

TEST(ArgsTest, ParsesValuesBooleansAndPositionals) {
  absl::StatusOr<Args> a = Args::Parse(kSpec, {"a.bvh", "--out", "d", "--json", "--map=x", "--map", "y", "b.bvh"});
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->Get("out"), "d");
  EXPECT_TRUE(a->Has("json"));
  EXPECT_EQ(a->GetAll("map"), (std::vector<std::string>{"x", "y"}));
  EXPECT_EQ(a->positional(), (std::vector<std::string>{"a.bvh", "b.bvh"}));
  EXPECT_FALSE(a->Get("nothing").has_value());
}

TEST(ArgsTest, DoubleDashEndsFlags) {
  absl::StatusOr<Args> a = Args::Parse(kSpec, {"--", "--json"});
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->positional(), (std::vector<std::string>{"--json"}));
}

TEST(ArgsTest, Errors) {
  EXPECT_THAT(Args::Parse(kSpec, {"--bogus"}).status().message(), HasSubstr("unknown flag --bogus"));
  EXPECT_THAT(Args::Parse(kSpec, {"--out"}).status().message(), HasSubstr("--out needs a value (DIR)"));
  EXPECT_THAT(Args::Parse(kSpec, {"--json=1"}).status().message(), HasSubstr("--json takes no value"));
}

TEST(ArgsTest, HelpListsFlags) {
  absl::StatusOr<Args> a = Args::Parse(kSpec, {"--help"});
  ASSERT_TRUE(a.ok());
  EXPECT_TRUE(a->help());
  EXPECT_THAT(HelpText(kSpec), HasSubstr("--out DIR"));
}

TEST(FailureTest, NamesTheProgramAndGivesTheCodeBack) {
  constexpr Failure fail{"demo-server"};
  testing::internal::CaptureStderr();
  const int usage = fail("--x is required", 2);
  const int other = fail("disk full");
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "demo-server: --x is required\ndemo-server: disk full\n");
  EXPECT_EQ(usage, 2);
  EXPECT_EQ(other, 1);
}

}  // namespace
}  // namespace motionsearch::flags
