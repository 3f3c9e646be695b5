#include "common/import/text_scanner.h"

#include <charconv>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace motionsearch {
namespace {
inline bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }
inline bool IsSpace(char c) { return IsBlank(c) || c == '\n'; }
}  // namespace

void TextScanner::SkipBlanks() {
  while (pos_ < text_.size() && IsBlank(text_[pos_])) ++pos_;
}

void TextScanner::SkipWhitespace() {
  while (pos_ < text_.size() && IsSpace(text_[pos_])) {
    if (text_[pos_] == '\n') ++line_;
    ++pos_;
  }
}

bool TextScanner::AtEndOfLine() {
  SkipBlanks();
  return pos_ >= text_.size() || text_[pos_] == '\n';
}

absl::string_view TextScanner::ConsumeLine() {
  const size_t start = pos_;
  while (pos_ < text_.size() && text_[pos_] != '\n') ++pos_;
  size_t end = pos_;
  if (pos_ < text_.size()) {
    ++pos_;
    ++line_;
  }
  while (end > start && IsBlank(text_[end - 1])) --end;
  return text_.substr(start, end - start);
}

absl::string_view TextScanner::NextToken() {
  SkipWhitespace();
  const size_t start = pos_;
  while (pos_ < text_.size() && !IsSpace(text_[pos_])) ++pos_;
  return text_.substr(start, pos_ - start);
}

absl::string_view TextScanner::NextTokenOnLine() {
  SkipBlanks();
  const size_t start = pos_;
  while (pos_ < text_.size() && !IsSpace(text_[pos_])) ++pos_;
  return text_.substr(start, pos_ - start);
}

absl::StatusOr<double> TextScanner::NextDoubleOnLine(absl::string_view what) {
  double v;
  absl::Status error;
  if (!ReadDoubleOnLine(&v, &error, what)) return error;
  return v;
}

bool TextScanner::ReadDoubleOnLine(double* value, absl::Status* error, absl::string_view what) {
  SkipBlanks();
  const size_t start = pos_;
  while (pos_ < text_.size() && !IsSpace(text_[pos_])) ++pos_;
  const absl::string_view token = text_.substr(start, pos_ - start);
  if (token.empty()) {
    *error = Error(absl::StrCat("expected ", what, ", found end of line"));
    return false;
  }
  if (!ParseFiniteDouble(token, value)) {
    *error = Error(absl::StrCat("expected ", what, " (a finite number), found '",
                                token.substr(0, 40), "'"));
    return false;
  }
  return true;
}

absl::Status TextScanner::Error(absl::string_view message) const { return ErrorAtLine(line_, message); }

absl::Status TextScanner::ErrorAtLine(int line, absl::string_view message) const {
  return absl::InvalidArgumentError(absl::StrCat(file_, ":", line, ": ", message));
}

bool ParseFiniteDouble(absl::string_view token, double* value) {
  const char* begin = token.data();
  const char* end = token.data() + token.size();
  if (begin != end && *begin == '+') ++begin;  // from_chars rejects a leading '+'
  if (begin == end) return false;
  // from_chars accepts "nan"/"inf"; they start with a letter, so refuse those early.
  const char c = (*begin == '-' && begin + 1 != end) ? begin[1] : *begin;
  if (!((c >= '0' && c <= '9') || c == '.')) return false;
  const auto [ptr, ec] = std::from_chars(begin, end, *value);
  return ec == std::errc() && ptr == end && std::isfinite(*value);
}

bool ParseInt(absl::string_view token, long long* value) {
  const char* begin = token.data();
  const char* end = token.data() + token.size();
  if (begin != end && *begin == '+') ++begin;
  if (begin == end) return false;
  const auto [ptr, ec] = std::from_chars(begin, end, *value);
  return ec == std::errc() && ptr == end;
}

}  // namespace motionsearch
