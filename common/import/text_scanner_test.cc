#include "common/import/text_scanner.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

TEST(TextScannerTest, TokensAcrossLinesCountLines) {
  TextScanner s("a  b\n\n\tc\r\nd", "f.txt");
  EXPECT_EQ(s.NextToken(), "a");
  EXPECT_EQ(s.line(), 1);
  EXPECT_EQ(s.NextToken(), "b");
  EXPECT_EQ(s.NextToken(), "c");
  EXPECT_EQ(s.line(), 3);
  EXPECT_EQ(s.NextToken(), "d");
  EXPECT_EQ(s.line(), 4);
  EXPECT_EQ(s.NextToken(), "");
  EXPECT_TRUE(s.AtEnd());
}

TEST(TextScannerTest, NextTokenOnLineStopsAtLineFeed) {
  TextScanner s("a b\r\nc", "f.txt");
  EXPECT_EQ(s.NextTokenOnLine(), "a");
  EXPECT_EQ(s.NextTokenOnLine(), "b");
  EXPECT_EQ(s.NextTokenOnLine(), "");  // the CR is a blank, the LF ends the line
  EXPECT_TRUE(s.AtEndOfLine());
  EXPECT_EQ(s.line(), 1);
}

TEST(TextScannerTest, ConsumeLineTrimsTrailingBlanksAndAdvances) {
  TextScanner s("first line \t\r\nsecond", "f.txt");
  EXPECT_EQ(s.ConsumeLine(), "first line");
  EXPECT_EQ(s.line(), 2);
  EXPECT_EQ(s.ConsumeLine(), "second");
  EXPECT_TRUE(s.AtEnd());
}

