#include "common/search/filter.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

MotionInfo Kick() {
  MotionInfo info;
  info.id = "135_07";
  info.source_path = "/data/cmu/135_07.bvh";
  info.fps = 120;
  info.num_frames = 480;  // 4 s
  info.metadata.description = "Martial Arts Kicks";
  info.metadata.category = "kick";
  info.metadata.performer = "135";
  info.metadata.tags = {"martial_arts", "left"};
  info.metadata.attributes = {{"trial", "7"}, {"studio", "B"}};
  return info;
}

bool Match(std::vector<std::string> where, const MotionInfo& info = Kick()) {
  absl::StatusOr<MotionFilter> f = ParseFilter(where);
  EXPECT_TRUE(f.ok()) << f.status();
  return f.ok() && f->Matches(info);
}

absl::Status Error(const std::string& expression) { return ParseFilter({expression}).status(); }

TEST(FilterTest, EmptyMatchesEverything) {
  absl::StatusOr<MotionFilter> f = ParseFilter({});
  ASSERT_TRUE(f.ok());
  EXPECT_TRUE(f->empty());
  EXPECT_TRUE(f->Matches(Kick()));
  EXPECT_TRUE(f->Matches(MotionInfo()));
}

TEST(FilterTest, EqualityAndSets) {
  EXPECT_TRUE(Match({"category=kick"}));
  EXPECT_FALSE(Match({"category=Kick"}));  // exact text
  EXPECT_TRUE(Match({"category=walk,kick,run"}));
  EXPECT_FALSE(Match({"category=walk,run"}));
  EXPECT_TRUE(Match({"id=135_07"}));
  EXPECT_TRUE(Match({"source=/data/cmu/135_07.bvh"}));
  EXPECT_TRUE(Match({"performer=135"}));
  EXPECT_TRUE(Match({"performer=135.0"}));  // both numbers: compared as numbers
  EXPECT_TRUE(Match({"description=Martial Arts Kicks"}));
  EXPECT_TRUE(Match({"category!=walk"}));
  EXPECT_FALSE(Match({"category!=kick"}));
  EXPECT_FALSE(Match({"category!=walk,kick"}));
  EXPECT_TRUE(Match({"fps=120"}));
  EXPECT_TRUE(Match({"fps=30,120"}));
  EXPECT_FALSE(Match({"fps!=120"}));
  EXPECT_TRUE(Match({"frames=480"}));
  EXPECT_TRUE(Match({"duration=4"}));
  // Sets mixing numbers and text: each value compares the way it parses.
  EXPECT_TRUE(Match({"category=5,kick"}));
  EXPECT_TRUE(Match({"performer=kick,135.0"}));
  EXPECT_FALSE(Match({"performer!=kick,135.0"}));
}

TEST(FilterTest, NumericComparisons) {
  EXPECT_TRUE(Match({"duration<5"}));
  EXPECT_FALSE(Match({"duration<4"}));
  EXPECT_TRUE(Match({"duration<=4"}));
  EXPECT_TRUE(Match({"duration>3.5"}));
  EXPECT_FALSE(Match({"duration>4"}));
  EXPECT_TRUE(Match({"duration>=4"}));
  EXPECT_TRUE(Match({"frames>479"}));
  EXPECT_FALSE(Match({"fps<120"}));
  // Text fields and attributes as numbers when both sides are.
  EXPECT_TRUE(Match({"performer<200"}));
  EXPECT_FALSE(Match({"performer>200"}));
  EXPECT_TRUE(Match({"trial<10"}));   // "7" < 10 as numbers, though "7" > "10" as text
  EXPECT_FALSE(Match({"studio<10"}));  // "B" is no number: the comparison cannot hold
}

TEST(FilterTest, ContainsIsCaseInsensitive) {
  EXPECT_TRUE(Match({"description~kick"}));
  EXPECT_TRUE(Match({"description~ARTS K"}));
  EXPECT_FALSE(Match({"description~punch"}));
  EXPECT_TRUE(Match({"source~CMU/"}));
  EXPECT_TRUE(Match({"studio~b"}));
  EXPECT_TRUE(Match({"tag~MARTIAL"}));
}

TEST(FilterTest, TagsMatchIfAnyTagDoes) {
  EXPECT_TRUE(Match({"tag=left"}));
  EXPECT_TRUE(Match({"tag=right,martial_arts"}));
  EXPECT_FALSE(Match({"tag=right"}));
  EXPECT_TRUE(Match({"tag!=right"}));
  EXPECT_FALSE(Match({"tag!=left"}));  // some tag equals it
  MotionInfo untagged = Kick();
  untagged.metadata.tags.clear();
  EXPECT_FALSE(Match({"tag=left"}, untagged));
  EXPECT_TRUE(Match({"tag!=left"}, untagged));
}

