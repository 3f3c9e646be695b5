// Filters on what the index knows of a take (MotionInfo and its metadata):
// `--where category=kick --where duration<5`. Every expression is
// FIELD OP VALUE and all of them must hold. Syntax and fields:
// docs/metadata.md.
//   =  !=        equal / not equal; `a,b,c` is any of a set (none of it for !=)
//   <  <= > >=   numeric comparison
//   ~            contains, case-insensitive (text)
// Fields: id, category, tag (any of the take's tags), performer, description,
// source (the source path), fps, frames, duration (seconds); any other name
// is an attribute. Text fields and attributes compare as numbers when both
// sides parse as numbers, else as text (exactly, case-sensitive).
// A take missing a field matches only `!=` on it.
//
// Searches apply a filter on the shards before bounds and scoring, so the
// top N is exact among matching takes. Thread-safety: immutable once parsed.
#ifndef MOTIONSEARCH_COMMON_SEARCH_FILTER_H_
#define MOTIONSEARCH_COMMON_SEARCH_FILTER_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/index/encoded_motion.h"

namespace motionsearch {

// Bounds a request's filter must keep (they arrive over the wire).
inline constexpr size_t kMaxFilterExpressions = 64;
inline constexpr size_t kMaxFilterExpressionBytes = 4096;

class MotionFilter {
 public:
  enum class Op { kEqual, kNotEqual, kLess, kLessEqual, kGreater, kGreaterEqual, kContains };
  enum class Field { kId, kCategory, kTag, kPerformer, kDescription, kSource, kFps, kFrames, kDuration, kAttribute };

  // An empty filter matches every take.
  bool empty() const { return conditions_.empty(); }
  bool Matches(const MotionInfo& info) const;
  // Whether some expression tests `field` (a server that hides source paths
  // refuses `source` filters, which would reveal them).
  bool UsesField(Field field) const;
  // The expressions it was parsed from, as given: what travels on the wire.
  const std::vector<std::string>& expressions() const { return expressions_; }

 private:
  friend absl::StatusOr<MotionFilter> ParseFilter(const std::vector<std::string>& where);
  struct Condition {
    Field field = Field::kId;
    std::string attribute;  // for kAttribute
    Op op = Op::kEqual;
    std::vector<std::string> values;  // one, or a set for = and !=
    std::vector<double> numbers;      // values parsed, where they parse (same positions), else NaN
    std::string lowered;              // for ~: the value, lower-cased
  };
  static bool Holds(const Condition& c, const MotionInfo& info);
  std::vector<Condition> conditions_;
  std::vector<std::string> expressions_;
};

// InvalidArgument naming the expression and what was expected: no operator,
// an empty field name, a field that is no name ([A-Za-z0-9_.-]), `~` on a
// numeric field, a comparison whose value is no number, an empty value where
// one is needed, more than kMaxFilterExpressions expressions or one longer
// than kMaxFilterExpressionBytes.
absl::StatusOr<MotionFilter> ParseFilter(const std::vector<std::string>& where);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEARCH_FILTER_H_
