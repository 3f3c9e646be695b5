#include "common/body/mirror.h"

#include <cmath>
#include <optional>
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "common/util/check.h"

namespace motionsearch {
namespace {

std::array<int, kNumSlots> ComputeMirrorSlots() {
  std::array<int, kNumSlots> out;
  for (int s = 0; s < kNumSlots; ++s) {
    const std::string name(SlotName(s));
    std::optional<int> other;
    if (absl::StartsWith(name, "left_")) other = SlotFromName(absl::StrCat("right_", name.substr(5)));
    if (absl::StartsWith(name, "right_")) other = SlotFromName(absl::StrCat("left_", name.substr(6)));
    out[s] = other.value_or(s);
  }
  return out;
}

// The names a joint's mirror partner may have, most specific first.
std::vector<std::string> MirrorNameCandidates(const std::string& name) {
  std::vector<std::string> out;
  auto swap_all = [&](absl::string_view a, absl::string_view b) {
    if (absl::StrContains(name, a) || absl::StrContains(name, b)) {
      // Through a placeholder, so that a name holding both swaps both ways.
      std::string s = absl::StrReplaceAll(name, {{a, "\x01"}, {b, "\x02"}});
      out.push_back(absl::StrReplaceAll(s, {{"\x01", b}, {"\x02", a}}));
    }
  };
  swap_all("Left", "Right");
  swap_all("left", "right");
  swap_all("LEFT", "RIGHT");
  swap_all("_L_", "_R_");
  swap_all("_l_", "_r_");
  auto swap_prefix = [&](absl::string_view a, absl::string_view b) {
    if (absl::StartsWith(name, a)) out.push_back(absl::StrCat(b, name.substr(a.size())));
    if (absl::StartsWith(name, b)) out.push_back(absl::StrCat(a, name.substr(b.size())));
  };
  auto swap_suffix = [&](absl::string_view a, absl::string_view b) {
    if (absl::EndsWith(name, a)) out.push_back(absl::StrCat(name.substr(0, name.size() - a.size()), b));
    if (absl::EndsWith(name, b)) out.push_back(absl::StrCat(name.substr(0, name.size() - b.size()), a));
  };
  swap_prefix("L_", "R_");
  swap_prefix("l_", "r_");
  swap_suffix("_l", "_r");
  swap_suffix("_L", "_R");
  swap_suffix(".l", ".r");
  swap_suffix(".L", ".R");
  swap_prefix("L", "R");  // CMU's LHipJoint, LThumb
  swap_prefix("l", "r");  // CMU ASF's lhipjoint
  return out;
}

std::optional<Eigen::Vector3d> LeftRightAxis(const Skeleton& skeleton, const ResolvedRig& rig) {
  const std::vector<Eigen::Vector3d> rest = RestPositions(skeleton);
  for (absl::string_view part : {"thigh", "upper_arm"}) {
    const std::vector<int>& left = rig.chains[*SlotFromName(absl::StrCat("left_", part))];
    const std::vector<int>& right = rig.chains[*SlotFromName(absl::StrCat("right_", part))];
    if (left.empty() || right.empty()) continue;
    const Eigen::Vector3d d = rest[left.back()] - rest[right.back()];
    if (d.norm() < 1e-9) continue;
    Eigen::Vector3d axis = d.normalized();
    // Rigs are authored axis-aligned: a measured axis close to one is that
    // axis, which makes the reflection exact in floating point.
    for (int k = 0; k < 3; ++k) {
      if (std::abs(axis[k]) > std::cos(5.0 * M_PI / 180.0)) {
        axis = Eigen::Vector3d::Unit(k) * (axis[k] > 0 ? 1.0 : -1.0);
        break;
      }
    }
    return axis;
  }
  return std::nullopt;
}

Eigen::Vector3d Reflect(const Eigen::Vector3d& v, const Eigen::Vector3d& axis) {
  return v - 2.0 * axis.dot(v) * axis;
}

// S q S for the reflection S across the plane normal to `axis`: a rotation
// about -S·u by the same angle, so the vector part becomes -S·v.
Eigen::Quaterniond ConjugateByReflection(const Eigen::Quaterniond& q, const Eigen::Vector3d& axis) {
  const Eigen::Vector3d v = -Reflect(q.vec(), axis);
  return Eigen::Quaterniond(q.w(), v.x(), v.y(), v.z());
}

bool HasPositionChannels(const Joint& joint) {
  for (Channel c : joint.channels) {
    if (!IsRotation(c)) return true;
  }
  return false;
}

}  // namespace

const std::array<int, kNumSlots>& MirrorSlots() {
  static const std::array<int, kNumSlots> slots = ComputeMirrorSlots();
  return slots;
}

BodyNode MirrorNode(BodyNode node) {
  const std::string name(NodeName(node));
  std::optional<BodyNode> other;
  if (absl::StartsWith(name, "left_")) other = NodeFromName(absl::StrCat("right_", name.substr(5)));
  if (absl::StartsWith(name, "right_")) other = NodeFromName(absl::StrCat("left_", name.substr(6)));
  return other.value_or(node);
}

FeatureMatrix MirrorFeatures(const FeatureMatrix& features, FeatureKind kind) {
  const int per_slot = ValuesPerSlot(kind);
  MS_CHECK(features.cols() == kNumSlots * per_slot);
  const std::array<int, kNumSlots>& partner = MirrorSlots();
  FeatureMatrix out(features.rows(), features.cols());
  for (Eigen::Index f = 0; f < features.rows(); ++f) {
    const float* src = features.row(f).data();
    float* dst = out.row(f).data();
    for (int s = 0; s < kNumSlots; ++s) {
      const float* from = src + partner[s] * per_slot;
      float* to = dst + s * per_slot;
      if (kind == FeatureKind::kBoneDirections) {
        to[0] = -from[0];
        to[1] = from[1];
        to[2] = from[2];
      } else {
        // (S B S)[r][c] = s_r s_c B[r][c] with s = (-1, 1, 1): row 0 and
        // column 0 change sign, except their shared entry.
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) {
            const bool flip = (r == 0) != (c == 0);
            to[r * 3 + c] = flip ? -from[r * 3 + c] : from[r * 3 + c];
          }
        }
      }
    }
  }
  return out;
}

