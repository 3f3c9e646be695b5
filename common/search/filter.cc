#include "common/search/filter.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace motionsearch {
namespace {

constexpr double kNotANumber = std::numeric_limits<double>::quiet_NaN();

std::optional<double> ParseNumber(absl::string_view text) {
  double v = 0;
  if (!absl::SimpleAtod(text, &v) || !std::isfinite(v)) return std::nullopt;
  return v;
}

bool IsFieldChar(char c) {
  return absl::ascii_isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '-';
}

struct OpName {
  absl::string_view text;
  MotionFilter::Op op;
};
// Two-character operators first, so that "<=" is not read as "<" and "=...".
constexpr OpName kOps[] = {{"!=", MotionFilter::Op::kNotEqual},  {"<=", MotionFilter::Op::kLessEqual},
                           {">=", MotionFilter::Op::kGreaterEqual}, {"=", MotionFilter::Op::kEqual},
                           {"<", MotionFilter::Op::kLess},          {">", MotionFilter::Op::kGreater},
                           {"~", MotionFilter::Op::kContains}};

std::optional<MotionFilter::Field> BuiltInField(absl::string_view name) {
  using F = MotionFilter::Field;
  static constexpr std::pair<absl::string_view, F> kFields[] = {
      {"id", F::kId},         {"category", F::kCategory},       {"tag", F::kTag},       {"performer", F::kPerformer},
      {"description", F::kDescription}, {"source", F::kSource}, {"fps", F::kFps},       {"frames", F::kFrames},
      {"duration", F::kDuration}};
  for (const auto& [text, field] : kFields) {
    if (text == name) return field;
  }
  return std::nullopt;
}

bool IsNumericField(MotionFilter::Field f) {
  return f == MotionFilter::Field::kFps || f == MotionFilter::Field::kFrames || f == MotionFilter::Field::kDuration;
}

const char kSyntax[] = "expected FIELD OP VALUE with OP one of = != < <= > >= ~ (docs/metadata.md)";

// One operand against a condition's values. `text` is the take's value,
// `number` it parsed (NaN when it does not).
bool Compare(const std::string& text, double number, MotionFilter::Op op, const std::vector<std::string>& values,
             const std::vector<double>& numbers, const std::string& lowered) {
  using Op = MotionFilter::Op;
  switch (op) {
    case Op::kEqual:
    case Op::kNotEqual: {
      bool any = false;
      for (size_t i = 0; i < values.size() && !any; ++i) {
        any = !std::isnan(number) && !std::isnan(numbers[i]) ? number == numbers[i] : text == values[i];
      }
      return op == Op::kEqual ? any : !any;
    }
    case Op::kContains:
      return absl::StrContains(absl::AsciiStrToLower(text), lowered);
    case Op::kLess: return number < numbers[0];
    case Op::kLessEqual: return number <= numbers[0];
    case Op::kGreater: return number > numbers[0];
    case Op::kGreaterEqual: return number >= numbers[0];
  }
  return false;
}

double NumberOf(const std::string& text) { return ParseNumber(text).value_or(kNotANumber); }

}  // namespace

bool MotionFilter::Holds(const Condition& c, const MotionInfo& info) {
  // A search tests every take, so it neither parses nor formats a value it
  // does not read. A numeric field's condition values are all numbers
  // (ParseFilter refuses others), so its text is never read. A text field's
  // number is read by an ordering, and by an equality with some value that
  // parses; `~` reads the text alone.
  const bool equality = c.op == Op::kEqual || c.op == Op::kNotEqual;
  const bool reads_number =
      c.op != Op::kContains &&
      (!equality || std::any_of(c.numbers.begin(), c.numbers.end(), [](double v) { return !std::isnan(v); }));
  const auto text = [&](const std::string& value) {
    return Compare(value, reads_number ? NumberOf(value) : kNotANumber, c.op, c.values, c.numbers, c.lowered);
  };
  const auto number = [&](double value) { return Compare({}, value, c.op, c.values, c.numbers, c.lowered); };
  const MotionMetadata& m = info.metadata;
  switch (c.field) {
    case Field::kId: return text(info.id);
    case Field::kCategory: return text(m.category);
    case Field::kPerformer: return text(m.performer);
    case Field::kDescription: return text(m.description);
    case Field::kSource: return text(info.source_path);
    case Field::kFps: return number(info.fps);
    case Field::kFrames: return number(info.num_frames);
    case Field::kDuration: return number(info.duration_seconds());
    case Field::kTag: {
      // != holds when no tag equals any value; every other operator when some tag satisfies it.
      if (c.op == Op::kNotEqual) {
        return std::none_of(m.tags.begin(), m.tags.end(), [&](const std::string& tag) {
          return !Compare(tag, reads_number ? NumberOf(tag) : kNotANumber, c.op, c.values, c.numbers, c.lowered);
        });
      }
      return std::any_of(m.tags.begin(), m.tags.end(), text);
    }
    case Field::kAttribute: {
      const auto it = m.attributes.find(c.attribute);
      if (it == m.attributes.end()) return c.op == Op::kNotEqual;  // a missing value equals nothing
      return text(it->second);
    }
  }
  return false;
}

