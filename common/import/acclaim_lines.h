// The line reader both Acclaim files are read with (asf_skeleton.h reads the
// ASF skeleton, asf_amc_reader.cc the AMC frames): '#' starts a comment that
// runs to the end of its line, blank lines are skipped, and every line is
// split into whitespace-separated tokens. Errors name the file and line.
// Internal to common/import. Not thread-safe (a reader is one pass).
#ifndef MOTIONSEARCH_COMMON_IMPORT_ACCLAIM_LINES_H_
#define MOTIONSEARCH_COMMON_IMPORT_ACCLAIM_LINES_H_

#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "common/import/text_scanner.h"

namespace motionsearch::acclaim {

inline constexpr char kBlanks[] = " \t\r\v\f";
inline constexpr double kDegToRad = std::numbers::pi / 180.0;

// A found token, quoted for an error message (at most 40 bytes of it).
std::string Quote(absl::string_view token);

struct Line {
  int number = 0;
  absl::string_view text;  // comment removed, trailing blanks trimmed
  std::vector<absl::string_view> tokens;

  // The text after the first token (e.g. the values after a keyword).
  absl::string_view Rest() const {
    return text.substr(static_cast<size_t>(tokens[0].data() + tokens[0].size() - text.data()));
  }
};

// ":units", ":root", ...: the line that starts a section.
inline bool IsSectionLine(const Line& line) { return line.tokens[0][0] == ':'; }

// Yields the lines that hold at least one token.
class LineReader {
 public:
  LineReader(absl::string_view text, absl::string_view file) : scanner_(text, file) { line_.number = 1; }

  // False at the end of the text; line() then still holds the last line.
  bool Next() {
    if (put_back_) {
      put_back_ = false;
      return true;
    }
    while (!scanner_.AtEnd()) {
      const int number = scanner_.line();
      absl::string_view text = scanner_.ConsumeLine();
      text = text.substr(0, text.find('#'));
      if (text.find_first_not_of(kBlanks) == absl::string_view::npos) continue;
      line_.number = number;
      line_.text = text;
      line_.tokens.clear();  // keeps its capacity: no allocation per line
      for (absl::string_view token : absl::StrSplit(text, absl::ByAnyChar(kBlanks), absl::SkipEmpty())) {
        line_.tokens.push_back(token);
      }
      return true;
    }
    return false;
  }
  // The next Next() returns the current line again.
  void PutBack() { put_back_ = true; }
  // Next() within a section: false at the end of the text or at the line
  // that starts the next section, which is put back for the caller.
  bool NextInSection() {
    if (!Next()) return false;
    if (!IsSectionLine(line_)) return true;
    PutBack();
    return false;
  }

  const Line& line() const { return line_; }
  // An error about the current line; at the end of the text, that is the
  // last line with content.
  absl::Status Error(absl::string_view message) const { return scanner_.ErrorAtLine(line_.number, message); }
  absl::Status ErrorAt(int line, absl::string_view message) const { return scanner_.ErrorAtLine(line, message); }

 private:
  TextScanner scanner_;
  Line line_;
  bool put_back_ = false;
};

// Checks the number of values after the keyword of the current line.
absl::Status ExpectValueCount(const LineReader& r, size_t count);
// `token` as a finite number; `what` names it in the error.
absl::StatusOr<double> ParseNumber(const LineReader& r, absl::string_view token, absl::string_view what);
// The three numbers after the keyword of the current line.
absl::StatusOr<Eigen::Vector3d> ParseVector3(const LineReader& r);
// The one number after the keyword of the current line.
absl::StatusOr<double> ParseScalar(const LineReader& r);

}  // namespace motionsearch::acclaim

#endif  // MOTIONSEARCH_COMMON_IMPORT_ACCLAIM_LINES_H_
