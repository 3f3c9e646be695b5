// ASF/AMC reader. Both files are read line by line: '#' starts a comment that
// runs to the end of its line, blank lines are skipped, and every line is
// split into whitespace-separated tokens. The ASF becomes an AsfSkeleton (root
// at index 0, then the bones in file order); the joint order of the Motion is
// a depth-first walk of its :hierarchy. The AMC is then read frame by frame.
//
// Conventions beyond the header's:
// - An axis order ("axis 0 0 20 XYZ", root "axis XYZ") and a dof list name
//   the order in which the rotations are applied to a vector: "XYZ" turns
//   about X first, so C = Rz(az)·Ry(ay)·Rx(ax), and "dof rx ry rz" gives
//   M = Rz·Ry·Rx. This is how CMU's tools read them (docs/import.md); in
//   EulerToQuaternion terms it is the reversed list.
// - The root's C comes from its "orientation" in its "axis" order; its
//   translation dofs are world coordinates, as CMU's AMC root position is.
// - A bone's tx ty tz are in its axis frame, like its rotations: the joint's
//   translation is offset + C·t.
// - The "l" dof (bone stretch) is rejected: the motion model has fixed bone
//   lengths, and silently dropping it would misplace every child.
// - Limits are checked for form ("(lo hi)", one pair per dof, ±inf allowed)
//   and otherwise ignored.
// - A line holding only an integer starts a frame. The first frame number is
//   free (CMU starts at 1); the following ones must count up by one.
#include "common/import/asf_amc_reader.h"

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <optional>
#include <utility>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "absl/types/span.h"
#include "common/import/text_scanner.h"
#include "common/motion/rotation.h"
#include "common/util/files.h"

