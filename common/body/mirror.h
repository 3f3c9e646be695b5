// Left/right mirroring (docs/mirror.md), at two levels:
//  - MirrorFeatures: a feature matrix's mirror image, by swapping each left_*
//    slot with its right_* slot and reflecting every slot's values across the
//    sagittal plane x = 0 of the body frame (x toward the character's left).
//  - MirrorMotion: a motion mirrored on its own rig, as if performed by the
//    other hand: left and right joints swap motion and everything is
//    reflected across the rig's sagittal plane.
// Both are involutions: applied twice they give back the input (features bit
// for bit; motions within float rounding, exactly for an axis-aligned rig).
// Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COMMON_BODY_MIRROR_H_
#define MOTIONSEARCH_COMMON_BODY_MIRROR_H_

#include <array>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "common/body/features.h"
#include "common/body/hierarchy.h"
#include "common/body/rig_map.h"
#include "common/motion/motion.h"

namespace motionsearch {

// Per slot, its mirror slot: left_X <-> right_X, the others themselves.
const std::array<int, kNumSlots>& MirrorSlots();

// A body node's mirror node: left_arm <-> right_arm and so on (by name),
// the others (whole_body, upper_body, head, ...) themselves.
BodyNode MirrorNode(BodyNode node);

// The mirror image of `features` (frames x kNumSlots * ValuesPerSlot(kind)):
//  - kBoneDirections: slots swapped, x of every slot negated.
//  - kJointAngles: slots swapped, each slot's block B = R - I replaced by
//    S B S with S = diag(-1, 1, 1), which is S R S - I: the rotation seen in
//    a mirror. Exact for rigs whose rest frames are mirror-symmetric about x
//    (CMU's); for other rigs the joint-angle mirror is only approximate.
// Precondition (checked): the column count fits `kind`.
FeatureMatrix MirrorFeatures(const FeatureMatrix& features, FeatureKind kind);

// How a rig mirrors: each joint's partner and the reflection's normal.
struct RigMirror {
  std::vector<int> partner;  // per joint: the joint it swaps with (itself if unpaired)
  Eigen::Vector3d axis;      // unit left-right axis of the rest pose, in world (= rest) coordinates
};

// Pairs the joints of `skeleton` (resolved as `rig`): mapped joints through
// their slots' chains, position by position (left_thigh's i-th joint with
// right_thigh's i-th); ignored joints by their names (Left/Right, left/right,
// L_/R_, _l/_r, _L/_R, and a leading l/r as CMU's lhipjoint), when the other
// name exists; every other joint pairs with itself. The axis runs between
// the rest positions of the thighs (else the upper arms), snapped to the
// nearest coordinate axis when within 5 degrees of it.
// Error: a rig whose left and right sides coincide at rest (no axis).
absl::StatusOr<RigMirror> MirrorOfRig(const Skeleton& skeleton, const ResolvedRig& rig);

// `motion` mirrored on its own skeleton (same joints, offsets, fps and
// frames; id and source_path kept). Per frame, joint j takes the local
// rotation of its partner conjugated by the reflection S = I - 2·axis·axisᵀ,
// the root's translation (and that of any joint with position channels) is
// its partner's reflected, and other joints keep their own offsets. For a rig
// whose rest offsets are mirror images (CMU's nearly are), world positions
// of the result are the reflected positions of the original's partners.
absl::StatusOr<Motion> MirrorMotion(const Motion& motion, const ResolvedRig& rig);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_BODY_MIRROR_H_
