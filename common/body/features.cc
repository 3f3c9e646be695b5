#include "common/body/features.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "common/motion/rotation.h"

namespace motionsearch {
namespace {

// The slots along each limb, from the body outward. A slot's bone tip is the
// first joint of a later slot of its limb; an empty slot repeats the one
// before it (`before` for a limb's first slot).
struct Limb {
  int before;  // slot whose direction an empty first slot repeats; -1: straight up
  std::vector<int> slots;
};

int Slot(absl::string_view name) { return *SlotFromName(name); }

const std::vector<Limb>& Limbs() {
  static const std::vector<Limb> limbs = [] {
    std::vector<Limb> out;
    out.push_back({-1, {kPelvisSlot, Slot("lower_back"), Slot("spine"), Slot("chest"), Slot("neck"),
                        Slot("upper_neck"), Slot("head")}});
    for (const char* side : {"left_", "right_"}) {
      auto s = [side](const char* part) { return Slot(std::string(side) + part); };
      out.push_back({Slot("chest"), {s("clavicle"), s("upper_arm"), s("forearm"), s("wrist"), s("fingers")}});
      out.push_back({s("wrist"), {s("thumb")}});
      out.push_back({kPelvisSlot, {s("thigh"), s("shin"), s("foot"), s("toes")}});
    }
    return out;
  }();
  return limbs;
}

// Where a slot's bone ends, decided once per rig from the rest pose.
struct BoneTip {
  enum Kind { kNone, kJoint, kEndSite, kMean } kind = kNone;
  int joint = -1;               // kJoint: that joint; kEndSite: whose end site
  std::vector<int> mean_of;     // kMean: the joints whose mean position it is
};

struct BonePlan {
  std::array<int, kNumSlots> base{};      // the bone's start joint (-1: empty slot)
  std::array<BoneTip, kNumSlots> tip;
  std::array<int, kNumSlots> repeats{};   // the slot a degenerate bone repeats (-1: up)
  int left_hip = -1, right_hip = -1;      // the thighs' joints (-1: empty slot)
  Eigen::Vector3d rest_hips_line = Eigen::Vector3d::UnitX();  // left minus right, root frame
  double tiny = 0;                        // a length below which a bone has none
};

bool Descends(const Skeleton& skeleton, int joint, int ancestor) {
  for (int j = skeleton.joint(joint).parent; j >= 0; j = skeleton.joint(j).parent) {
    if (j == ancestor) return true;
  }
  return false;
}

// The children of `joint`, each child that sits on it (within `tiny`)
// replaced by its own children, recursively.
void SpreadChildren(const Skeleton& skeleton, const std::vector<Eigen::Vector3d>& rest, int joint, int origin,
                    double tiny, std::vector<int>* out) {
  for (int c = joint + 1; c < skeleton.num_joints(); ++c) {
    if (skeleton.joint(c).parent != joint) continue;
    if ((rest[c] - rest[origin]).norm() > tiny) {
      out->push_back(c);
    } else {
      SpreadChildren(skeleton, rest, c, origin, tiny, out);
    }
  }
}

BoneTip ChooseTip(const Skeleton& skeleton, const ResolvedRig& rig, const std::vector<Eigen::Vector3d>& rest,
                  const Eigen::Vector3d& base_rest, int base, const std::vector<int>& later_slots, double tiny) {
  BoneTip tip;
  for (int s : later_slots) {
    if (rig.chains[s].empty()) continue;
    const int j = rig.chains[s].front();
    if ((base < 0 || base == j || Descends(skeleton, j, base)) && (rest[j] - base_rest).norm() > tiny) {
      tip.kind = BoneTip::kJoint;
      tip.joint = j;
      return tip;
    }
  }
  if (base < 0) return tip;
  const std::optional<Eigen::Vector3d>& end = skeleton.joint(base).end_site;
  if (end.has_value() && end->norm() > tiny) {
    tip.kind = BoneTip::kEndSite;
    tip.joint = base;
    return tip;
  }
  SpreadChildren(skeleton, rest, base, base, tiny, &tip.mean_of);
  if (!tip.mean_of.empty()) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int c : tip.mean_of) mean += rest[c];
    mean /= static_cast<double>(tip.mean_of.size());
    if ((mean - base_rest).norm() > tiny) {
      tip.kind = BoneTip::kMean;
      return tip;
    }
    tip.mean_of.clear();
  }
  return tip;
}

