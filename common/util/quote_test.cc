#include "common/util/quote.h"

#include <string>

#include <gtest/gtest.h>

namespace motionsearch {
namespace {

TEST(QuoteForErrorTest, ShortTextIsKept) { EXPECT_EQ(QuoteForError("walk_01.bvh"), "walk_01.bvh"); }

TEST(QuoteForErrorTest, LongTextIsCutAndSaysHowMuchIsLeft) {
  const std::string q = QuoteForError(std::string(100000, 'a'));
  EXPECT_EQ(q, std::string(200, 'a') + "\xE2\x80\xA6(99800 more bytes)");
}

TEST(QuoteForErrorTest, ControlCharactersAndBadUtf8AreEscaped) {
  EXPECT_EQ(QuoteForError("a\nb\x01\xff"), "a\\nb\\x01\\xff");
  EXPECT_EQ(QuoteForError("caf\xC3\xA9"), "caf\xC3\xA9");  // valid UTF-8 stays
  EXPECT_EQ(QuoteForError("\xC0\x80"), "\\xc0\\x80");     // overlong NUL
  EXPECT_EQ(QuoteForError("\xED\xA0\x80"), "\\xed\\xa0\\x80");  // a surrogate
}

TEST(QuoteForErrorTest, EscapesDoNotCountAgainstTheInputButTheCutIsBytesOfInput) {
  const std::string q = QuoteForError(std::string(300, '\x01'), 10);
  EXPECT_EQ(q.substr(0, 40), std::string("\\x01\\x01\\x01\\x01\\x01\\x01\\x01\\x01\\x01\\x01"));
  EXPECT_NE(q.find("(290 more bytes)"), std::string::npos);
}

TEST(QuoteForErrorTest, NeverCutsACharacterInTwo) {
  // 3-byte characters, a cut at 200 bytes falls inside the 67th.
  std::string text;
  for (int i = 0; i < 100; ++i) text += "\xE2\x82\xAC";  // €
  const std::string q = QuoteForError(text);
  EXPECT_EQ(q.substr(0, 198), text.substr(0, 198));
  EXPECT_NE(q.find("(102 more bytes)"), std::string::npos);
}

TEST(CapErrorMessageTest, CapsTheWholeMessage) {
  EXPECT_EQ(CapErrorMessage("short"), "short");
  const std::string capped = CapErrorMessage(std::string(100000, 'x'));
  EXPECT_LE(capped.size(), kMaxErrorMessageBytes);
  EXPECT_NE(capped.find("more bytes)"), std::string::npos);
  std::string euros;
  for (int i = 0; i < 1000; ++i) euros += "\xE2\x82\xAC";
  const std::string cut = CapErrorMessage(euros);
  EXPECT_LE(cut.size(), kMaxErrorMessageBytes);
  EXPECT_EQ(cut.find("\xE2\x80\xA6") % 3, 0u);  // the cut is at a character boundary
}

}  // namespace
}  // namespace motionsearch