TEST(TextScannerTest, NextDoubleOnLineReportsWhatAndWhere) {
  TextScanner s("1.5\nx", "f.txt");
  absl::StatusOr<double> v = s.NextDoubleOnLine("a length");
  ASSERT_TRUE(v.ok());
  EXPECT_EQ(*v, 1.5);
  absl::StatusOr<double> eol = s.NextDoubleOnLine("a width");
  EXPECT_EQ(eol.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(eol.status().message(), HasSubstr("f.txt:1: expected a width, found end of line"));
  s.SkipWhitespace();
  absl::StatusOr<double> bad = s.NextDoubleOnLine("a height");
  EXPECT_THAT(bad.status().message(), HasSubstr("f.txt:2: expected a height (a finite number), found 'x'"));
}

TEST(TextScannerTest, ReadDoublesOnLineReadsWholeLine) {
  TextScanner s(" 1 -2.5\t+3 1e2 .5\r\n7", "f.txt");
  std::vector<double> v(5);
  EXPECT_EQ(s.ReadDoublesOnLine(absl::MakeSpan(v)), 5u);
  EXPECT_THAT(v, ElementsAre(1, -2.5, 3, 100, 0.5));
  EXPECT_TRUE(s.AtEndOfLine());
  EXPECT_EQ(s.line(), 1);
}

TEST(TextScannerTest, ReadDoublesOnLineStopsAtEndOfLine) {
  TextScanner s("1 2\n3", "f.txt");
  std::vector<double> v(3);
  EXPECT_EQ(s.ReadDoublesOnLine(absl::MakeSpan(v)), 2u);
  EXPECT_TRUE(s.AtEndOfLine());
  EXPECT_EQ(s.line(), 1);  // the next line is not touched
}

TEST(TextScannerTest, ReadDoublesOnLineStopsAtBadTokenAndLeavesIt) {
  for (const char* bad : {"nan", "inf", "-inf", "1e999", "1.2.3", "4x", "--1", "+-1", "0x10"}) {
    TextScanner s(std::string("1 ") + bad + " 2", "f.txt");
    std::vector<double> v(3);
    EXPECT_EQ(s.ReadDoublesOnLine(absl::MakeSpan(v)), 1u) << bad;
    EXPECT_EQ(s.NextTokenOnLine(), bad);
  }
}

TEST(TextScannerTest, ReadDoublesOnLineStopsWhenFull) {
  TextScanner s("1 2 3", "f.txt");
  std::vector<double> v(2);
  EXPECT_EQ(s.ReadDoublesOnLine(absl::MakeSpan(v)), 2u);
  EXPECT_EQ(s.NextTokenOnLine(), "3");
}

TEST(TextScannerTest, ParseFiniteDoubleAcceptsPlainNumbers) {
  double v = 0;
  EXPECT_TRUE(ParseFiniteDouble("-0.0083333", &v));
  EXPECT_EQ(v, -0.0083333);
  EXPECT_TRUE(ParseFiniteDouble("+7", &v));
  EXPECT_EQ(v, 7);
  EXPECT_TRUE(ParseFiniteDouble("1E-3", &v));
  EXPECT_EQ(v, 0.001);
}

TEST(TextScannerTest, ParseFiniteDoubleMatchesStrtodBitForBit) {
  // Covers the short-decimal fast path (up to 15 digits) and the from_chars
  // fallback (more digits, exponents) on the same footing.
  uint64_t seed = 12345;
  const auto next = [&seed] {
    seed = seed * 6364136223846793005ull + 1442695040888963407ull;
    return seed >> 33;
  };
  for (int i = 0; i < 20000; ++i) {
    std::string token = next() % 2 ? "-" : "";
    const int int_digits = static_cast<int>(next() % 6), frac_digits = static_cast<int>(next() % 16);
    for (int d = 0; d < int_digits; ++d) token += static_cast<char>('0' + next() % 10);
    if (int_digits == 0 || frac_digits > 0) {
      token += '.';
      for (int d = 0; d < std::max(frac_digits, int_digits == 0 ? 1 : 0); ++d)
        token += static_cast<char>('0' + next() % 10);
    }
    if (next() % 8 == 0) token += "e" + std::to_string(static_cast<int>(next() % 40) - 20);
    double v = 0;
    ASSERT_TRUE(ParseFiniteDouble(token, &v)) << token;
    const double expected = std::strtod(token.c_str(), nullptr);
    ASSERT_EQ(std::memcmp(&v, &expected, sizeof v), 0) << token << ": " << v << " vs " << expected;
  }
}

TEST(TextScannerTest, ParseFiniteDoubleKeepsNegativeZero) {
  double v = 0;
  ASSERT_TRUE(ParseFiniteDouble("-0.000", &v));
  EXPECT_TRUE(std::signbit(v));
}

TEST(TextScannerTest, ParseFiniteDoubleRejectsNonFiniteAndJunk) {
  double v = 0;
  for (const char* bad : {"",     "+",        "-",     ".",      "-.",  "1.5e", "1.5E+", "nan", "NaN",   "-nan", "inf",
                          "+inf", "infinity", "1e400", "-1e400", "1,5", "1 ",   "+-1",   "++1", "0x1p3", "abc"}) {
    EXPECT_FALSE(ParseFiniteDouble(bad, &v)) << "'" << bad << "'";
  }
  EXPECT_FALSE(ParseFiniteDouble(absl::string_view(), &v));
}

TEST(TextScannerTest, ParseInt) {
  long long v = 0;
  EXPECT_TRUE(ParseInt("2751", &v));
  EXPECT_EQ(v, 2751);
  EXPECT_TRUE(ParseInt("-3", &v));
  EXPECT_EQ(v, -3);
  EXPECT_TRUE(ParseInt("+4", &v));
  EXPECT_EQ(v, 4);
  for (const char* bad : {"", "+", "1.0", "12a", "+-1", "99999999999999999999"}) {
    EXPECT_FALSE(ParseInt(bad, &v)) << "'" << bad << "'";
  }
}

TEST(TextScannerTest, ErrorNamesFileAndLine) {
  TextScanner s("a\nb\nc", "dir/f.bvh");
  s.NextToken();
  s.NextToken();
  const absl::Status e = s.Error("expected x, found y");
  EXPECT_EQ(e.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(e.message(), "dir/f.bvh:2: expected x, found y");
  EXPECT_EQ(s.ErrorAtLine(7, "m").message(), "dir/f.bvh:7: m");
}

}  // namespace
}  // namespace motionsearch