// The joint at the hip of one side: the thigh chain's last joint, moved up
// the chain past joints that lie on the thigh bone itself (a twist joint
// midway along it), so that the hips line joins the hips whatever twist
// joints a rig inserts (it would swing with the legs from mid-thigh). -1 when
// the rig has no thigh on that side.
int HipJoint(const Skeleton& skeleton, const ResolvedRig& rig, const std::vector<Eigen::Vector3d>& rest,
             const std::string& side, double tiny) {
  const std::vector<int>& chain = rig.chains[Slot(side + "thigh")];
  if (chain.empty()) return -1;
  const std::vector<int>& shin = rig.chains[Slot(side + "shin")];
  if (shin.empty() || !Descends(skeleton, shin.front(), chain.back())) return chain.back();
  const Eigen::Vector3d knee = rest[shin.front()];
  size_t i = chain.size() - 1;
  for (; i > 0; --i) {
    const Eigen::Vector3d down = knee - rest[chain[i]];
    const Eigen::Vector3d up = rest[chain[i - 1]] - rest[chain[i]];
    // Straight behind within about 2.5 degrees: chain[i] is a joint along the bone.
    if (down.norm() <= tiny || up.norm() <= tiny || down.normalized().dot(up.normalized()) > -0.999) break;
  }
  return chain[i];
}

BonePlan PlanBones(const Skeleton& skeleton, const ResolvedRig& rig) {
  BonePlan plan;
  const std::vector<Eigen::Vector3d> rest = RestPositions(skeleton);
  double size = 0;
  for (const Eigen::Vector3d& p : rest) size = std::max(size, p.norm());
  plan.tiny = 1e-3 * (size > 0 ? size : 1.0);
  plan.left_hip = HipJoint(skeleton, rig, rest, "left_", plan.tiny);
  plan.right_hip = HipJoint(skeleton, rig, rest, "right_", plan.tiny);
  if (plan.left_hip >= 0 && plan.right_hip >= 0) {
    const Eigen::Vector3d line = rest[plan.left_hip] - rest[plan.right_hip];
    if (line.norm() > plan.tiny) plan.rest_hips_line = line;
  }
  plan.base.fill(-1);
  for (const Limb& limb : Limbs()) {
    for (size_t i = 0; i < limb.slots.size(); ++i) {
      const int s = limb.slots[i];
      plan.repeats[s] = i == 0 ? limb.before : limb.slots[i - 1];
      const std::vector<int> later(limb.slots.begin() + i + 1, limb.slots.end());
      if (s == kPelvisSlot) {
        // From the middle of the hips; the root when a thigh is missing.
        const bool hips = plan.left_hip >= 0 && plan.right_hip >= 0;
        const Eigen::Vector3d mid = hips ? Eigen::Vector3d(0.5 * (rest[plan.left_hip] + rest[plan.right_hip])) : rest[0];
        plan.tip[s] = ChooseTip(skeleton, rig, rest, mid, /*base=*/-1, later, plan.tiny);
        continue;
      }
      if (rig.chains[s].empty()) continue;
      plan.base[s] = rig.chains[s].back();
      plan.tip[s] = ChooseTip(skeleton, rig, rest, rest[plan.base[s]], plan.base[s], later, plan.tiny);
    }
  }
  return plan;
}

// Unit x axis of the body frame: the hips line on the ground, else the root's heading.
Eigen::Vector3d BodyLeft(const BonePlan& plan, const std::vector<Eigen::Vector3d>& pos,
                         const std::vector<Eigen::Quaterniond>& orient) {
  auto ground = [](Eigen::Vector3d v) {
    v.y() = 0;
    return v;
  };
  if (plan.left_hip >= 0 && plan.right_hip >= 0) {
    const Eigen::Vector3d line = ground(pos[plan.left_hip] - pos[plan.right_hip]);
    if (line.norm() > 1e-6 * plan.tiny) return line.normalized();
  }
  const Eigen::Vector3d line = ground(orient[0] * plan.rest_hips_line);
  if (line.norm() > 1e-6 * plan.rest_hips_line.norm()) return line.normalized();
  return Eigen::Vector3d::UnitX();  // the root points its hips line straight up or down
}

}  // namespace


absl::string_view FeatureKindName(FeatureKind kind) {
  return kind == FeatureKind::kJointAngles ? "joint_angles" : "bone_directions";
}

std::optional<FeatureKind> FeatureKindFromName(absl::string_view name) {
  for (FeatureKind kind : {FeatureKind::kJointAngles, FeatureKind::kBoneDirections}) {
    if (FeatureKindName(kind) == name) return kind;
  }
  return std::nullopt;
}

