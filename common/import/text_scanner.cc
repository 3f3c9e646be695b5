#include "common/import/text_scanner.h"

#include <charconv>
#include <cmath>
#include <cstdint>

#include "absl/strings/str_cat.h"

namespace motionsearch {
namespace {
inline bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }
inline bool IsSpace(char c) { return IsBlank(c) || c == '\n'; }

inline bool IsDigit(char c) { return c >= '0' && c <= '9'; }

// Clinger's fast path for the plain decimals mocap files are made of
// ("-12.3456"): with at most 15 digits the mantissa and 10^k are exact
// doubles, so one division rounds correctly and the result equals
// from_chars'. Returns nullptr (no answer) for anything else.
inline const char* ParseShortDecimal(const char* p, const char* end, double* value) {
  static constexpr double kPow10[16] = {1e0, 1e1, 1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                        1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};
  const bool negative = *p == '-';
  if (negative) ++p;
  uint64_t mantissa = 0;
  int digits = 0, decimals = 0;
  for (; p != end && IsDigit(*p); ++p, ++digits) mantissa = mantissa * 10 + (*p - '0');
  if (p != end && *p == '.') {
    for (++p; p != end && IsDigit(*p); ++p, ++digits, ++decimals) mantissa = mantissa * 10 + (*p - '0');
  }
  if (digits == 0 || digits > 15 || (p != end && (*p == 'e' || *p == 'E'))) return nullptr;
  const double v = static_cast<double>(mantissa) / kPow10[decimals];
  *value = negative ? -v : v;
  return p;
}

// Parses a finite number starting at `begin`; returns the end of the number,
// or nullptr when none starts there. The caller checks what follows it.
inline const char* ParseFiniteNumberAt(const char* begin, const char* end, double* value) {
  // from_chars rejects a leading '+'; "+-1" is not a number.
  if (begin != end && *begin == '+') {
    ++begin;
    if (begin != end && *begin == '-') return nullptr;
  }
  if (begin == end) return nullptr;
  // from_chars accepts "nan"/"inf"; they start with a letter, so refuse those early.
  const char c = (*begin == '-' && begin + 1 != end) ? begin[1] : *begin;
  if (!(IsDigit(c) || c == '.')) return nullptr;
  if (const char* p = ParseShortDecimal(begin, end, value)) return p;
  const auto [ptr, ec] = std::from_chars(begin, end, *value);
  if (ec != std::errc() || !std::isfinite(*value)) return nullptr;
  return ptr;
}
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

size_t TextScanner::ReadDoublesOnLine(absl::Span<double> out) {
  // Works on raw pointers: this loop reads nearly every byte of a BVH file.
  const char* const base = text_.data();
  const char* const end = base + text_.size();
  const char* p = base + pos_;
  size_t n = 0;
  while (n < out.size()) {
    while (p != end && IsBlank(*p)) ++p;
    if (p == end || *p == '\n') break;
    const char* next = ParseFiniteNumberAt(p, end, &out[n]);
    if (next == nullptr || (next != end && !IsSpace(*next))) break;  // cursor stays at the bad token
    p = next;
    ++n;
  }
  pos_ = static_cast<size_t>(p - base);
  return n;
}

absl::Status TextScanner::Error(absl::string_view message) const { return ErrorAtLine(line_, message); }

absl::Status TextScanner::ErrorAtLine(int line, absl::string_view message) const {
  return absl::InvalidArgumentError(absl::StrCat(file_, ":", line, ": ", message));
}

bool ParseFiniteDouble(absl::string_view token, double* value) {
  if (token.empty()) return false;  // a null-data view would otherwise "end" at nullptr
  const char* end = token.data() + token.size();
  return ParseFiniteNumberAt(token.data(), end, value) == end;
}

bool ParseInt(absl::string_view token, long long* value) {
  const char* begin = token.data();
  const char* end = token.data() + token.size();
  if (begin != end && *begin == '+') {
    ++begin;
    if (begin != end && *begin == '-') return false;  // "+-1" is not a number
  }
  if (begin == end) return false;
  const auto [ptr, ec] = std::from_chars(begin, end, *value);
  return ec == std::errc() && ptr == end;
}

}  // namespace motionsearch
