#include "common/search/match_defaults.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

TEST(MatchDefaultsTest, SalienceRoundTripsThroughTheFile) {
  testing::TempDir dir;
  for (const bool salience : {false, true}) {
    MatchParams p = BuiltInMatchDefaults();
    p.salience = salience;
    p.min_con_num = 3;
    ASSERT_TRUE(WriteMatchDefaults(dir.path(), p, "test").ok());
    absl::StatusOr<MatchParams> read = ReadMatchDefaults(dir.path());
    ASSERT_TRUE(read.ok()) << read.status();
    EXPECT_EQ(read->salience, salience);
    EXPECT_EQ(read->min_con_num, 3);
  }
}

TEST(MatchDefaultsTest, AMissingSalienceKeyKeepsTheBuiltInOneButWholeModeDropsIt) {
  absl::StatusOr<MatchParams> none = ParseMatchDefaults(R"({"min_con_num": 2})", "f.json");
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_EQ(none->salience, BuiltInMatchDefaults().salience);
  absl::StatusOr<MatchParams> whole = ParseMatchDefaults(R"({"mode": "whole"})", "f.json");
  ASSERT_TRUE(whole.ok()) << whole.status();
  EXPECT_FALSE(whole->salience);
}

TEST(MatchDefaultsTest, BadSalienceIsRefusedNamingTheFile) {
  absl::StatusOr<MatchParams> text = ParseMatchDefaults(R"({"salience": "yes"})", "f.json");
  EXPECT_EQ(text.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(text.status().message(), HasSubstr("f.json: \"salience\" must be true or false"));
  absl::StatusOr<MatchParams> whole = ParseMatchDefaults(R"({"mode": "whole", "salience": true})", "f.json");
  EXPECT_THAT(whole.status().message(), HasSubstr("salience applies to subsequence mode only"));
}

TEST(MatchDefaultsTest, ThePapersReproductionHasNoSalience) {
  EXPECT_FALSE(PaperMatchParams().salience);
  EXPECT_TRUE(ValidateMatchParams(PaperMatchParams()).ok());
  MatchParams p = PaperMatchParams();
  p.salience = true;
  EXPECT_FALSE(ValidateMatchParams(p).ok());
  DropSalienceOutsideSubsequence(/*salience_named=*/false, &p);
  EXPECT_FALSE(p.salience);
}

}  // namespace
}  // namespace motionsearch
