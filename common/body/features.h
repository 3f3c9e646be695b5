// Joint angles per body node (the paper's section 3.1), as the rows of one
// matrix: a row per frame, 9 columns per slot (rig_map.h), slots ordered by
// leaf so that every node of the hierarchy is one contiguous column block.
//
// Why rotation matrices: a slot's value is its local rotation matrix minus
// the identity, flattened. Unlike Euler angles or exponential maps it has no
// wrap-around anywhere (the iClone rig's thighs sit near 180 degrees, where
// those jump), unlike quaternions it has no sign ambiguity, and the Euclidean
// distance between two slots is the chordal distance on SO(3),
// 2*sqrt(2)*sin(theta/2), a true metric monotone in the angle theta between
// them — so thresholds on feature distances mean angles. The rest pose is
// the zero vector. The pelvis slot holds the root's rotation with the heading
// (yaw about +Y) removed, and no slot holds the root's position: a walk is
// the same walk facing north or east.
//
// Rotations are relative to each rig's own rest (zero) pose: rigs whose rest
// poses differ compare with a fixed offset per joint.
#ifndef MOTIONSEARCH_COMMON_BODY_FEATURES_H_
#define MOTIONSEARCH_COMMON_BODY_FEATURES_H_

#include <optional>

#include <Eigen/Core>

#include "absl/strings/string_view.h"
#include "common/body/hierarchy.h"
#include "common/body/rig_map.h"
#include "common/motion/motion.h"

namespace motionsearch {

// What a slot's values are. kJointAngles is the paper's: each slot's local
// rotation, 9 values (above). kBoneDirections is the rig-independent kind
// (docs/features.md): per slot its bone's world direction in the heading-free
// body frame, 3 values (x toward the character's left, y up, z forward), so
// that a left/right mirror is a swap of slots and a sign of x.
enum class FeatureKind : int { kJointAngles = 0, kBoneDirections = 1 };
absl::string_view FeatureKindName(FeatureKind kind);  // "joint_angles", "bone_directions"
std::optional<FeatureKind> FeatureKindFromName(absl::string_view name);
constexpr int ValuesPerSlot(FeatureKind kind) { return kind == FeatureKind::kJointAngles ? 9 : 3; }

inline constexpr int kValuesPerSlot = 9;
inline constexpr int kFeatureColumns = kNumSlots * kValuesPerSlot;

using FeatureMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct ColumnRange {
  int first;
  int count;
};
// The columns of one body node (whole_body: all of them).
ColumnRange NodeColumns(BodyNode node);

// frames x kFeatureColumns. `rig` must have been resolved for motion.skeleton.
FeatureMatrix JointAngleFeatures(const Motion& motion, const ResolvedRig& rig);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_BODY_FEATURES_H_