namespace motionsearch {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

// Each stored joint-frame sample (a quaternion and a vector, 56 bytes) must be
// backed by this many bytes of AMC text. Bones without dofs have no AMC line,
// so a skeleton of many such bones turns a few bytes per frame into kilobytes
// of memory: ImportLimits::max_joint_frames caps the total, this keeps it in
// proportion to the input. A bone with one dof takes at least 4 bytes
// ("b 0\n"), so only skeletons made mostly of dofless bones hit it.
constexpr size_t kMinAmcBytesPerSample = 4;

constexpr char kBlanks[] = " \t\r\v\f";

// Longest piece of a found token quoted back in an error message.
constexpr size_t kMaxQuoted = 40;

std::string Quote(absl::string_view token) {
  return absl::StrCat("'", token.substr(0, kMaxQuoted), token.size() > kMaxQuoted ? "...'" : "'");
}

// ---------------------------------------------------------------------------
// Lines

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
bool IsSectionLine(const Line& line) { return line.tokens[0][0] == ':'; }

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


// Checks the number of values after the keyword.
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

// The three numbers after the keyword of the current line.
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

// ---------------------------------------------------------------------------
// The ASF skeleton

struct AsfBone {
  std::string name;
  int line = 0;                                         // of its "name" (root: ":root")
  Eigen::Vector3d vector = Eigen::Vector3d::Zero();     // direction × length (root: position)
  Eigen::Vector3d axis_angles = Eigen::Vector3d::Zero();  // X, Y, Z, in the ASF angle unit
  std::array<int, 3> axis_order = {0, 1, 2};            // application order, first applied first
  std::vector<Channel> dofs;                            // AMC value order
  std::vector<int> children;                            // bone indices, :hierarchy order
  int parent = -1;
  int parent_line = 0;                                  // the :hierarchy line naming it as a child
};

struct AsfSkeleton {
  double angle_to_radians = kDegToRad;
  std::vector<AsfBone> bones;  // [0] is the root
  absl::flat_hash_map<std::string, int> index;
};

// "XYZ" in any order and case.
bool ParseAxisOrder(absl::string_view token, std::array<int, 3>* order) {
  if (token.size() != 3) return false;
  bool seen[3] = {false, false, false};
  for (int i = 0; i < 3; ++i) {
    const int axis = absl::ascii_tolower(token[i]) - 'x';
    if (axis < 0 || axis > 2 || seen[axis]) return false;
    seen[axis] = true;
    (*order)[i] = axis;
  }
  return true;
}

// "rx" .. "tz" in any case; nullopt for anything else.
std::optional<Channel> ParseDof(absl::string_view token) {
  if (token.size() != 2) return std::nullopt;
  const char kind = absl::ascii_tolower(token[0]);
  const int axis = absl::ascii_tolower(token[1]) - 'x';
  if ((kind != 'r' && kind != 't') || axis < 0 || axis > 2) return std::nullopt;
  return static_cast<Channel>((kind == 'r' ? 3 : 0) + axis);
}

// The dofs named by `tokens`, each at most once.
absl::StatusOr<std::vector<Channel>> ParseDofList(const LineReader& r, absl::Span<const absl::string_view> tokens) {
  std::vector<Channel> dofs;
  for (absl::string_view token : tokens) {
    if (absl::AsciiStrToLower(token) == "l") {
      return r.Error("dof 'l' (bone stretch) is not supported: expected rx ry rz tx ty tz");
    }
    std::optional<Channel> dof = ParseDof(token);
    if (!dof) return r.Error(absl::StrCat("expected a dof among rx ry rz tx ty tz, found ", Quote(token)));
    if (std::find(dofs.begin(), dofs.end(), *dof) != dofs.end()) {
      return r.Error(absl::StrCat("dof ", Quote(token), " is listed twice"));
    }
    dofs.push_back(*dof);
  }
  if (dofs.empty()) return r.Error("expected at least one dof, found none");
  return dofs;
}

absl::Status ParseUnits(LineReader& r, AsfSkeleton* asf) {
  while (r.NextInSection()) {
    const Line& line = r.line();
    const absl::string_view key = line.tokens[0];
    if (key == "angle") {
      if (absl::Status s = ExpectValueCount(r, 1); !s.ok()) return s;
      const std::string unit = absl::AsciiStrToLower(line.tokens[1]);
      if (unit != "deg" && unit != "rad") {
        return r.Error(absl::StrCat("expected angle unit 'deg' or 'rad', found ", Quote(line.tokens[1])));
      }
      asf->angle_to_radians = unit == "deg" ? kDegToRad : 1.0;
    } else if (key == "mass" || key == "length") {
      // Lengths stay in the file's unit (motion.h); the scale is only checked.
      absl::StatusOr<double> scale = ParseScalar(r);
      if (!scale.ok()) return scale.status();
      if (*scale <= 0) return r.Error(absl::StrCat("expected a positive ", key, " unit, found ", *scale));
    } else {
      return r.Error(absl::StrCat("expected a unit 'mass', 'length' or 'angle', found ", Quote(key)));
    }
  }
  return absl::OkStatus();
}

// Free text up to the next section.
void SkipDocumentation(LineReader& r) {
  while (r.NextInSection()) {
    // documentation lines are not read
  }
}

absl::Status ParseRoot(LineReader& r, AsfSkeleton* asf) {
  AsfBone& root = asf->bones[0];
  bool has_order = false;
  while (r.NextInSection()) {
    const Line& line = r.line();
    const absl::string_view key = line.tokens[0];
    if (key == "order") {
      absl::StatusOr<std::vector<Channel>> dofs = ParseDofList(r, absl::MakeSpan(line.tokens).subspan(1));
      if (!dofs.ok()) return dofs.status();
      root.dofs = *std::move(dofs);
      has_order = true;
    } else if (key == "axis") {
      if (absl::Status s = ExpectValueCount(r, 1); !s.ok()) return s;
      if (!ParseAxisOrder(line.tokens[1], &root.axis_order)) {
        return r.Error(absl::StrCat("expected an axis order such as XYZ, found ", Quote(line.tokens[1])));
      }
    } else if (key == "position" || key == "orientation") {
      absl::StatusOr<Eigen::Vector3d> v = ParseVector3(r);
      if (!v.ok()) return v.status();
      (key == "position" ? root.vector : root.axis_angles) = *v;
    } else {
      return r.Error(absl::StrCat("expected 'order', 'axis', 'position' or 'orientation' in :root, found ",
                                  Quote(key)));
    }
  }
  if (!has_order) return r.ErrorAt(root.line, "expected an 'order' line in :root, found none");
  return absl::OkStatus();
}

// Removes one "(lo hi)" from the front of *text. The bounds may be +-inf.
bool ConsumeLimitPair(absl::string_view* text) {
  absl::string_view t = absl::StripLeadingAsciiWhitespace(*text);
  const size_t close = t.find(')');
  if (t.empty() || t[0] != '(' || close == absl::string_view::npos) return false;
  const std::vector<absl::string_view> bounds =
      absl::StrSplit(t.substr(1, close - 1), absl::ByAnyChar(kBlanks), absl::SkipEmpty());
  if (bounds.size() != 2) return false;
  for (absl::string_view b : bounds) {
    double v;
    const absl::string_view unsigned_b = absl::StripPrefix(absl::StripPrefix(b, "-"), "+");
    if (!ParseFiniteDouble(b, &v) && absl::AsciiStrToLower(unsigned_b) != "inf") return false;
  }
  *text = t.substr(close + 1);
  return true;
}

// "limits (lo hi) ..." with one pair per dof, possibly over several lines.
absl::Status ParseLimits(LineReader& r, size_t num_dofs) {
  const int first_line = r.line().number;
  absl::string_view text = r.line().Rest();
  size_t pairs = 0;
  while (true) {
    while (!absl::StripAsciiWhitespace(text).empty()) {
      if (pairs == num_dofs || !ConsumeLimitPair(&text)) {
        return r.Error(absl::StrCat("expected ", num_dofs, " limit pairs '(lo hi)' (one per dof) from line ",
                                    first_line, ", found ", Quote(absl::StripAsciiWhitespace(text))));
      }
      ++pairs;
    }
    if (pairs == num_dofs) return absl::OkStatus();
    if (!r.Next() || r.line().tokens[0][0] != '(') {
      return r.ErrorAt(first_line, absl::StrCat("expected ", num_dofs, " limit pairs (one per dof), found ", pairs));
    }
    text = r.line().text;
  }
}

// A bone block as read so far.
struct BoneDraft {
  AsfBone bone;
  std::optional<Eigen::Vector3d> direction;
  std::optional<double> length;
  std::vector<std::string> keys;  // seen so far
};

absl::Status ParseBoneName(const LineReader& r, AsfSkeleton* asf, AsfBone* bone) {
  if (absl::Status s = ExpectValueCount(r, 1); !s.ok()) return s;
  bone->name = std::string(r.line().tokens[1]);
  bone->line = r.line().number;
  const auto [it, inserted] = asf->index.emplace(bone->name, static_cast<int>(asf->bones.size()));
  if (!inserted && it->second == 0) return r.Error("expected a bone name, found 'root' (the root's name)");
  if (!inserted) {
    return r.Error(absl::StrCat("expected a new bone name, found ", Quote(bone->name), " again (first at line ",
                                asf->bones[it->second].line, ")"));
  }
  return absl::OkStatus();
}

absl::Status ParseBoneAxis(const LineReader& r, AsfBone* bone) {
  const Line& line = r.line();
  if (line.tokens.size() != 5) {
    return r.Error(absl::StrCat("expected 'axis ax ay az ORDER', found ", line.tokens.size() - 1, " values"));
  }
  for (int i = 0; i < 3; ++i) {
    absl::StatusOr<double> angle = ParseNumber(r, line.tokens[1 + i], "axis angle");
    if (!angle.ok()) return angle.status();
    bone->axis_angles[i] = *angle;
  }
  if (!ParseAxisOrder(line.tokens[4], &bone->axis_order)) {
    return r.Error(absl::StrCat("expected an axis order such as XYZ, found ", Quote(line.tokens[4])));
  }
  return absl::OkStatus();
}

absl::Status ParseBoneId(const LineReader& r) {
  if (absl::Status s = ExpectValueCount(r, 1); !s.ok()) return s;
  long long id;
  if (ParseInt(r.line().tokens[1], &id)) return absl::OkStatus();
  return r.Error(absl::StrCat("expected an integer bone id, found ", Quote(r.line().tokens[1])));
}

// One key line of a bone block (the id is checked, not kept).
absl::Status ParseBoneKey(LineReader& r, AsfSkeleton* asf, BoneDraft* draft) {
  const absl::string_view key = r.line().tokens[0];
  if (key == "id") return ParseBoneId(r);
  if (key == "name") return ParseBoneName(r, asf, &draft->bone);
  if (key == "axis") return ParseBoneAxis(r, &draft->bone);
  if (key == "direction") {
    absl::StatusOr<Eigen::Vector3d> v = ParseVector3(r);
    if (!v.ok()) return v.status();
    draft->direction = *v;
    return absl::OkStatus();
  }
  if (key == "length") {
    absl::StatusOr<double> v = ParseScalar(r);
    if (!v.ok()) return v.status();
    if (*v < 0) return r.Error(absl::StrCat("expected a length >= 0, found ", *v));
    draft->length = *v;
    return absl::OkStatus();
  }
  if (key == "dof") {
    absl::StatusOr<std::vector<Channel>> dofs = ParseDofList(r, absl::MakeSpan(r.line().tokens).subspan(1));
    if (!dofs.ok()) return dofs.status();
    draft->bone.dofs = *std::move(dofs);
    return absl::OkStatus();
  }
  if (key == "limits") {
    if (draft->bone.dofs.empty()) return r.Error("expected 'dof' before 'limits', found 'limits' first");
    return ParseLimits(r, draft->bone.dofs.size());
  }
  return r.Error(absl::StrCat("expected a bone key (id name direction length axis dof limits end), found ",
                              Quote(key)));
}

bool Contains(const std::vector<std::string>& list, absl::string_view item) {
  return std::find(list.begin(), list.end(), item) != list.end();
}

// One "begin" ... "end" block; the current line is "begin".
absl::Status ParseBone(LineReader& r, AsfSkeleton* asf) {
  const int begin_line = r.line().number;
  BoneDraft draft;
  while (true) {
    if (!r.Next()) {
      return r.Error(absl::StrCat("expected 'end' closing the bone begun at line ", begin_line,
                                  ", found end of file"));
    }
    const absl::string_view key = r.line().tokens[0];
    if (key == "end") break;
    if (IsSectionLine(r.line()) || key == "begin") {
      return r.Error(absl::StrCat("expected 'end' closing the bone begun at line ", begin_line, ", found ",
                                  Quote(key)));
    }
    if (Contains(draft.keys, key)) {
      return r.Error(absl::StrCat("expected each bone key once, found ", Quote(key), " again"));
    }
    draft.keys.emplace_back(key);
    if (absl::Status s = ParseBoneKey(r, asf, &draft); !s.ok()) return s;
  }
  for (const char* required : {"name", "direction", "length", "axis"}) {
    if (!Contains(draft.keys, required)) {
      return r.Error(absl::StrCat("expected '", required, "' in the bone begun at line ", begin_line,
                                  ", found 'end'"));
    }
  }
  draft.bone.vector = *draft.direction * *draft.length;
  if (!draft.bone.vector.allFinite()) {
    return r.Error(absl::StrCat("expected a finite bone vector (direction x length) in the bone begun at line ",
                                begin_line, ", found an overflow"));
  }
  asf->bones.push_back(std::move(draft.bone));
  return absl::OkStatus();
}

absl::Status ParseBoneData(LineReader& r, AsfSkeleton* asf, const ImportLimits& limits) {
  while (r.NextInSection()) {
    if (r.line().tokens[0] != "begin" || r.line().tokens.size() != 1) {
      return r.Error(absl::StrCat("expected 'begin' starting a bone, found ", Quote(r.line().text)));
    }
    if (static_cast<int>(asf->bones.size()) >= limits.max_joints) {
      return r.Error(absl::StrCat("expected at most ", limits.max_joints,
                                  " joints (ImportLimits::max_joints, root included), found more"));
    }
    if (absl::Status s = ParseBone(r, asf); !s.ok()) return s;
  }
  return absl::OkStatus();
}

absl::StatusOr<int> FindBone(const LineReader& r, const AsfSkeleton& asf, absl::string_view name) {
  const auto it = asf.index.find(name);
  if (it != asf.index.end()) return it->second;
  return r.Error(absl::StrCat("expected a bone defined in :bonedata, found ", Quote(name)));
}

// "parent child child ..." lines between "begin" and "end".
absl::Status ParseHierarchy(LineReader& r, AsfSkeleton* asf) {
  if (!r.Next()) return r.Error("expected 'begin' after :hierarchy, found end of file");
  if (r.line().tokens[0] != "begin" || r.line().tokens.size() != 1) {
    return r.Error(absl::StrCat("expected 'begin' after :hierarchy, found ", Quote(r.line().text)));
  }
  const int begin_line = r.line().number;
  while (true) {
    if (!r.Next()) {
      return r.Error(absl::StrCat("expected 'end' closing the :hierarchy begun at line ", begin_line,
                                  ", found end of file"));
    }
    const Line& line = r.line();
    if (line.tokens[0] == "end" && line.tokens.size() == 1) return absl::OkStatus();
    if (IsSectionLine(line)) {
      return r.Error(absl::StrCat("expected 'end' closing the :hierarchy begun at line ", begin_line,
                                  ", found ", Quote(line.tokens[0])));
    }
    if (line.tokens.size() < 2) {
      return r.Error(absl::StrCat("expected 'parent child ...', found only ", Quote(line.tokens[0])));
    }
    absl::StatusOr<int> parent = FindBone(r, *asf, line.tokens[0]);
    if (!parent.ok()) return parent.status();
    for (size_t i = 1; i < line.tokens.size(); ++i) {
      absl::StatusOr<int> child = FindBone(r, *asf, line.tokens[i]);
      if (!child.ok()) return child.status();
      AsfBone& c = asf->bones[*child];
      if (*child == 0) return r.Error("expected child bones, found 'root' (the root has no parent)");
      if (c.parent >= 0) {
        return r.Error(absl::StrCat("bone ", Quote(c.name), " already has parent ",
                                    Quote(asf->bones[c.parent].name), " (line ", c.parent_line, ")"));
      }
      c.parent = *parent;
      c.parent_line = line.number;
      asf->bones[*parent].children.push_back(*child);
    }
  }
}

absl::StatusOr<AsfSkeleton> ParseAsf(LineReader& r, const ImportLimits& limits) {
  AsfSkeleton asf;
  asf.bones.emplace_back();
  asf.bones[0].name = "root";
  asf.index.emplace("root", 0);
  std::vector<std::string> seen;
  while (r.Next()) {
    const std::string section(r.line().tokens[0]);
    if (!IsSectionLine(r.line())) {
      return r.Error(absl::StrCat("expected a section such as ':bonedata', found ", Quote(section)));
    }
    if (Contains(seen, section)) {
      return r.Error(absl::StrCat("expected each section once, found a second ", Quote(section)));
    }
    seen.push_back(section);
    absl::Status s;
    if (section == ":version" || section == ":name") {
      if (r.line().tokens.size() < 2) s = r.Error(absl::StrCat("expected a value after ", section));
    } else if (section == ":units") {
      s = ParseUnits(r, &asf);
    } else if (section == ":documentation") {
      SkipDocumentation(r);
    } else if (section == ":root") {
      asf.bones[0].line = r.line().number;
      s = ParseRoot(r, &asf);
    } else if (section == ":bonedata") {
      s = ParseBoneData(r, &asf, limits);
    } else if (section == ":hierarchy") {
      s = ParseHierarchy(r, &asf);
    } else {
      s = r.Error(absl::StrCat("expected :version :name :units :documentation :root :bonedata or "
                               ":hierarchy, found ", Quote(section)));
    }
    if (!s.ok()) return s;
  }
  if (!Contains(seen, ":root")) return r.Error("expected a :root section, found end of file");
  if (asf.bones.size() > 1 && !Contains(seen, ":hierarchy")) {
    return r.Error("expected a :hierarchy section, found end of file");
  }
  return asf;
}

// ---------------------------------------------------------------------------
// From the ASF to the Motion's skeleton

// How one joint's AMC values become its local rotation and translation.
struct JointPlan {
  int bone = 0;
  Eigen::Quaterniond axis = Eigen::Quaterniond::Identity();  // C
  Eigen::Quaterniond axis_inverse = Eigen::Quaterniond::Identity();
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  bool root = false;
};

// Rotations applied in `order`, first listed first: R = R[2]·R[1]·R[0].
Eigen::Quaterniond AppliedInOrder(const std::array<int, 3>& order, const Eigen::Vector3d& radians) {
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  for (int axis : order) q = AxisRotation(axis, radians[axis]) * q;
  return q;
}

// Bone indices in depth-first order, children in :hierarchy order. Iterative,
// so a 1000-deep chain cannot overflow the stack.
std::vector<int> DepthFirstOrder(const AsfSkeleton& asf) {
  std::vector<int> order;
  std::vector<int> stack = {0};
  while (!stack.empty()) {
    const int bone = stack.back();
    stack.pop_back();
    order.push_back(bone);
    const std::vector<int>& children = asf.bones[bone].children;
    stack.insert(stack.end(), children.rbegin(), children.rend());
  }
  return order;
}

absl::Status CheckAllReached(const LineReader& r, const AsfSkeleton& asf, const std::vector<int>& order) {
  std::vector<bool> reached(asf.bones.size(), false);
  for (int bone : order) reached[bone] = true;
  for (size_t b = 0; b < asf.bones.size(); ++b) {
    if (!reached[b]) {
      return r.ErrorAt(asf.bones[b].line,
                       absl::StrCat("expected bone ", Quote(asf.bones[b].name),
                                    " to be reachable from root through :hierarchy, found no path"));
    }
  }
  return absl::OkStatus();
}

Joint MakeJoint(const AsfSkeleton& asf, int bone_index, const std::vector<int>& joint_of_bone) {
  const AsfBone& bone = asf.bones[bone_index];
  Joint joint;
  joint.name = bone.name;
  joint.channels = bone.dofs;
  if (bone.parent >= 0) {
    joint.parent = joint_of_bone[bone.parent];
    joint.offset = asf.bones[bone.parent].vector;
  }
  if (bone_index != 0 && bone.children.empty()) joint.end_site = bone.vector;
  return joint;
}

JointPlan MakePlan(const AsfSkeleton& asf, int bone_index, const Joint& joint) {
  const AsfBone& bone = asf.bones[bone_index];
  JointPlan plan;
  plan.bone = bone_index;
  plan.axis = AppliedInOrder(bone.axis_order, bone.axis_angles * asf.angle_to_radians);
  plan.axis_inverse = plan.axis.conjugate();
  plan.offset = joint.offset;
  plan.root = bone_index == 0;
  return plan;
}

// ---------------------------------------------------------------------------
// The AMC motion

class AmcReader {
 public:
  AmcReader(LineReader& r, const AsfSkeleton& asf, std::vector<JointPlan> plans, size_t amc_bytes,
            const ImportLimits& limits, Motion* motion)
      : r_(r), asf_(asf), plans_(std::move(plans)), amc_bytes_(amc_bytes), limits_(limits), motion_(motion),
        values_(asf.bones.size()), seen_line_(asf.bones.size(), 0), angle_to_radians_(asf.angle_to_radians) {}

