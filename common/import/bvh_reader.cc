#include "common/import/bvh_reader.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <numbers>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/import/text_scanner.h"
#include "common/util/files.h"

namespace motionsearch {
namespace {

// Deeper hierarchies are not skeletons; the bound also keeps the recursion shallow.
constexpr int kMaxDepth = 256;
constexpr int kMaxChannelsPerJoint = 6;
constexpr double kHalfDegreeToRadians = std::numbers::pi / 360.0;
constexpr absl::string_view kUtf8Bom = "\xEF\xBB\xBF";

// A token for an error message: quoted, escaped, cut short; empty means the
// text ran out (`at_end` says whether of the line or of the file).
std::string Found(absl::string_view token, absl::string_view at_end = "end of file") {
  if (token.empty()) return std::string(at_end);
  return absl::StrCat("'", absl::CHexEscape(token.substr(0, 40)), token.size() > 40 ? "...'" : "'");
}
std::string FoundOnLine(absl::string_view token) { return Found(token, "end of line"); }

std::optional<Channel> ParseChannelName(absl::string_view name) {
  for (Channel c : {Channel::kXposition, Channel::kYposition, Channel::kZposition, Channel::kXrotation,
                    Channel::kYrotation, Channel::kZrotation}) {
    if (name == ChannelName(c)) return c;
  }
  return std::nullopt;
}

// How one joint turns its slice of a frame line into a translation and a
// rotation, worked out once from the channel list so frames need no lookups.
struct JointPlan {
  Eigen::Vector3d offset;
  int first_value = 0;                               // index of the joint's first channel in a frame line
  std::array<int8_t, 3> position_value{-1, -1, -1};  // per axis X, Y, Z: value index in the slice, or -1
  int num_rotations = 0;
  std::array<int8_t, 3> rotation_axis{};   // in listed order
  std::array<int8_t, 3> rotation_value{};  // value index in the slice
};

std::vector<JointPlan> MakePlans(const Skeleton& skeleton) {
  std::vector<JointPlan> plans(skeleton.num_joints());
  int first = 0;
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const Joint& joint = skeleton.joint(j);
    JointPlan& plan = plans[j];
    plan.offset = joint.offset;
    plan.first_value = first;
    for (int k = 0; k < static_cast<int>(joint.channels.size()); ++k) {
      const Channel c = joint.channels[k];
      if (IsRotation(c)) {
        plan.rotation_axis[plan.num_rotations] = static_cast<int8_t>(ChannelAxis(c));
        plan.rotation_value[plan.num_rotations] = static_cast<int8_t>(k);
        ++plan.num_rotations;
      } else {
        plan.position_value[ChannelAxis(c)] = static_cast<int8_t>(k);
      }
    }
    first += static_cast<int>(joint.channels.size());
  }
  return plans;
}

// EulerToQuaternion for the joint's listed rotation channels, written out:
// each factor is an axis rotation (two non-zero components), so the
// right-multiplication q·(cos h + sin h·e_a) needs only a few products.
Eigen::Quaterniond ComposeRotations(const JointPlan& plan, const double* values) {
  static constexpr int kNext[3] = {1, 2, 0};
  static constexpr int kPrev[3] = {2, 0, 1};
  double w = 1;
  double v[3] = {0, 0, 0};
  for (int k = 0; k < plan.num_rotations; ++k) {
    const double half = values[plan.rotation_value[k]] * kHalfDegreeToRadians;
    const double s = std::sin(half);
    const double c = std::cos(half);
    const int a = plan.rotation_axis[k], b = kNext[a], d = kPrev[a];
    const double va = v[a], vb = v[b], vd = v[d];
    v[a] = c * va + s * w;
    v[b] = c * vb + s * vd;
    v[d] = c * vd - s * vb;
    w = c * w - s * va;
  }
  return Eigen::Quaterniond(w, v[0], v[1], v[2]);
}

// "joint 'Hips' Zrotation" for value `index` of a frame line. Only on the
// error path, so a linear walk over the channel lists is fine.
std::string DescribeValue(const Skeleton& skeleton, int index) {
  for (const Joint& joint : skeleton.joints()) {
    if (index < static_cast<int>(joint.channels.size())) {
      return absl::StrCat("joint '", joint.name, "' ", ChannelName(joint.channels[index]));
    }
    index -= static_cast<int>(joint.channels.size());
  }
  return "no channel";
}

class BvhParser {
 public:
  BvhParser(absl::string_view text, absl::string_view file, const ImportLimits& limits)
      : text_(text), file_(file), scanner_(text, file), limits_(limits) {}