ColumnRange NodeColumns(BodyNode node, FeatureKind kind) {
  const LeafRange leaves = NodeLeaves(node);
  const SlotRange first = LeafSlots(NodeAt(kFirstLeaf + leaves.first));
  const SlotRange last = LeafSlots(NodeAt(kFirstLeaf + leaves.first + leaves.count - 1));
  const int per_slot = ValuesPerSlot(kind);
  return {first.first * per_slot, (last.first + last.count - first.first) * per_slot};
}

FeatureMatrix JointAngleFeatures(const Motion& motion, const ResolvedRig& rig) {
  constexpr int kValues = ValuesPerSlot(FeatureKind::kJointAngles);
  FeatureMatrix out(motion.num_frames, FeatureColumns(FeatureKind::kJointAngles));
  for (int f = 0; f < motion.num_frames; ++f) {
    for (int s = 0; s < kNumSlots; ++s) {
      Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
      for (int j : rig.chains[s]) q = q * motion.rotation(f, j);
      if (s == kPelvisSlot) q = RemoveHeading(q);
      const Eigen::Matrix3d m = q.normalized().toRotationMatrix() - Eigen::Matrix3d::Identity();
      float* dst = out.row(f).data() + s * kValues;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) dst[r * 3 + c] = static_cast<float>(m(r, c));
      }
    }
  }
  return out;
}

FeatureMatrix BoneDirectionFeatures(const Motion& motion, const ResolvedRig& rig) {
  constexpr int kValues = ValuesPerSlot(FeatureKind::kBoneDirections);
  const BonePlan plan = PlanBones(motion.skeleton, rig);
  const double scale = std::sqrt(2.0);
  FeatureMatrix out(motion.num_frames, FeatureColumns(FeatureKind::kBoneDirections));
  std::vector<Eigen::Vector3d> pos;
  std::vector<Eigen::Quaterniond> orient;
  for (int f = 0; f < motion.num_frames; ++f) {
    ForwardKinematics(motion, f, &pos, &orient);
    const Eigen::Vector3d x = BodyLeft(plan, pos, orient), y = Eigen::Vector3d::UnitY(), z = x.cross(y);
    float* row = out.row(f).data();
    for (const Limb& limb : Limbs()) {
      for (int s : limb.slots) {
        const BoneTip& tip = plan.tip[s];
        Eigen::Vector3d from;
        if (s == kPelvisSlot) {
          from = plan.left_hip >= 0 && plan.right_hip >= 0 ? Eigen::Vector3d(0.5 * (pos[plan.left_hip] + pos[plan.right_hip]))
                                                            : pos[0];
        } else if (plan.base[s] >= 0) {
          from = pos[plan.base[s]];
        }
        Eigen::Vector3d to = from;
        switch (tip.kind) {
          case BoneTip::kNone: break;
          case BoneTip::kJoint: to = pos[tip.joint]; break;
          case BoneTip::kEndSite: to = pos[tip.joint] + orient[tip.joint] * *motion.skeleton.joint(tip.joint).end_site; break;
          case BoneTip::kMean:
            to = Eigen::Vector3d::Zero();
            for (int c : tip.mean_of) to += pos[c];
            to /= static_cast<double>(tip.mean_of.size());
            break;
        }
        const Eigen::Vector3d bone = to - from;
        const double length = bone.norm();
        float* dst = row + s * kValues;
        if (tip.kind != BoneTip::kNone && length > 1e-6 * plan.tiny && std::isfinite(length)) {
          const Eigen::Vector3d d = bone * (scale / length);
          dst[0] = static_cast<float>(x.dot(d));
          dst[1] = static_cast<float>(y.dot(d));
          dst[2] = static_cast<float>(z.dot(d));
        } else if (plan.repeats[s] >= 0) {
          // Limbs are visited from the body outward, so the slot before is done.
          std::copy_n(row + plan.repeats[s] * kValues, kValues, dst);
        } else {
          dst[0] = 0;
          dst[1] = static_cast<float>(scale);
          dst[2] = 0;
        }
      }
    }
  }
  return out;
}

FeatureMatrix ComputeFeatures(const Motion& motion, const ResolvedRig& rig, FeatureKind kind) {
  return kind == FeatureKind::kJointAngles ? JointAngleFeatures(motion, rig) : BoneDirectionFeatures(motion, rig);
}

}  // namespace motionsearch