  absl::Status Read() {
    if (absl::Status s = ReadHeader(); !s.ok()) return s;
    const StopToken* stop = limits_.stop;
    while (r_.Next()) {
      if (stop != nullptr && stop->ShouldStop()) return stop->StopStatus("reading the AMC frames");
      const Line& line = r_.line();
      long long number;
      absl::Status s = line.tokens.size() == 1 && ParseInt(line.tokens[0], &number) ? StartFrame(number)
                                                                                     : ReadBoneLine();
      if (!s.ok()) return s;
    }
    if (!in_frame_) return r_.Error("expected at least one frame, found none");
    return FinishFrame(/*at_end=*/true);
  }

 private:
  // ":FULLY-SPECIFIED" and the angle unit, before the first frame.
  absl::Status ReadHeader() {
    while (r_.Next()) {
      const Line& line = r_.line();
      if (!IsSectionLine(line)) {
        r_.PutBack();
        break;
      }
      const std::string keyword = absl::AsciiStrToUpper(line.tokens[0]);
      if (keyword == ":DEGREES") {
        angle_to_radians_ = kDegToRad;
      } else if (keyword == ":RADIANS") {
        angle_to_radians_ = 1.0;
      } else if (keyword != ":FULLY-SPECIFIED") {
        return r_.Error(absl::StrCat("expected :FULLY-SPECIFIED, :DEGREES or :RADIANS, found ",
                                     Quote(line.tokens[0])));
      }
    }
    return absl::OkStatus();
  }

