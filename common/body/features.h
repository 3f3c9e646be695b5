// The features of a frame per body node, as the rows of one matrix: a row
// per frame, a block of values per slot (rig_map.h), slots ordered by leaf so
// that every node of the hierarchy is one contiguous column block. Two kinds
// (docs/features.md); a library stores which one it was built with.
//
// Joint angles (the paper's section 3.1), 9 values per slot: the slot's local
// rotation matrix minus the identity, flattened. Unlike Euler angles or
// exponential maps it has no wrap-around anywhere (the iClone rig's thighs sit
// near 180 degrees, where those jump), unlike quaternions it has no sign
// ambiguity, and the Euclidean distance between two slots is the chordal
// distance on SO(3), 2*sqrt(2)*sin(theta/2), a true metric monotone in the
// angle theta between them, so thresholds on feature distances mean angles.
// The rest pose is the zero vector. The pelvis slot holds the root's rotation
// with the heading (yaw about +Y) removed. Rotations are relative to each
// rig's own rest (zero) pose: rigs whose rest poses differ compare with a
// fixed offset per joint.
//
// Bone directions, 3 values per slot: the world direction of the slot's bone
// (BoneDirectionFeatures below) in the heading-free body frame, scaled to
// length sqrt(2), so that the distance between two slots is again
// 2*sqrt(2)*sin(theta/2), theta now the angle between the bones, and the
// thresholds in degrees keep their meaning. They come from world joint
// positions only, so joint names, rest poses, bone lengths and extra joints
// inside a chain do not change them; a twist about a bone that moves no
// joint beyond it cannot be seen.
//
// No slot of either kind holds the root's position or heading: a walk is the
// same walk facing north or east.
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

constexpr int FeatureColumns(FeatureKind kind) { return kNumSlots * ValuesPerSlot(kind); }

using FeatureMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct ColumnRange {
  int first;
  int count;
};
// The columns of one body node for features of `kind` (whole_body: all of them).
ColumnRange NodeColumns(BodyNode node, FeatureKind kind);

// frames x FeatureColumns(kJointAngles): the paper's features (above).
// `rig` must have been resolved for motion.skeleton.
FeatureMatrix JointAngleFeatures(const Motion& motion, const ResolvedRig& rig);

// frames x FeatureColumns(kBoneDirections): per slot, sqrt(2) times the unit
// direction of its bone in the heading-free body frame (docs/features.md).
// A slot's bone runs from the last joint of its chain to a tip, the first of
// these that lies apart from it in the rest pose:
//   - the first joint of each later non-empty slot along its limb (pelvis,
//     lower_back, spine, chest, neck, upper_neck, head; clavicle, upper_arm,
//     forearm, wrist, fingers; thigh, shin, foot, toes), if it descends from it;
//   - the joint's end site;
//   - the mean of its child joints, where a child that sits on the joint is
//     replaced by its own children (ignored joints count: they are geometry).
// The pelvis slot runs from the middle of the two thighs' joints to the
// torso's next joint (its up direction). A slot that is empty, has no tip, or
// whose bone has no length in a frame repeats the slot before it along the
// limb (the bone goes on straight; the pelvis: straight up), so every value
// is finite. The body frame turns the world about +Y so that the hips line
// (left thigh joint minus right, on the ground) is +X; coincident hips fall
// back to the root joint's heading.
FeatureMatrix BoneDirectionFeatures(const Motion& motion, const ResolvedRig& rig);

// The features of `kind`.
FeatureMatrix ComputeFeatures(const Motion& motion, const ResolvedRig& rig, FeatureKind kind);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_BODY_FEATURES_H_