  absl::StatusOr<Motion> Parse();
  absl::StatusOr<BvhHeader> ParseHeader();

 private:
  absl::Status ParseHierarchy();
  absl::Status ParseJoint(absl::string_view keyword, int parent, int depth);
  absl::Status ParseJointBody(int index, int depth);
  absl::Status ParseOffset(absl::string_view owner, Eigen::Vector3d* offset);
  absl::Status ParseChannels(int index);
  absl::Status ParseEndSite(int index);
  absl::Status ParseMotionHeader(int* num_frames, double* frame_time);
  absl::Status ParseFrames(int num_frames, Motion* motion);
  absl::Status ReadFrameLine(const Skeleton& skeleton, int frame, int num_frames, absl::Span<double> values);
  absl::Status ExpectToken(absl::string_view expected, absl::string_view context);
  absl::Status ExpectEndOfLine(absl::string_view context);

  absl::string_view text_;
  absl::string_view file_;
  TextScanner scanner_;
  const ImportLimits& limits_;
  std::vector<Joint> joints_;
  absl::flat_hash_map<absl::string_view, int> joint_lines_;  // name -> line it was declared on
  int num_channels_ = 0;
};

absl::StatusOr<Motion> BvhParser::Parse() {
  if (absl::Status s = ParseHierarchy(); !s.ok()) return s;
  int num_frames = 0;
  double frame_time = 0;
  if (absl::Status s = ParseMotionHeader(&num_frames, &frame_time); !s.ok()) return s;

  absl::StatusOr<Skeleton> skeleton = Skeleton::Create(std::move(joints_));
  if (!skeleton.ok()) return scanner_.Error(skeleton.status().message());
  Motion motion;
  motion.id = std::filesystem::path(std::string(file_)).stem().string();
  motion.source_path = std::string(file_);
  motion.format = "bvh";
  motion.skeleton = *std::move(skeleton);
  motion.fps = 1.0 / frame_time;
  motion.num_frames = num_frames;
  if (absl::Status s = ParseFrames(num_frames, &motion); !s.ok()) return s;
  return motion;
}

absl::StatusOr<BvhHeader> BvhParser::ParseHeader() {
  if (absl::Status s = ParseHierarchy(); !s.ok()) return s;
  BvhHeader header;
  if (absl::Status s = ParseMotionHeader(&header.frames, &header.frame_time); !s.ok()) return s;
  header.joints = static_cast<int>(joints_.size());
  header.channels = num_channels_;
  return header;
}

absl::Status BvhParser::ExpectToken(absl::string_view expected, absl::string_view context) {
  const absl::string_view token = scanner_.NextToken();
  if (token == expected) return absl::OkStatus();
  return scanner_.Error(absl::StrCat("expected '", expected, "' ", context, ", found ", Found(token)));
}

absl::Status BvhParser::ExpectEndOfLine(absl::string_view context) {
  if (scanner_.AtEndOfLine()) return absl::OkStatus();
  const absl::string_view token = scanner_.NextTokenOnLine();
  return scanner_.Error(absl::StrCat("expected end of line ", context, ", found ", Found(token)));
}

absl::Status BvhParser::ParseHierarchy() {
  if (absl::Status s = ExpectToken("HIERARCHY", "at the start of the file"); !s.ok()) return s;
  if (absl::Status s = ExpectToken("ROOT", "after HIERARCHY"); !s.ok()) return s;
  if (absl::Status s = ParseJoint("ROOT", -1, 1); !s.ok()) return s;
  // Also catches a second ROOT and a '}' too many.
  if (absl::Status s = ExpectToken("MOTION", "after the root joint's closing '}'"); !s.ok()) return s;
  if (num_channels_ == 0) return scanner_.Error("expected at least one channel in the hierarchy, found none");
  return absl::OkStatus();
}

// After ROOT or JOINT: the name on the same line, then the braced body.
absl::Status BvhParser::ParseJoint(absl::string_view keyword, int parent, int depth) {
  const absl::string_view name = scanner_.NextTokenOnLine();
  if (name.empty()) {
    return scanner_.Error(absl::StrCat("expected a joint name after ", keyword, ", found end of line"));
  }
  if (static_cast<int>(joints_.size()) >= limits_.max_joints) {
    return scanner_.Error(absl::StrCat("expected at most ", limits_.max_joints,
                                       " joints (ImportLimits::max_joints), found more at joint ", Found(name)));
  }
  if (depth > kMaxDepth) {
    return scanner_.Error(absl::StrCat("expected joints nested at most ", kMaxDepth, " deep, found joint ", Found(name),
                                       " at depth ", depth));
  }
  if (auto [it, inserted] = joint_lines_.try_emplace(name, scanner_.line()); !inserted) {
    return scanner_.Error(absl::StrCat("expected a unique joint name, found ", Found(name),
                                       " again (first declared on line ", it->second, ")"));
  }
  Joint joint;
  joint.name = std::string(name);
  joint.parent = parent;
  joints_.push_back(std::move(joint));
  return ParseJointBody(static_cast<int>(joints_.size()) - 1, depth);
}

// '{' OFFSET CHANNELS, then child joints and at most one End Site, then '}'.
// OFFSET and CHANNELS come first because frame values follow declaration order.
absl::Status BvhParser::ParseJointBody(int index, int depth) {
  // A copy: joints_ grows (and moves) while the children are parsed.
  const std::string name = joints_[index].name;
  const std::string context = absl::StrCat("in joint '", name, "'");
  if (absl::Status s = ExpectToken("{", absl::StrCat("after joint '", name, "'")); !s.ok()) return s;
  if (absl::Status s = ExpectToken("OFFSET", context); !s.ok()) return s;
  if (absl::Status s = ParseOffset(absl::StrCat("joint '", name, "'"), &joints_[index].offset); !s.ok()) return s;
  if (absl::Status s = ExpectToken("CHANNELS", absl::StrCat("after OFFSET ", context)); !s.ok()) return s;
  if (absl::Status s = ParseChannels(index); !s.ok()) return s;
  while (true) {
    const absl::string_view token = scanner_.NextToken();
    if (token == "}") return absl::OkStatus();
    absl::Status s;
    if (token == "JOINT") {
      s = ParseJoint("JOINT", index, depth + 1);
    } else if (token == "End") {
      s = ParseEndSite(index);
    } else {
      s = scanner_.Error(absl::StrCat("expected JOINT, End Site or '}' ", context, ", found ", Found(token)));
    }
    if (!s.ok()) return s;
  }
}

// The three numbers after OFFSET, alone on their line.
absl::Status BvhParser::ParseOffset(absl::string_view owner, Eigen::Vector3d* offset) {
  static constexpr const char* kAxisNames[3] = {"x", "y", "z"};
  for (int axis = 0; axis < 3; ++axis) {
    absl::StatusOr<double> v = scanner_.NextDoubleOnLine(absl::StrCat("OFFSET ", kAxisNames[axis], " of ", owner));
    if (!v.ok()) return v.status();
    (*offset)[axis] = *v;
  }
  return ExpectEndOfLine(absl::StrCat("after the 3 OFFSET values of ", owner));
}

// CHANNELS n name1 .. namen, alone on their line; distinct names.
absl::Status BvhParser::ParseChannels(int index) {
  Joint& joint = joints_[index];
  const absl::string_view count_token = scanner_.NextTokenOnLine();
  long long count = -1;
  if (!ParseInt(count_token, &count) || count < 0 || count > kMaxChannelsPerJoint) {
    return scanner_.Error(absl::StrCat("expected a channel count from 0 to ", kMaxChannelsPerJoint,
                                       " after CHANNELS in joint '", joint.name, "', found ",
                                       FoundOnLine(count_token)));
  }
  for (int k = 0; k < count; ++k) {
    const absl::string_view token = scanner_.NextTokenOnLine();
    if (token.empty()) {
      return scanner_.Error(absl::StrCat("expected ", count, " channel names after CHANNELS ", count, " in joint '",
                                         joint.name, "', found only ", k));
    }
    const std::optional<Channel> channel = ParseChannelName(token);
    if (!channel) {
      return scanner_.Error(absl::StrCat(
          "expected a channel name (Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation) in joint '",
          joint.name, "', found ", Found(token)));
    }
    if (std::find(joint.channels.begin(), joint.channels.end(), *channel) != joint.channels.end()) {
      return scanner_.Error(
          absl::StrCat("expected distinct channels in joint '", joint.name, "', found ", Found(token), " twice"));
    }
    joint.channels.push_back(*channel);
  }
  num_channels_ += static_cast<int>(count);
  return ExpectEndOfLine(
      absl::StrCat("after CHANNELS ", count, " and its ", count, " names in joint '", joint.name, "'"));
}

// After "End": "Site" on the same line, then '{' OFFSET '}'.
absl::Status BvhParser::ParseEndSite(int index) {
  const std::string owner = absl::StrCat("the End Site of joint '", joints_[index].name, "'");
  const absl::string_view site = scanner_.NextTokenOnLine();
  if (site != "Site") {
    return scanner_.Error(
        absl::StrCat("expected 'Site' after 'End' in joint '", joints_[index].name, "', found ", FoundOnLine(site)));
  }
  if (joints_[index].end_site) {
    return scanner_.Error(
        absl::StrCat("expected at most one End Site in joint '", joints_[index].name, "', found a second"));
  }
  if (absl::Status s = ExpectToken("{", absl::StrCat("after End Site in joint '", joints_[index].name, "'")); !s.ok()) {
    return s;
  }
  if (absl::Status s = ExpectToken("OFFSET", absl::StrCat("in ", owner)); !s.ok()) return s;
  Eigen::Vector3d offset;
  if (absl::Status s = ParseOffset(owner, &offset); !s.ok()) return s;
  joints_[index].end_site = offset;
  return ExpectToken("}", absl::StrCat("closing ", owner));
}

// "Frames: n" and "Frame Time: t", each on its own line, checked against the limits.
absl::Status BvhParser::ParseMotionHeader(int* num_frames, double* frame_time) {
  if (absl::Status s = ExpectToken("Frames:", "after MOTION"); !s.ok()) return s;
  const absl::string_view count_token = scanner_.NextTokenOnLine();
  long long count = 0;
  if (!ParseInt(count_token, &count) || count <= 0) {
    return scanner_.Error(
        absl::StrCat("expected a positive frame count after Frames:, found ", FoundOnLine(count_token)));
  }
  if (count > limits_.max_frames) {
    return scanner_.Error(absl::StrCat("expected at most ", limits_.max_frames,
                                       " frames (ImportLimits::max_frames), found Frames: ", count));
  }
  if (count * static_cast<long long>(joints_.size()) > limits_.max_joint_frames) {
    return scanner_.Error(absl::StrCat("expected at most ", limits_.max_joint_frames,
                                       " joint-frames (ImportLimits::max_joint_frames), found ", count,
                                       " frames of ", joints_.size(), " joints"));
  }
  if (absl::Status s = ExpectEndOfLine("after the frame count"); !s.ok()) return s;

  const absl::string_view frame = scanner_.NextToken();
  const absl::string_view time = frame == "Frame" ? scanner_.NextTokenOnLine() : absl::string_view();
  if (frame != "Frame" || time != "Time:") {
    return scanner_.Error(absl::StrCat("expected 'Frame Time:' after the Frames: line, found ",
                                       Found(absl::StrCat(frame, frame == "Frame" ? " " : "", time))));
  }
  absl::StatusOr<double> t = scanner_.NextDoubleOnLine("the Frame Time in seconds");
  if (!t.ok()) return t.status();
  if (*t < limits_.min_frame_time || *t > limits_.max_frame_time) {
    return scanner_.Error(absl::StrCat("expected a Frame Time from ", limits_.min_frame_time, " to ",
                                       limits_.max_frame_time, " seconds (ImportLimits), found ", *t));
  }
  if (absl::Status s = ExpectEndOfLine("after the Frame Time"); !s.ok()) return s;
  scanner_.ConsumeLine();
  *num_frames = static_cast<int>(count);
  *frame_time = *t;
  return absl::OkStatus();
}

absl::Status BvhParser::ParseFrames(int num_frames, Motion* motion) {
  const int num_joints = motion->skeleton.num_joints();
  const std::vector<JointPlan> plans = MakePlans(motion->skeleton);
  // A frame line of n values takes at least 2n bytes, so the text bounds the
  // frame count whatever the Frames: line claims.
  const size_t fit = (text_.size() + 1) / (2 * static_cast<size_t>(num_channels_));
  const size_t reserve = std::min(static_cast<size_t>(num_frames), fit) * num_joints;
  motion->rotations.reserve(reserve);
  motion->translations.reserve(reserve);

  std::vector<double> values(num_channels_);
  const StopToken* stop = limits_.stop;
  for (int f = 0; f < num_frames; ++f) {
    if (stop != nullptr && stop->ShouldStop()) return stop->StopStatus("reading the BVH frames");
    if (absl::Status s = ReadFrameLine(motion->skeleton, f, num_frames, absl::MakeSpan(values)); !s.ok()) {
      return s;
    }
    for (const JointPlan& plan : plans) {
      const double* v = values.data() + plan.first_value;
      Eigen::Vector3d t = plan.offset;
      for (int axis = 0; axis < 3; ++axis) {
        if (plan.position_value[axis] >= 0) t[axis] += v[plan.position_value[axis]];
      }
      motion->translations.push_back(t);
      motion->rotations.push_back(ComposeRotations(plan, v));
    }
  }
  scanner_.SkipWhitespace();
  if (!scanner_.AtEnd()) {
    return scanner_.Error(absl::StrCat("expected end of file after the ", num_frames,
                                       " frames declared by Frames:, found ", Found(scanner_.NextTokenOnLine())));
  }
  return absl::OkStatus();
}

// One frame: exactly values.size() finite numbers on one line.
absl::Status BvhParser::ReadFrameLine(const Skeleton& skeleton, int frame, int num_frames, absl::Span<double> values) {
  if (scanner_.AtEnd()) {
    return scanner_.Error(absl::StrCat("expected frame ", frame + 1, " of ", num_frames, " (Frames: ", num_frames,
                                       "), found end of file"));
  }
  const size_t n = scanner_.ReadDoublesOnLine(values);
  if (n < values.size()) {
    if (!scanner_.AtEndOfLine()) {
      return scanner_.Error(absl::StrCat("expected a finite number for value ", n + 1, " of frame ", frame + 1, " (",
                                         DescribeValue(skeleton, static_cast<int>(n)), "), found ",
                                         Found(scanner_.NextTokenOnLine())));
    }
    return scanner_.Error(absl::StrCat("expected ", values.size(), " values in frame ", frame + 1, ", found ", n,
                                       scanner_.AtEnd() ? " before end of file" : ""));
  }
  if (!scanner_.AtEndOfLine()) {
    return scanner_.Error(absl::StrCat("expected ", values.size(), " values in frame ", frame + 1,
                                       ", found more: ", Found(scanner_.NextTokenOnLine())));
  }
  scanner_.ConsumeLine();
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Motion> ParseBvh(absl::string_view text, absl::string_view file, const ImportLimits& limits) {
  if (static_cast<int64_t>(text.size()) > limits.max_file_bytes) {
    return absl::InvalidArgumentError(absl::StrCat(file, ": expected at most ", limits.max_file_bytes,
                                                   " bytes (ImportLimits::max_file_bytes), found ", text.size()));
  }
  // Editors on Windows may prefix a byte-order mark; it carries no meaning here.
  if (absl::StartsWith(text, kUtf8Bom)) text.remove_prefix(kUtf8Bom.size());
  return BvhParser(text, file, limits).Parse();
}

absl::StatusOr<BvhHeader> ParseBvhHeader(absl::string_view text, absl::string_view file, const ImportLimits& limits) {
  if (static_cast<int64_t>(text.size()) > limits.max_file_bytes) {
    return absl::InvalidArgumentError(absl::StrCat(file, ": expected at most ", limits.max_file_bytes,
                                                   " bytes (ImportLimits::max_file_bytes), found ", text.size()));
  }
  if (absl::StartsWith(text, kUtf8Bom)) text.remove_prefix(kUtf8Bom.size());
  return BvhParser(text, file, limits).ParseHeader();
}

absl::StatusOr<Motion> ReadBvhFile(const std::string& path, const ImportLimits& limits) {
  absl::StatusOr<std::string> text = ReadFileToString(path, limits.max_file_bytes, "ImportLimits::max_file_bytes");
  if (!text.ok()) return text.status();
  return ParseBvh(*text, path, limits);
}

}  // namespace motionsearch