  absl::Status StartFrame(long long number) {
    if (in_frame_) {
      if (absl::Status s = FinishFrame(/*at_end=*/false); !s.ok()) return s;
    }
    if (motion_->num_frames == 0) {
      if (number < 0 || number > INT_MAX) {
        return r_.Error(absl::StrCat("expected a first frame number from 0 to ", INT_MAX, ", found ", number));
      }
      first_frame_ = number;
    } else if (number != first_frame_ + motion_->num_frames) {
      return r_.Error(absl::StrCat("expected frame number ", first_frame_ + motion_->num_frames, ", found ",
                                   number));
    }
    if (motion_->num_frames >= limits_.max_frames) {
      return r_.Error(absl::StrCat("expected at most ", limits_.max_frames,
                                   " frames (ImportLimits::max_frames), found more"));
    }
    if (absl::Status s = CheckSampleBudget(); !s.ok()) return s;
    in_frame_ = true;
    frame_number_ = number;
    frame_line_ = r_.line().number;
    std::fill(seen_line_.begin(), seen_line_.end(), 0);
    return absl::OkStatus();
  }

  // Called as a frame starts: the motion will hold one more frame.
  absl::Status CheckSampleBudget() const {
    const int64_t samples = (static_cast<int64_t>(motion_->num_frames) + 1) * static_cast<int64_t>(plans_.size());
    if (samples > limits_.max_joint_frames) {
      return r_.Error(absl::StrCat("expected at most ", limits_.max_joint_frames,
                                   " joint-frames (ImportLimits::max_joint_frames), found ", motion_->num_frames + 1,
                                   " frames of ", plans_.size(), " joints"));
    }
    if (static_cast<size_t>(samples) > amc_bytes_ / kMinAmcBytesPerSample) {
      return r_.Error(absl::StrCat("expected at least ", kMinAmcBytesPerSample,
                                   " bytes of AMC text per joint-frame, found ", amc_bytes_, " bytes for ",
                                   samples, " joint-frames (too many bones without dofs)"));
    }
    return absl::OkStatus();
  }

