#include "common/body/rerig.h"

#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <set>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/random.h"

namespace motionsearch::rerig {
namespace {

// The conventions' names per slot (kSlots order of rig_map.cc); "" where the
// convention has no such joint.
struct SlotNames {
  absl::string_view mixamo;
  absl::string_view unreal;
  absl::string_view humanik;
};
constexpr std::array<SlotNames, kNumSlots> kSlotNames = {{
    {"mixamorig:Neck", "neck_01", "Neck"},
    {"", "neck_02", "Neck1"},
    {"mixamorig:Head", "head", "Head"},
    {"mixamorig:Hips", "pelvis", "Hips"},
    {"mixamorig:Spine", "spine_01", "Spine"},
    {"mixamorig:Spine1", "spine_02", "Spine1"},
    {"mixamorig:Spine2", "spine_03", "Spine2"},
    {"mixamorig:LeftShoulder", "clavicle_l", "LeftShoulder"},
    {"mixamorig:LeftArm", "upperarm_l", "LeftArm"},
    {"mixamorig:LeftForeArm", "lowerarm_l", "LeftForeArm"},
    {"mixamorig:LeftHand", "hand_l", "LeftHand"},
    {"mixamorig:LeftHandIndex1", "index_01_l", "LeftHandIndex1"},
    {"mixamorig:LeftHandThumb1", "thumb_01_l", "LeftHandThumb1"},
    {"mixamorig:RightShoulder", "clavicle_r", "RightShoulder"},
    {"mixamorig:RightArm", "upperarm_r", "RightArm"},
    {"mixamorig:RightForeArm", "lowerarm_r", "RightForeArm"},
    {"mixamorig:RightHand", "hand_r", "RightHand"},
    {"mixamorig:RightHandIndex1", "index_01_r", "RightHandIndex1"},
    {"mixamorig:RightHandThumb1", "thumb_01_r", "RightHandThumb1"},
    {"mixamorig:LeftUpLeg", "thigh_l", "LeftUpLeg"},
    {"mixamorig:LeftLeg", "calf_l", "LeftLeg"},
    {"mixamorig:LeftFoot", "foot_l", "LeftFoot"},
    {"mixamorig:LeftToeBase", "ball_l", "LeftToeBase"},
    {"mixamorig:RightUpLeg", "thigh_r", "RightUpLeg"},
    {"mixamorig:RightLeg", "calf_r", "RightLeg"},
    {"mixamorig:RightFoot", "foot_r", "RightFoot"},
    {"mixamorig:RightToeBase", "ball_r", "RightToeBase"},
}};

// The limb bones that get twist joints: the bone ending at the first joint
// of `far_slot` runs from the last joint of the slot before it.
constexpr std::array<absl::string_view, 8> kTwistFarSlots = {
    "left_forearm", "left_wrist", "right_forearm", "right_wrist", "left_shin", "left_foot", "right_shin", "right_foot"};
// Unreal's own twist names for the near slot's bone, by far slot.
constexpr std::array<absl::string_view, 8> kUnrealTwist = {"upperarm_twist", "lowerarm_twist", "upperarm_twist",
                                                           "lowerarm_twist", "thigh_twist",    "calf_twist",
                                                           "thigh_twist",    "calf_twist"};

constexpr double kDeg = std::numbers::pi / 180;

const std::vector<Channel> kRotationZyx = {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
const std::vector<Channel> kPositionXyz = {Channel::kXposition, Channel::kYposition, Channel::kZposition};

enum class Limb { kArms, kLegs, kSpine, kHead };

Limb LimbOfSlot(int slot) {
  switch (SlotLeaf(slot)) {
    case BodyNode::kHead:
      return Limb::kHead;
    case BodyNode::kTorso:
      return Limb::kSpine;
    case BodyNode::kLeftArm:
    case BodyNode::kLeftHand:
    case BodyNode::kRightArm:
    case BodyNode::kRightHand:
      return Limb::kArms;
    default:
      return Limb::kLegs;
  }
}

double LimbFactor(const BoneLengths& l, Limb limb) {
  switch (limb) {
    case Limb::kArms:
      return l.arms;
    case Limb::kLegs:
      return l.legs;
    case Limb::kSpine:
      return l.spine;
    case Limb::kHead:
      return l.head;
  }
  return 1;
}

bool IsLeftSlot(int slot) { return absl::StartsWith(SlotName(slot), "left_"); }

// The prefix of the joints a convention has no name for.
std::string ExtraPrefix(Naming naming) {
  switch (naming) {
    case Naming::kMixamo:
      return "mixamorig:Extra_";
    case Naming::kUnreal:
      return "extra_";
    case Naming::kHumanIk:
      return "Extra_";
    default:
      return "";
  }
}

// The convention's name for the last joint of a slot's chain, or "".
std::string ConventionName(Naming naming, int slot) {
  switch (naming) {
    case Naming::kMixamo:
      return std::string(kSlotNames[slot].mixamo);
    case Naming::kUnreal:
      return std::string(kSlotNames[slot].unreal);
    case Naming::kHumanIk:
      return std::string(kSlotNames[slot].humanik);
    default:
      return "";
  }
}

// Names of the new skeleton, kept unique: a name already taken gets a number.
class NameBook {
 public:
  std::string Take(std::string name) {
    std::string unique = name;
    for (int n = 2; taken_.contains(unique); ++n) unique = absl::StrCat(name, "_", n);
    taken_.insert(unique);
    return unique;
  }

 private:
  std::set<std::string> taken_;
};

// Per source joint, the names the new rig gives it.
std::vector<std::string> SourceJointNames(const Skeleton& skeleton, const ResolvedRig& rig, const RerigSpec& spec) {
  std::vector<std::string> names(skeleton.num_joints());
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const std::string& own = skeleton.joint(j).name;
    if (spec.naming == Naming::kKeep) {
      names[j] = own;
    } else if (spec.naming == Naming::kRandom) {
      const uint64_t h = Mix64(Mix64(spec.seed) ^ HashString(own));
      names[j] = absl::StrFormat("b%012x", h >> 16);
    } else {
      names[j] = ExtraPrefix(spec.naming) + own;
    }
  }
  if (spec.naming == Naming::kKeep || spec.naming == Naming::kRandom) return names;
  for (int slot = 0; slot < kNumSlots; ++slot) {
    const std::vector<int>& chain = rig.chains[slot];
    const std::string name = ConventionName(spec.naming, slot);
    if (!chain.empty() && !name.empty()) names[chain.back()] = name;
  }
  return names;
}

// The name of a joint added after `base` (the new name of the joint it hangs from).
std::string AddedName(const RerigSpec& spec, const std::string& base, absl::string_view what, int far_index) {
  if (spec.naming == Naming::kUnreal && far_index >= 0) {
    return absl::StrCat(kUnrealTwist[far_index], what == "twist" ? "_01" : "_02",
                        IsLeftSlot(*SlotFromName(kTwistFarSlots[far_index])) ? "_l" : "_r");
  }
  if (spec.naming == Naming::kRandom) {
    return absl::StrFormat("b%012x", Mix64(HashString(base) ^ HashString(what)) >> 16);
  }
  return absl::StrCat(base, "_", what);
}

// World direction of the bone from joint j toward its main child (the
// child with the longest offset, else its end site), in the source's rest
// pose, where every joint's world frame is the identity.
std::optional<Eigen::Vector3d> MainBone(const Skeleton& skeleton, const std::vector<std::vector<int>>& children,
                                        int j) {
  Eigen::Vector3d best = Eigen::Vector3d::Zero();
  for (int c : children[j]) {
    if (skeleton.joint(c).offset.norm() > best.norm()) best = skeleton.joint(c).offset;
  }
  if (best.norm() < 1e-9 && skeleton.joint(j).end_site) best = *skeleton.joint(j).end_site;
  if (best.norm() < 1e-9) return std::nullopt;
  return best.normalized();
}

// R_j per source joint: the world-frame rotation of the bones below j in the
// new rest pose relative to the source's.
std::vector<Eigen::Quaterniond> RestRotations(const Skeleton& skeleton, const ResolvedRig& rig, RestPose rest) {
  const int n = skeleton.num_joints();
  std::vector<std::vector<int>> children(n);
  for (int j = 1; j < n; ++j) children[skeleton.joint(j).parent].push_back(j);
  std::vector<Eigen::Quaterniond> r(n, Eigen::Quaterniond::Identity());
  if (rest == RestPose::kKeep) return r;
  if (rest == RestPose::kBonesAlongY) {
    for (int j = 0; j < n; ++j) {
      const std::optional<Eigen::Vector3d> bone = MainBone(skeleton, children, j);
      if (bone) {
        r[j] = Eigen::Quaterniond::FromTwoVectors(*bone, Eigen::Vector3d::UnitY());
      } else if (j > 0) {
        r[j] = r[skeleton.joint(j).parent];
      }
    }
    return r;
  }
  // A-pose: each upper arm turned down to 45 degrees below the horizontal
  // about the horizontal axis across its bone; its subtree follows.
  std::vector<std::optional<Eigen::Quaterniond>> turn(n);
  for (absl::string_view upper : {"left_upper_arm", "right_upper_arm"}) {
    const int slot = *SlotFromName(upper);
    const std::vector<int>& chain = rig.chains[slot];
    const std::vector<int>& fore = rig.chains[slot + 1];
    if (chain.empty() || fore.empty()) continue;
    // The bone from the upper arm's first joint to the forearm's first one.
    Eigen::Vector3d bone = Eigen::Vector3d::Zero();
    for (int j = fore.front(); j != chain.front() && j > 0; j = skeleton.joint(j).parent) {
      bone += skeleton.joint(j).offset;
    }
    const Eigen::Vector3d down = -Eigen::Vector3d::UnitY();
    const Eigen::Vector3d axis = bone.cross(down);
    if (bone.norm() < 1e-9 || axis.norm() < 1e-9 * bone.norm()) continue;
    const double elevation = std::asin(std::clamp(bone.normalized().y(), -1.0, 1.0));
    turn[chain.front()] = Eigen::Quaterniond(Eigen::AngleAxisd(elevation + 45 * kDeg, axis.normalized()));
  }
  for (int j = 0; j < n; ++j) {
    const Eigen::Quaterniond above = j > 0 ? r[skeleton.joint(j).parent] : Eigen::Quaterniond::Identity();
    r[j] = turn[j] ? (above * *turn[j]).normalized() : above;
  }
  return r;
}

// Per source joint, the factor on its offset.
std::vector<double> BoneScales(const Skeleton& skeleton, const ResolvedRig& rig, const RerigSpec& spec) {
  const int n = skeleton.num_joints();
  std::vector<Limb> limb(n, Limb::kSpine);
  for (int j = 0; j < n; ++j) {
    const int slot = rig.joint_slot[j];
    if (slot >= 0) {
      limb[j] = LimbOfSlot(slot);
    } else if (j > 0) {
      limb[j] = limb[skeleton.joint(j).parent];
    }
  }
  std::vector<double> scale(n);
  for (int j = 0; j < n; ++j) {
    const uint64_t bits = Mix64(Mix64(spec.seed ^ 0x6a6974746572ULL) ^ HashString(skeleton.joint(j).name));
    const double u = 2 * UniformFromBits(bits) - 1;
    scale[j] = spec.lengths.scale * LimbFactor(spec.lengths, limb[j]) * (1 + u * spec.lengths.jitter);
  }
  return scale;
}

// The legs' length ratio, new over old: the root's path scales by it so that
// the feet keep their footing.
double LegRatio(const Skeleton& skeleton, const ResolvedRig& rig, const std::vector<double>& scale) {
  double before = 0, after = 0;
  for (absl::string_view name : {"left_thigh", "left_shin", "left_foot", "right_thigh", "right_shin", "right_foot"}) {
    for (int j : rig.chains[*SlotFromName(name)]) {
      const double length = skeleton.joint(j).offset.norm();
      before += length;
      after += length * scale[j];
    }
  }
  return before > 0 ? after / before : 1;
}

// A joint of the new skeleton under construction.
struct NewJoint {
  Joint joint;
  int source = -1;       // the source joint it plays, -1 for an added one
};

std::vector<Channel> NewChannels(const Joint& source, bool root) {
  std::vector<Channel> channels;
  bool has_position = false;
  std::vector<Channel> rotations;
  std::array<bool, 3> seen{};
  for (Channel c : source.channels) {
    if (!IsRotation(c)) {
      has_position = true;
    } else if (!seen[ChannelAxis(c)]) {
      seen[ChannelAxis(c)] = true;
      rotations.push_back(c);
    }
  }
  if (has_position) {
    // The root keeps its own axes order; a joint below, whose path the rest
    // rotation turns, needs all three.
    if (root) {
      for (Channel c : source.channels) {
        if (!IsRotation(c)) channels.push_back(c);
      }
    } else {
      channels = kPositionXyz;
    }
  }
  const std::vector<Channel>& rot = rotations.size() == 3 ? rotations : kRotationZyx;
  channels.insert(channels.end(), rot.begin(), rot.end());
  return channels;
}

Joint AddedJoint(std::string name, int parent, const Eigen::Vector3d& offset, std::optional<Eigen::Vector3d> end) {
  Joint j;
  j.name = std::move(name);
  j.parent = parent;
  j.offset = offset;
  j.channels = kRotationZyx;
  j.end_site = end;
  return j;
}

// An arbitrary unit vector perpendicular to `d` (a unit vector).
Eigen::Vector3d Across(const Eigen::Vector3d& d) {
  const Eigen::Vector3d other = std::abs(d.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  return d.cross(other).normalized();
}

// Puts the joints in depth-first order, children in the order they were
// added: the order a BVH file nests them in, so that the take reads back
// with the same joint indices.
void ReorderDepthFirst(std::vector<NewJoint>* joints, std::vector<int>* new_joint) {
  const int m = static_cast<int>(joints->size());
  std::vector<std::vector<int>> children(m);
  for (int k = 1; k < m; ++k) children[(*joints)[k].joint.parent].push_back(k);
  std::vector<int> order;
  order.reserve(m);
  std::vector<int> stack = {0};
  while (!stack.empty()) {
    const int k = stack.back();
    stack.pop_back();
    order.push_back(k);
    for (auto it = children[k].rbegin(); it != children[k].rend(); ++it) stack.push_back(*it);
  }
  std::vector<int> position(m);
  for (int i = 0; i < m; ++i) position[order[i]] = i;
  std::vector<NewJoint> sorted;
  sorted.reserve(m);
  for (int k : order) {
    NewJoint j = (*joints)[k];
    if (j.joint.parent >= 0) j.joint.parent = position[j.joint.parent];
    sorted.push_back(std::move(j));
  }
  for (int& k : *new_joint) k = position[k];
  *joints = std::move(sorted);
}

}  // namespace

absl::string_view NamingName(Naming naming) {
  switch (naming) {
    case Naming::kKeep:
      return "keep";
    case Naming::kMixamo:
      return "mixamo";
    case Naming::kUnreal:
      return "unreal";
    case Naming::kHumanIk:
      return "humanik";
    case Naming::kRandom:
      return "random";
  }
  return "?";
}

absl::StatusOr<Naming> ParseNaming(absl::string_view text) {
  for (Naming n : {Naming::kKeep, Naming::kMixamo, Naming::kUnreal, Naming::kHumanIk, Naming::kRandom}) {
    if (text == NamingName(n)) return n;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unknown naming '", text, "'; expected keep, mixamo, unreal, humanik or random"));
}

absl::string_view RestPoseName(RestPose rest) {
  switch (rest) {
    case RestPose::kKeep:
      return "keep";
    case RestPose::kAPose:
      return "a_pose";
    case RestPose::kBonesAlongY:
      return "bones_along_y";
  }
  return "?";
}

absl::StatusOr<RestPose> ParseRestPose(absl::string_view text) {
  for (RestPose r : {RestPose::kKeep, RestPose::kAPose, RestPose::kBonesAlongY}) {
    if (text == RestPoseName(r)) return r;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unknown rest pose '", text, "'; expected keep, a_pose or bones_along_y"));
}

absl::Status CheckSpec(const RerigSpec& spec) {
  const BoneLengths& l = spec.lengths;
  const std::array<std::pair<absl::string_view, double>, 5> factors = {
      {{"scale", l.scale}, {"arms", l.arms}, {"legs", l.legs}, {"spine", l.spine}, {"head", l.head}}};
  for (const auto& [name, value] : factors) {
    if (!(value > 0 && value <= 100)) {
      return absl::InvalidArgumentError(absl::StrCat("bone length factor '", name, "' must be in (0, 100], got ", value));
    }
  }
  if (!(l.jitter >= 0 && l.jitter < 1)) {
    return absl::InvalidArgumentError(absl::StrCat("bone length jitter must be in [0, 1), got ", l.jitter));
  }
  return absl::OkStatus();
}

absl::StatusOr<RerigResult> Rerig(const Motion& source, const ResolvedRig& source_rig, const RerigSpec& spec) {
  if (absl::Status s = CheckSpec(spec); !s.ok()) return s;
  const Skeleton& skeleton = source.skeleton;
  const int n = skeleton.num_joints();
  if (n == 0) return absl::InvalidArgumentError("the take has no joints");
  if (static_cast<int>(source_rig.joint_slot.size()) != n) {
    return absl::InvalidArgumentError(absl::StrCat("the rig map was resolved for a skeleton of ",
                                                   source_rig.joint_slot.size(), " joints, the take has ", n));
  }
  RerigResult result;
  result.rest_rotation = RestRotations(skeleton, source_rig, spec.rest);
  result.bone_scale = BoneScales(skeleton, source_rig, spec);
  result.root_scale = LegRatio(skeleton, source_rig, result.bone_scale);
  const std::vector<Eigen::Quaterniond>& rest = result.rest_rotation;
  const std::vector<std::string> names = SourceJointNames(skeleton, source_rig, spec);
  auto parent_rest = [&](int j) { return j > 0 ? rest[skeleton.joint(j).parent] : Eigen::Quaterniond::Identity(); };
  // The new offset of source joint j: its bone turned with its parent's
  // subtree and scaled (the root's with the path).
  auto new_offset = [&](int j, const Eigen::Vector3d& v) -> Eigen::Vector3d {
    return j == 0 ? Eigen::Vector3d(result.root_scale * v) : Eigen::Vector3d(result.bone_scale[j] * (parent_rest(j) * v));
  };

  // Which bones get twist joints: by the far joint, the index in kTwistFarSlots.
  std::vector<int> twist_far(n, -1);
  for (int t = 0; t < static_cast<int>(kTwistFarSlots.size()); ++t) {
    const int far_slot = *SlotFromName(kTwistFarSlots[t]);
    const std::vector<int>& far = source_rig.chains[far_slot];
    const std::vector<int>& near = source_rig.chains[far_slot - 1];
    if (far.empty() || near.empty() || skeleton.joint(far.front()).parent != near.back()) continue;
    twist_far[far.front()] = t;
  }

  NameBook book;
  std::vector<NewJoint> joints;
  std::array<std::vector<std::string>, kNumSlots> slot_extra_after;  // in-chain twists, appended to slots
  std::vector<std::string> extra_ignored;
  std::vector<std::string> pelvis_before;  // the Unreal root
  result.new_joint.assign(n, -1);
  const bool unreal_root = spec.naming == Naming::kUnreal && spec.unreal_root;
  if (unreal_root) {
    Joint root;
    root.name = book.Take("root");
    root.channels = kPositionXyz;
    root.channels.insert(root.channels.end(), kRotationZyx.begin(), kRotationZyx.end());
    joints.push_back({root, -1});
    pelvis_before.push_back(root.name);
  }
  for (int j = 0; j < n; ++j) {
    const Joint& src = skeleton.joint(j);
    int parent = j > 0 ? result.new_joint[src.parent] : (unreal_root ? 0 : -1);
    Eigen::Vector3d offset = new_offset(j, src.offset);
    const int far = twist_far[j];
    if (far >= 0) {
      const int near_slot = *SlotFromName(kTwistFarSlots[far]) - 1;
      const std::string& base = joints[parent].joint.name;
      if (spec.twist_leaves) {
        const std::string name = book.Take(AddedName(spec, base, "twist_leaf", far));
        joints.push_back({AddedJoint(name, parent, offset / 2, Eigen::Vector3d(offset / 8)), -1});
        extra_ignored.push_back(name);
      }
      if (spec.twist_in_chain) {
        const std::string name = book.Take(AddedName(spec, base, "twist", far));
        joints.push_back({AddedJoint(name, parent, offset / 2, std::nullopt), -1});
        slot_extra_after[near_slot].push_back(name);
        parent = static_cast<int>(joints.size()) - 1;
        offset /= 2;
      }
    }
    Joint joint;
    joint.name = book.Take(names[j]);
    joint.parent = parent;
    joint.offset = offset;
    joint.channels = NewChannels(src, j == 0);
    if (src.end_site) joint.end_site = result.bone_scale[j] * (rest[j] * *src.end_site);
    result.new_joint[j] = static_cast<int>(joints.size());
    joints.push_back({std::move(joint), j});
  }
  if (spec.fingers) {
    for (absl::string_view hand_slot : {"left_wrist", "right_wrist"}) {
      const int slot = *SlotFromName(hand_slot);
      const std::vector<int>& wrist = source_rig.chains[slot];
      const std::vector<int>& fingers = source_rig.chains[slot + 1];
      if (wrist.empty() || fingers.empty()) continue;
      const int hand = result.new_joint[wrist.back()];
      const Eigen::Vector3d reach = new_offset(fingers.front(), skeleton.joint(fingers.front()).offset);
      if (reach.norm() < 1e-9) continue;
      const Eigen::Vector3d across = Across(reach.normalized()) * reach.norm() * 0.3;
      const bool left = IsLeftSlot(slot);
      const std::array<absl::string_view, 3> kinds = {"Middle", "Ring", "Pinky"};
      for (int f = 0; f < 3; ++f) {
        int parent = hand;
        for (int k = 1; k <= 3; ++k) {
          std::string name;
          if (spec.naming == Naming::kUnreal) {
            name = absl::StrCat(absl::AsciiStrToLower(kinds[f]), "_0", k, left ? "_l" : "_r");
          } else if (spec.naming == Naming::kMixamo || spec.naming == Naming::kHumanIk) {
            name = absl::StrCat(spec.naming == Naming::kMixamo ? "mixamorig:" : "", left ? "LeftHand" : "RightHand",
                                kinds[f], k);
          } else {
            name = AddedName(spec, joints[hand].joint.name, absl::StrCat(kinds[f], k), -1);
          }
          name = book.Take(name);
          const Eigen::Vector3d offset = k == 1 ? Eigen::Vector3d(reach + across * (f + 1)) : Eigen::Vector3d(reach * 0.4);
          std::optional<Eigen::Vector3d> end;
          if (k == 3) end = reach * 0.3;
          joints.push_back({AddedJoint(name, parent, offset, end), -1});
          extra_ignored.push_back(name);
          parent = static_cast<int>(joints.size()) - 1;
        }
      }
    }
  }

  ReorderDepthFirst(&joints, &result.new_joint);
  // The skeleton: Create checks what the construction should already ensure.
  std::vector<Joint> plain;
  plain.reserve(joints.size());
  for (const NewJoint& j : joints) plain.push_back(j.joint);
  absl::StatusOr<Skeleton> new_skeleton = Skeleton::Create(std::move(plain));
  if (!new_skeleton.ok()) return new_skeleton.status();

  // The motion: r'_j = R_parent r_j R_j^-1; translations turned and scaled
  // as the offsets are; added joints keep their rest (identity rotation).
  Motion& out = result.motion;
  out = MakeRestMotion(*std::move(new_skeleton), source.num_frames, source.fps);
  out.id = source.id;
  out.format = "bvh";
  const int m = out.skeleton.num_joints();
  std::vector<Eigen::Quaterniond> rest_inverse(n);
  for (int j = 0; j < n; ++j) rest_inverse[j] = rest[j].conjugate();
  for (int f = 0; f < source.num_frames; ++f) {
    for (int j = 0; j < n; ++j) {
      const int k = result.new_joint[j];
      const size_t at = static_cast<size_t>(f) * m + k;
      out.rotations[at] = (parent_rest(j) * source.rotation(f, j) * rest_inverse[j]).normalized();
      const Eigen::Vector3d t = new_offset(j, source.translation(f, j));
      // An in-chain twist took the first half of the bone.
      const int parent = out.skeleton.joint(k).parent;
      const bool after_twist = parent >= 0 && joints[parent].source < 0 && j > 0 && twist_far[j] >= 0;
      out.translations[at] = after_twist ? Eigen::Vector3d(t - out.skeleton.joint(parent).offset) : t;
    }
  }

  // The rig map: the source's slots under the new names, the twists in
  // their chains, the added leaves ignored.
  RigMap& map = result.rig_map;
  map.name = absl::StrCat("rerig-", NamingName(spec.naming));
  for (int slot = 0; slot < kNumSlots; ++slot) {
    std::vector<std::string>& chain = map.slots[slot];
    if (slot == kPelvisSlot) chain = pelvis_before;
    for (int j : source_rig.chains[slot]) chain.push_back(out.skeleton.joint(result.new_joint[j]).name);
    for (const std::string& name : slot_extra_after[slot]) chain.push_back(name);
  }
  for (int j = 0; j < n; ++j) {
    if (source_rig.joint_slot[j] < 0) map.ignored.push_back(out.skeleton.joint(result.new_joint[j]).name);
  }
  for (const std::string& name : extra_ignored) map.ignored.push_back(name);
  return result;
}

}  // namespace motionsearch::rerig
