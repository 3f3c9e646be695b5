#include "common/import/bvh_writer.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <system_error>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/motion/rotation.h"
#include "common/util/files.h"

namespace motionsearch {
namespace {

constexpr std::array<Channel, 3> kDefaultChannels = {Channel::kZrotation, Channel::kYrotation,
                                                     Channel::kXrotation};

// Appends `value` with exactly `decimals` digits after the point, the same
// in every locale. Values that round to zero are written without a sign, so
// that "-0.00000" never appears.
void AppendFixed(double value, int decimals, std::string* out) {
  char buf[400];  // room for the largest double in fixed notation
  const char* end = std::to_chars(buf, buf + sizeof(buf), value, std::chars_format::fixed, decimals).ptr;
  const char* begin = buf;
  if (*begin == '-' && std::all_of(begin + 1, end, [](char c) { return c == '0' || c == '.'; })) {
    ++begin;
  }
  out->append(begin, end);
}

void AppendVector(const Eigen::Vector3d& v, int decimals, std::string* out) {
  for (int i = 0; i < 3; ++i) {
    out->push_back(' ');
    AppendFixed(v[i], decimals, out);
  }
}

// How to produce one joint's channel values from its rotation and translation.
struct JointPlan {
  int joint = 0;
  std::vector<Channel> channels;
  // The rotation channels' axes completed to a proper Euler order (the axes
  // the joint lacks appended), and for each channel its slot in that order
  // (-1 for a position channel or a repeated rotation axis, which get 0).
  std::array<int, 3> euler_axes{};
  std::vector<int> euler_slot;
};

JointPlan MakePlan(const Joint& joint, int index) {
  JointPlan plan;
  plan.joint = index;
  if (joint.channels.empty()) {
    plan.channels.assign(kDefaultChannels.begin(), kDefaultChannels.end());
  } else {
    plan.channels = joint.channels;
  }
  std::array<bool, 3> used{};
  int n = 0;
  for (Channel c : plan.channels) {
    const int axis = ChannelAxis(c);
    if (IsRotation(c) && !used[axis]) {
      used[axis] = true;
      plan.euler_axes[n] = axis;
      plan.euler_slot.push_back(n++);
    } else {
      plan.euler_slot.push_back(-1);
    }
  }
  for (int axis = 0; axis < 3; ++axis) {
    if (!used[axis]) plan.euler_axes[n++] = axis;
  }
  return plan;
}

// Joint indices in depth-first order, children in index order: the order in
// which BVH nests them, and so the order of the values in each frame line.
void AppendDepthFirst(const std::vector<std::vector<int>>& children, int joint, std::vector<int>* order) {
  order->push_back(joint);
  for (int child : children[joint]) AppendDepthFirst(children, child, order);
}

std::vector<std::vector<int>> ChildrenOf(const Skeleton& skeleton) {
  std::vector<std::vector<int>> children(skeleton.num_joints());
  for (int j = 1; j < skeleton.num_joints(); ++j) children[skeleton.joint(j).parent].push_back(j);
  return children;
}

class HierarchyWriter {
 public:
  HierarchyWriter(const Skeleton& skeleton, const std::vector<JointPlan>& plans, int decimals, std::string* out)
      : skeleton_(skeleton), children_(ChildrenOf(skeleton)), plans_(plans), decimals_(decimals), out_(out) {}

  void Write(int joint, int depth) {
    const Joint& j = skeleton_.joint(joint);
    Line(depth, absl::StrCat(depth == 0 ? "ROOT " : "JOINT ", j.name));
    Line(depth, "{");
    Offset(depth + 1, j.offset);
    std::string channels = absl::StrCat("CHANNELS ", plans_[joint].channels.size());
    for (Channel c : plans_[joint].channels) absl::StrAppend(&channels, " ", ChannelName(c));
    Line(depth + 1, channels);
    for (int child : children_[joint]) Write(child, depth + 1);
    if (j.end_site) {
      Line(depth + 1, "End Site");
      Line(depth + 1, "{");
      Offset(depth + 2, *j.end_site);
      Line(depth + 1, "}");
    }
    Line(depth, "}");
  }