  absl::Status ReadBoneLine() {
    const Line& line = r_.line();
    if (!in_frame_) {
      return r_.Error(absl::StrCat("expected a frame number alone on its line, found ", Quote(line.tokens[0])));
    }
    const auto it = asf_.index.find(line.tokens[0]);
    if (it == asf_.index.end()) {
      return r_.Error(absl::StrCat("frame ", frame_number_, ": expected a bone named in the ASF, found ",
                                   Quote(line.tokens[0])));
    }
    const int bone = it->second;
    if (seen_line_[bone] != 0) {
      return r_.Error(absl::StrCat("frame ", frame_number_, ": expected each bone once, found ",
                                   Quote(line.tokens[0]), " again (first at line ", seen_line_[bone], ")"));
    }
    seen_line_[bone] = line.number;
    return ReadValues(bone);
  }

  absl::Status ReadValues(int bone) {
    const Line& line = r_.line();
    const std::vector<Channel>& dofs = asf_.bones[bone].dofs;
    if (line.tokens.size() - 1 != dofs.size()) {
      return r_.Error(absl::StrCat("frame ", frame_number_, ": bone ", Quote(line.tokens[0]), " expected ",
                                   dofs.size(), " values (", DofNames(dofs), "), found ", line.tokens.size() - 1));
    }
    for (size_t k = 0; k < dofs.size(); ++k) {
      if (!ParseFiniteDouble(line.tokens[1 + k], &values_[bone][k])) {
        return r_.Error(absl::StrCat("frame ", frame_number_, ": bone ", Quote(line.tokens[0]),
                                     " expected a finite number for ", DofName(dofs[k]), ", found ",
                                     Quote(line.tokens[1 + k])));
      }
    }
    return absl::OkStatus();
  }

