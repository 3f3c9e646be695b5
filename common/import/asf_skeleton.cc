#include "common/import/asf_skeleton.h"

#include <algorithm>
#include <optional>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "absl/types/span.h"
#include "common/import/text_scanner.h"
#include "common/motion/rotation.h"

namespace motionsearch::acclaim {
namespace {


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

}  // namespace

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

absl::StatusOr<AsfJoints> MakeJoints(const LineReader& r, const AsfSkeleton& asf) {
  const std::vector<int> order = DepthFirstOrder(asf);
  if (absl::Status s = CheckAllReached(r, asf, order); !s.ok()) return s;
  std::vector<int> joint_of_bone(asf.bones.size());
  std::vector<Joint> joints;
  AsfJoints out;
  for (int bone : order) {
    joint_of_bone[bone] = static_cast<int>(joints.size());
    joints.push_back(MakeJoint(asf, bone, joint_of_bone));
    out.plans.push_back(MakePlan(asf, bone, joints.back()));
  }
  absl::StatusOr<Skeleton> skeleton = Skeleton::Create(std::move(joints));
  if (!skeleton.ok()) return skeleton.status();
  out.skeleton = *std::move(skeleton);
  return out;
}

}  // namespace motionsearch::acclaim