 private:
  void Line(int depth, absl::string_view text) {
    out_->append(depth, '\t');
    absl::StrAppend(out_, text, "\n");
  }
  void Offset(int depth, const Eigen::Vector3d& v) {
    out_->append(depth, '\t');
    out_->append("OFFSET");
    AppendVector(v, decimals_, out_);
    out_->push_back('\n');
  }

  const Skeleton& skeleton_;
  const std::vector<std::vector<int>> children_;
  const std::vector<JointPlan>& plans_;
  const int decimals_;
  std::string* out_;
};

void AppendFrame(const Motion& motion, int frame, const std::vector<int>& order,
                 const std::vector<JointPlan>& plans, int decimals, std::string* out) {
  bool first = true;
  for (int joint : order) {
    const JointPlan& plan = plans[joint];
    const Eigen::Vector3d euler = QuaternionToEuler(plan.euler_axes, motion.rotation(frame, joint));
    // Position channels add to the offset, so write what the offset lacks.
    const Eigen::Vector3d position = motion.translation(frame, joint) - motion.skeleton.joint(joint).offset;
    for (size_t i = 0; i < plan.channels.size(); ++i) {
      const Channel c = plan.channels[i];
      double value = 0;
      if (!IsRotation(c)) {
        value = position[ChannelAxis(c)];
      } else if (plan.euler_slot[i] >= 0) {
        value = euler[plan.euler_slot[i]];
      }
      if (!first) out->push_back(' ');
      first = false;
      AppendFixed(value, decimals, out);
    }
  }
  out->push_back('\n');
}

// The shortest text that reads back as exactly 1/fps, so that 1 / Frame Time
// gives back 120, 60 or 30 exactly instead of 119.99998.
std::string FrameTimeText(double fps) {
  char buf[64];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof(buf), fps > 0 ? 1.0 / fps : 0.0);
  return ec == std::errc() ? std::string(buf, end) : "0";
}

}  // namespace

std::vector<int> BvhJointOrder(const Skeleton& skeleton) {
  std::vector<int> order;
  if (skeleton.num_joints() > 0) AppendDepthFirst(ChildrenOf(skeleton), 0, &order);
  return order;
}

std::string WriteBvh(const Motion& motion, int decimals) {
  // Beyond 17 digits a double has nothing more to say.
  decimals = std::clamp(decimals, 0, 17);
  const Skeleton& skeleton = motion.skeleton;
  std::string out;
  if (skeleton.num_joints() == 0) return out;

  std::vector<JointPlan> plans;
  plans.reserve(skeleton.num_joints());
  for (int j = 0; j < skeleton.num_joints(); ++j) plans.push_back(MakePlan(skeleton.joint(j), j));
  const std::vector<int> order = BvhJointOrder(skeleton);

  // Each value takes about decimals + 5 characters.
  size_t values = 0;
  for (const JointPlan& p : plans) values += p.channels.size();
  out.reserve(4096 + static_cast<size_t>(motion.num_frames) * values * (decimals + 5));

  out.append("HIERARCHY\n");
  HierarchyWriter(skeleton, plans, decimals, &out).Write(0, 0);
  absl::StrAppend(&out, "MOTION\nFrames: ", motion.num_frames, "\nFrame Time: ", FrameTimeText(motion.fps), "\n");
  for (int f = 0; f < motion.num_frames; ++f) AppendFrame(motion, f, order, plans, decimals, &out);
  return out;
}

absl::Status WriteBvhFile(const Motion& motion, const std::string& path, int decimals) {
  return WriteFileAtomically(path, WriteBvh(motion, decimals));
}

}  // namespace motionsearch