  // Checks that the current frame had every bone with dofs, then stores it.
  // It ends at the end of the text or at the next frame's number (the current line).
  absl::Status FinishFrame(bool at_end) {
    for (const JointPlan& plan : plans_) {
      const AsfBone& bone = asf_.bones[plan.bone];
      if (bone.dofs.empty() || seen_line_[plan.bone] != 0) continue;
      const std::string message =
          absl::StrCat("frame ", frame_number_, " (line ", frame_line_, "): expected a line for bone ",
                       Quote(bone.name), ", found ", at_end ? "end of file" : "the next frame number");
      return r_.Error(message);
    }
    for (const JointPlan& plan : plans_) {
      if (!StoreJoint(plan)) {
        return r_.ErrorAt(seen_line_[plan.bone],
                          absl::StrCat("frame ", frame_number_, ": bone ", Quote(asf_.bones[plan.bone].name),
                                       " expected a finite translation, found an overflow"));
      }
    }
    ++motion_->num_frames;
    in_frame_ = false;
    return absl::OkStatus();
  }

  // L = C·M·C⁻¹; translation = offset + C·t (the root's t is global).
  // False if the translation overflows (huge offset plus huge dof values).
  bool StoreJoint(const JointPlan& plan) {
    const std::vector<Channel>& dofs = asf_.bones[plan.bone].dofs;
    Eigen::Quaterniond m = Eigen::Quaterniond::Identity();
    Eigen::Vector3d t = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < dofs.size(); ++k) {
      const double v = values_[plan.bone][k];
      if (IsRotation(dofs[k])) {
        m = AxisRotation(ChannelAxis(dofs[k]), v * angle_to_radians_) * m;
      } else {
        t[ChannelAxis(dofs[k])] = v;
      }
    }
    const Eigen::Vector3d translation = plan.offset + (plan.root ? t : plan.axis * t);
    if (!translation.allFinite()) return false;
    motion_->rotations.push_back((plan.axis * m * plan.axis_inverse).normalized());
    motion_->translations.push_back(translation);
    return true;
  }

