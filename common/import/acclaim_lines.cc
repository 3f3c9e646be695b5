#include "common/import/acclaim_lines.h"

#include "absl/strings/str_cat.h"

namespace motionsearch::acclaim {

// Longest piece of a found token quoted back in an error message.
constexpr size_t kMaxQuoted = 40;

std::string Quote(absl::string_view token) {
  return absl::StrCat("'", token.substr(0, kMaxQuoted), token.size() > kMaxQuoted ? "...'" : "'");
}

absl::Status ExpectValueCount(const LineReader& r, size_t count) {
  const Line& line = r.line();
  if (line.tokens.size() - 1 == count) return absl::OkStatus();
  return r.Error(absl::StrCat("expected ", count, count == 1 ? " value" : " values", " after ",
                              Quote(line.tokens[0]), ", found ", line.tokens.size() - 1));
}

absl::StatusOr<double> ParseNumber(const LineReader& r, absl::string_view token, absl::string_view what) {
  double value;
  if (ParseFiniteDouble(token, &value)) return value;
  return r.Error(absl::StrCat("expected ", what, " (a finite number), found ", Quote(token)));
}

absl::StatusOr<Eigen::Vector3d> ParseVector3(const LineReader& r) {
  if (absl::Status s = ExpectValueCount(r, 3); !s.ok()) return s;
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    absl::StatusOr<double> x = ParseNumber(r, r.line().tokens[1 + i], r.line().tokens[0]);
    if (!x.ok()) return x.status();
    v[i] = *x;
  }
  return v;
}

absl::StatusOr<double> ParseScalar(const LineReader& r) {
  if (absl::Status s = ExpectValueCount(r, 1); !s.ok()) return s;
  return ParseNumber(r, r.line().tokens[1], r.line().tokens[0]);
}

}  // namespace motionsearch::acclaim