bool MotionFilter::UsesField(Field field) const {
  return std::any_of(conditions_.begin(), conditions_.end(), [&](const Condition& c) { return c.field == field; });
}

bool MotionFilter::Matches(const MotionInfo& info) const {
  return std::all_of(conditions_.begin(), conditions_.end(), [&](const Condition& c) { return Holds(c, info); });
}

absl::StatusOr<MotionFilter> ParseFilter(const std::vector<std::string>& where) {
  if (where.size() > kMaxFilterExpressions) {
    return absl::InvalidArgumentError(
        absl::StrCat(where.size(), " filter expressions, more than the limit of ", kMaxFilterExpressions));
  }
  MotionFilter filter;
  for (const std::string& expression : where) {
    const auto fail = [&](absl::string_view what) {
      return absl::InvalidArgumentError(absl::StrCat("filter '", expression.substr(0, 200), "': ", what));
    };
    if (expression.size() > kMaxFilterExpressionBytes) {
      return fail(absl::StrCat("is ", expression.size(), " bytes, more than the limit of ", kMaxFilterExpressionBytes));
    }
    size_t name_end = 0;
    while (name_end < expression.size() && IsFieldChar(expression[name_end])) ++name_end;
    const std::string name = expression.substr(0, name_end);
    const absl::string_view rest = absl::string_view(expression).substr(name_end);
    const OpName* op = nullptr;
    for (const OpName& o : kOps) {
      if (absl::StartsWith(rest, o.text)) {
        op = &o;
        break;
      }
    }
    if (op == nullptr) {
      if (name.empty() || rest.empty()) return fail(kSyntax);
      return fail(absl::StrCat("'", rest.substr(0, 1), "' after the field name '", name, "': ", kSyntax));
    }
    if (name.empty()) return fail(absl::StrCat("no field name before '", op->text, "': ", kSyntax));
    MotionFilter::Condition c;
    c.op = op->op;
    const std::optional<MotionFilter::Field> field = BuiltInField(name);
    c.field = field.value_or(MotionFilter::Field::kAttribute);
    if (!field) c.attribute = name;
    const std::string value(rest.substr(op->text.size()));
    const bool set_op = c.op == MotionFilter::Op::kEqual || c.op == MotionFilter::Op::kNotEqual;
    if (c.op == MotionFilter::Op::kContains) {
      if (IsNumericField(c.field)) {
        return fail(absl::StrCat("'~' needs a text field, but ", name, " is a number: use = != < <= > >="));
      }
      if (value.empty()) return fail("expected text to look for after '~'");
      c.lowered = absl::AsciiStrToLower(value);
      c.values = {value};
    } else if (set_op) {
      c.values = absl::StrSplit(value, ',');
    } else {
      c.values = {value};
    }
    for (const std::string& v : c.values) {
      const std::optional<double> n = ParseNumber(v);
      c.numbers.push_back(n.value_or(kNotANumber));
      if (!set_op && c.op != MotionFilter::Op::kContains && !n) {
        return fail(absl::StrCat("expected a number after '", op->text, "', found '", v, "'"));
      }
      if (set_op && IsNumericField(c.field) && !n) {
        return fail(absl::StrCat(name, " is a number: expected numbers after '", op->text, "', found '", v, "'"));
      }
    }
    filter.conditions_.push_back(std::move(c));
    filter.expressions_.push_back(expression);
  }
  return filter;
}

}  // namespace motionsearch