  static std::string DofName(Channel dof) {
    std::string name = IsRotation(dof) ? "r" : "t";
    name += static_cast<char>('x' + ChannelAxis(dof));
    return name;
  }
  static std::string DofNames(const std::vector<Channel>& dofs) {
    return absl::StrJoin(dofs, " ", [](std::string* out, Channel c) { out->append(DofName(c)); });
  }

  LineReader& r_;
  const AsfSkeleton& asf_;
  const std::vector<JointPlan> plans_;  // in joint order
  const size_t amc_bytes_;
  const ImportLimits& limits_;
  Motion* motion_;
  std::vector<std::array<double, 6>> values_;  // per bone, the current frame's values in dof order
  std::vector<int> seen_line_;                 // per bone, its line in the current frame (0: none yet)
  double angle_to_radians_;
  bool in_frame_ = false;
  long long first_frame_ = 0;
  long long frame_number_ = 0;
  int frame_line_ = 0;
};

absl::Status CheckSize(absl::string_view file, size_t bytes, const ImportLimits& limits) {
  if (static_cast<int64_t>(bytes) <= limits.max_file_bytes) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(file, ": expected at most ", limits.max_file_bytes,
                                                 " bytes (ImportLimits::max_file_bytes), found ", bytes));
}

absl::Status CheckFps(double fps, const ImportLimits& limits) {
  if (std::isfinite(fps) && fps > 0 && 1 / fps >= limits.min_frame_time && 1 / fps <= limits.max_frame_time) {
    return absl::OkStatus();
  }
  return absl::InvalidArgumentError(absl::StrCat("expected fps from ", 1 / limits.max_frame_time, " to ",
                                                 1 / limits.min_frame_time, ", found ", fps));
}

}  // namespace