absl::StatusOr<RigMirror> MirrorOfRig(const Skeleton& skeleton, const ResolvedRig& rig) {
  RigMirror out;
  const int nj = skeleton.num_joints();
  out.partner.resize(nj);
  for (int j = 0; j < nj; ++j) out.partner[j] = j;
  const std::array<int, kNumSlots>& slots = MirrorSlots();
  for (int s = 0; s < kNumSlots; ++s) {
    if (slots[s] == s) continue;
    const std::vector<int>& mine = rig.chains[s];
    const std::vector<int>& theirs = rig.chains[slots[s]];
    for (size_t i = 0; i < mine.size() && i < theirs.size(); ++i) out.partner[mine[i]] = theirs[i];
  }
  for (int j = 0; j < nj; ++j) {
    if (j < static_cast<int>(rig.joint_slot.size()) && rig.joint_slot[j] >= 0) continue;
    for (const std::string& name : MirrorNameCandidates(skeleton.joint(j).name)) {
      const int other = skeleton.FindJoint(name);
      const bool other_ignored = other >= 0 && (other >= static_cast<int>(rig.joint_slot.size()) ||
                                                rig.joint_slot[other] < 0);
      if (other >= 0 && other != j && other_ignored) {
        out.partner[j] = other;
        break;
      }
    }
  }
  // Keep the pairing symmetric: a joint whose partner names another joint
  // back (names that match several patterns) mirrors onto itself.
  for (int j = 0; j < nj; ++j) {
    if (out.partner[out.partner[j]] != j) out.partner[j] = j;
  }
  std::optional<Eigen::Vector3d> axis = LeftRightAxis(skeleton, rig);
  if (!axis) {
    return absl::InvalidArgumentError(
        "cannot mirror: the rig's left and right thighs (and upper arms) coincide in the rest pose, so its "
        "left-right axis is unknown");
  }
  out.axis = *axis;
  return out;
}

absl::StatusOr<Motion> MirrorMotion(const Motion& motion, const ResolvedRig& rig) {
  absl::StatusOr<RigMirror> mirror = MirrorOfRig(motion.skeleton, rig);
  if (!mirror.ok()) return absl::Status(mirror.status().code(), absl::StrCat(motion.source_path.empty() ? motion.id : motion.source_path, ": ", mirror.status().message()));
  const Skeleton& skeleton = motion.skeleton;
  const int nj = skeleton.num_joints();
  const Eigen::Vector3d& axis = mirror->axis;
  // Where the hierarchy pairs up (the partner's parent is the parent's
  // partner), local rotations mirror on their own; elsewhere through world
  // orientations.
  std::vector<bool> local(nj, true);
  for (int j = 0; j < nj; ++j) {
    const int p = skeleton.joint(j).parent, mp = skeleton.joint(mirror->partner[j]).parent;
    local[j] = (p < 0 && mp < 0) || (p >= 0 && mp >= 0 && mirror->partner[p] == mp);
  }
  Motion out = motion;
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Quaterniond> world, mirrored_world(nj);
  for (int f = 0; f < motion.num_frames; ++f) {
    const size_t row = static_cast<size_t>(f) * nj;
    bool have_world = false;
    for (int j = 0; j < nj; ++j) {
      const int m = mirror->partner[j];
      const int p = skeleton.joint(j).parent;
      if (local[j]) {
        out.rotations[row + j] = ConjugateByReflection(motion.rotation(f, m), axis);
      } else {
        if (!have_world) {
          ForwardKinematics(motion, f, &positions, &world);
          have_world = true;
        }
        const Eigen::Quaterniond parent_world =
            p < 0 ? Eigen::Quaterniond::Identity() : mirrored_world[p];
        out.rotations[row + j] = parent_world.conjugate() * ConjugateByReflection(world[m], axis);
      }
      mirrored_world[j] = p < 0 ? out.rotations[row + j] : mirrored_world[p] * out.rotations[row + j];
      if (p < 0 || HasPositionChannels(skeleton.joint(j))) {
        out.translations[row + j] = Reflect(motion.translation(f, m), axis);
      }
    }
  }
  return out;
}

}  // namespace motionsearch
