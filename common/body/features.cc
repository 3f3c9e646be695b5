#include "common/body/features.h"

#include "common/motion/rotation.h"

namespace motionsearch {

absl::string_view FeatureKindName(FeatureKind kind) {
  return kind == FeatureKind::kJointAngles ? "joint_angles" : "bone_directions";
}

std::optional<FeatureKind> FeatureKindFromName(absl::string_view name) {
  for (FeatureKind kind : {FeatureKind::kJointAngles, FeatureKind::kBoneDirections}) {
    if (FeatureKindName(kind) == name) return kind;
  }
  return std::nullopt;
}

ColumnRange NodeColumns(BodyNode node) {
  const LeafRange leaves = NodeLeaves(node);
  const SlotRange first = LeafSlots(NodeAt(kFirstLeaf + leaves.first));
  const SlotRange last = LeafSlots(NodeAt(kFirstLeaf + leaves.first + leaves.count - 1));
  return {first.first * kValuesPerSlot, (last.first + last.count - first.first) * kValuesPerSlot};
}

FeatureMatrix JointAngleFeatures(const Motion& motion, const ResolvedRig& rig) {
  FeatureMatrix out(motion.num_frames, kFeatureColumns);
  for (int f = 0; f < motion.num_frames; ++f) {
    for (int s = 0; s < kNumSlots; ++s) {
      Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
      for (int j : rig.chains[s]) q = q * motion.rotation(f, j);
      if (s == kPelvisSlot) q = RemoveHeading(q);
      const Eigen::Matrix3d m = q.normalized().toRotationMatrix() - Eigen::Matrix3d::Identity();
      float* dst = out.row(f).data() + s * kValuesPerSlot;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) dst[r * 3 + c] = static_cast<float>(m(r, c));
      }
    }
  }
  return out;
}

}  // namespace motionsearch