absl::StatusOr<Motion> ParseAsfAmc(absl::string_view asf_text, absl::string_view asf_file,
                                   absl::string_view amc_text, absl::string_view amc_file, double fps,
                                   const ImportLimits& limits) {
  if (absl::Status s = CheckFps(fps, limits); !s.ok()) return s;
  if (absl::Status s = CheckSize(asf_file, asf_text.size(), limits); !s.ok()) return s;
  if (absl::Status s = CheckSize(amc_file, amc_text.size(), limits); !s.ok()) return s;

  LineReader asf_reader(asf_text, asf_file);
  absl::StatusOr<AsfSkeleton> asf = ParseAsf(asf_reader, limits);
  if (!asf.ok()) return asf.status();
  const std::vector<int> order = DepthFirstOrder(*asf);
  if (absl::Status s = CheckAllReached(asf_reader, *asf, order); !s.ok()) return s;

  std::vector<int> joint_of_bone(asf->bones.size());
  std::vector<Joint> joints;
  std::vector<JointPlan> plans;
  for (int bone : order) {
    joint_of_bone[bone] = static_cast<int>(joints.size());
    joints.push_back(MakeJoint(*asf, bone, joint_of_bone));
    plans.push_back(MakePlan(*asf, bone, joints.back()));
  }
  absl::StatusOr<Skeleton> skeleton = Skeleton::Create(std::move(joints));
  if (!skeleton.ok()) return skeleton.status();

  Motion motion;
  motion.id = std::filesystem::path(std::string(amc_file)).stem().string();
  motion.source_path = std::string(amc_file);
  motion.format = "asf/amc";
  motion.fps = fps;
  motion.skeleton = *std::move(skeleton);
  LineReader amc_reader(amc_text, amc_file);
  AmcReader amc(amc_reader, *asf, std::move(plans), amc_text.size(), limits, &motion);
  if (absl::Status s = amc.Read(); !s.ok()) return s;
  return motion;
}

absl::StatusOr<Motion> ReadAsfAmcFiles(const std::string& asf_path, const std::string& amc_path, double fps,
                                       const ImportLimits& limits) {
  constexpr absl::string_view kLimitName = "ImportLimits::max_file_bytes";
  absl::StatusOr<std::string> asf = ReadFileToString(asf_path, limits.max_file_bytes, kLimitName);
  if (!asf.ok()) return asf.status();
  absl::StatusOr<std::string> amc = ReadFileToString(amc_path, limits.max_file_bytes, kLimitName);
  if (!amc.ok()) return amc.status();
  return ParseAsfAmc(*asf, asf_path, *amc, amc_path, fps, limits);
}

}  // namespace motionsearch
