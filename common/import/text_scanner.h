// A one-pass cursor over a text file for the strict readers: whitespace-
// separated tokens, line tracking for error messages, and fast, strict
// number parsing (finite values only). Handles LF, CRLF and tabs.
// Does not own the text; one scanner per thread.
#ifndef MOTIONSEARCH_COMMON_IMPORT_TEXT_SCANNER_H_
#define MOTIONSEARCH_COMMON_IMPORT_TEXT_SCANNER_H_

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"

namespace motionsearch {

class TextScanner {
 public:
  // `file` names the source in error messages.
  TextScanner(absl::string_view text, absl::string_view file) : text_(text), file_(file) {}

  // 1-based line of the cursor.
  int line() const { return line_; }
  bool AtEnd() const { return pos_ >= text_.size(); }

  // Skips spaces, tabs and carriage returns, but not line feeds.
  void SkipBlanks();
  // Skips blanks and line feeds (counting lines).
  void SkipWhitespace();
  // Skips blanks, then reports whether the line (or the text) ends here.
  bool AtEndOfLine();
  // Consumes the rest of the current line including its line feed.
  absl::string_view ConsumeLine();

  // The next token across lines; empty at end of text.
  absl::string_view NextToken();
  // The next token on the current line; empty at end of line.
  absl::string_view NextTokenOnLine();

  // The next token on this line as a finite number. Errors say which `what`
  // was expected and what was found.
  absl::StatusOr<double> NextDoubleOnLine(absl::string_view what);
  // Fast path for bulk numbers: false (with *error set) on failure.
  bool ReadDoubleOnLine(double* value, absl::Status* error, absl::string_view what);
  // Bulk path for frame lines: reads finite numbers from this line into `out`
  // until it is full, the line ends, or a token is not a finite number (the
  // cursor then stays at that token). Returns how many were read.
  size_t ReadDoublesOnLine(absl::Span<double> out);

  // "file:line: message", as InvalidArgument.
  absl::Status Error(absl::string_view message) const;
  absl::Status ErrorAtLine(int line, absl::string_view message) const;

 private:
  absl::string_view text_;
  std::string file_;
  size_t pos_ = 0;
  int line_ = 1;
};

// Parses a whole token as a finite double; false for anything else
// (empty, trailing junk, nan, inf, out of range).
bool ParseFiniteDouble(absl::string_view token, double* value);
// Parses a whole token as a base-10 integer.
bool ParseInt(absl::string_view token, long long* value);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_IMPORT_TEXT_SCANNER_H_