TEST(FilterTest, AttributesAndMissingFields) {
  EXPECT_TRUE(Match({"studio=B"}));
  EXPECT_TRUE(Match({"trial=07"}));  // as numbers
  EXPECT_FALSE(Match({"session=1"}));
  EXPECT_TRUE(Match({"session!=1"}));  // a missing value equals nothing
  EXPECT_FALSE(Match({"session<1"}));
  EXPECT_FALSE(Match({"session~1"}));
  MotionInfo bare = Kick();
  bare.metadata = {};
  EXPECT_FALSE(Match({"category=kick"}, bare));
  EXPECT_TRUE(Match({"category="}, bare));  // the empty category
  EXPECT_TRUE(Match({"category!=kick"}, bare));
  // A take of unknown rate has duration 0.
  MotionInfo no_rate = Kick();
  no_rate.fps = 0;
  EXPECT_EQ(no_rate.duration_seconds(), 0);
  EXPECT_TRUE(Match({"duration<1"}, no_rate));
}

TEST(FilterTest, AllExpressionsMustHold) {
  EXPECT_TRUE(Match({"category=kick", "performer=135", "duration<5"}));
  EXPECT_FALSE(Match({"category=kick", "performer=135", "duration<3"}));
  absl::StatusOr<MotionFilter> f = ParseFilter({"category=kick", "duration<5"});
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->expressions(), (std::vector<std::string>{"category=kick", "duration<5"}));
}

TEST(FilterTest, ErrorsNameTheExpressionAndWhatWasExpected) {
  absl::Status st = Error("category");
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(st.message(), HasSubstr("filter 'category': expected FIELD OP VALUE"));
  EXPECT_THAT(Error("").message(), HasSubstr("expected FIELD OP VALUE"));
  EXPECT_THAT(Error("=kick").message(), HasSubstr("no field name before '='"));
  EXPECT_THAT(Error("cat egory=kick").message(), HasSubstr("' ' after the field name 'cat'"));
  EXPECT_THAT(Error("category:kick").message(), HasSubstr("':' after the field name 'category'"));
  EXPECT_THAT(Error("duration<five").message(), HasSubstr("filter 'duration<five': expected a number after '<', found 'five'"));
  EXPECT_THAT(Error("duration<=").message(), HasSubstr("expected a number after '<=', found ''"));
  EXPECT_THAT(Error("frames>1e999").message(), HasSubstr("expected a number after '>'"));
  EXPECT_THAT(Error("fps>=nan").message(), HasSubstr("expected a number after '>='"));
  EXPECT_THAT(Error("fps~12").message(), HasSubstr("'~' needs a text field, but fps is a number"));
  EXPECT_THAT(Error("fps=fast").message(), HasSubstr("fps is a number: expected numbers after '=', found 'fast'"));
  EXPECT_THAT(Error("frames!=1,x").message(), HasSubstr("found 'x'"));
  EXPECT_THAT(Error("description~").message(), HasSubstr("expected text to look for after '~'"));
  EXPECT_THAT(Error("x=" + std::string(kMaxFilterExpressionBytes, 'a')).message(), HasSubstr("more than the limit"));
  std::vector<std::string> many(kMaxFilterExpressions + 1, "fps>1");
  EXPECT_THAT(ParseFilter(many).status().message(), HasSubstr("65 filter expressions, more than the limit of 64"));
}

TEST(MetadataTest, ValidateBounds) {
  MotionMetadata m;
  EXPECT_TRUE(ValidateMetadata(m).ok());
  m.description = std::string(kMaxMetadataString, 'd');
  EXPECT_TRUE(ValidateMetadata(m).ok());
  m.description.push_back('d');
  EXPECT_THAT(ValidateMetadata(m).message(), HasSubstr("description is 4097 bytes, more than the limit of 4096"));
  m = {};
  m.tags.assign(kMaxMetadataTags + 1, "t");
  EXPECT_THAT(ValidateMetadata(m).message(), HasSubstr("65 tags, more than the limit of 64"));
  m = {};
  m.tags = {""};
  EXPECT_THAT(ValidateMetadata(m).message(), HasSubstr("an empty tag"));
  m = {};
  for (int i = 0; i <= static_cast<int>(kMaxMetadataAttributes); ++i) m.attributes["k" + std::to_string(i)] = "v";
  EXPECT_THAT(ValidateMetadata(m).message(), HasSubstr("257 attributes, more than the limit of 256"));
  for (const std::string& bad : std::vector<std::string>{"", "a b", "a/b", std::string(65, 'k'), "é"}) {
    m = {};
    m.attributes[bad] = "v";
    EXPECT_THAT(ValidateMetadata(m).message(), HasSubstr("expected 1 to 64 characters")) << bad;
  }
  m = {};
  m.attributes["source_repo.v-2"] = "x";
  EXPECT_TRUE(ValidateMetadata(m).ok());
  m.performer = std::string(5000, 'p');
  EXPECT_THAT(ValidateMetadata(m).message(), HasSubstr("performer is 5000 bytes"));
}

}  // namespace
}  // namespace motionsearch
