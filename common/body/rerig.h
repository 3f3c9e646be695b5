// Re-rigging: writes a take onto another skeleton while keeping its world
// motion, for cross-rig tests and benchmarks (docs/rerig.md). The new rig
// may differ in joint names (a naming convention or a random scramble), in
// rest pose (A-pose arms, or every bone along +Y in the zero pose as the
// iClone rig has it), in bone lengths (a uniform scale, per-limb factors and
// a seeded jitter) and in joint count (twist joints in the limb chains or
// beside them, finger joints). Every bone of the source keeps its world
// direction in every frame; bone lengths change by known factors; the root's
// path is scaled with the legs so that the feet do not slide.
//
// The source's joints are placed through its rig map (common/body/rig_map.h):
// a joint whose slot has a counterpart in the naming convention takes that
// name. The result carries the rig map of the new skeleton. Pure functions;
// results depend only on the inputs (the jitter and the random names on
// `seed`); thread-safe.
#ifndef MOTIONSEARCH_COMMON_BODY_RERIG_H_
#define MOTIONSEARCH_COMMON_BODY_RERIG_H_

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/body/rig_map.h"
#include "common/motion/motion.h"

namespace motionsearch::rerig {

enum class Naming { kKeep, kMixamo, kUnreal, kHumanIk, kRandom };
enum class RestPose { kKeep, kAPose, kBonesAlongY };

// "keep", "mixamo", "unreal", "humanik", "random"; and back.
absl::string_view NamingName(Naming naming);
absl::StatusOr<Naming> ParseNaming(absl::string_view text);
// "keep", "a_pose", "bones_along_y"; and back.
absl::string_view RestPoseName(RestPose rest);
absl::StatusOr<RestPose> ParseRestPose(absl::string_view text);

// Factors on bone lengths. A bone is the offset of the joint it ends at; its
// limb is that joint's body part (an ignored joint takes its parent's).
struct BoneLengths {
  double scale = 1;   // every bone, and the root's path with the legs
  double arms = 1;    // clavicles, arms and hands
  double legs = 1;    // hips, legs and feet
  double spine = 1;   // pelvis to chest
  double head = 1;    // neck and head
  double jitter = 0;  // each bone also by 1 + u * jitter, u uniform in [-1, 1) from the seed; < 1
};

struct RerigSpec {
  Naming naming = Naming::kKeep;
  RestPose rest = RestPose::kKeep;
  BoneLengths lengths;
  // A joint midway along each upper arm, forearm, thigh and shin, in the
  // chain (the limb's far joint becomes its child); it carries no rotation.
  bool twist_in_chain = false;
  // A leaf joint midway along the same bones, beside the chain.
  bool twist_leaves = false;
  // Three fingers of three joints under each hand that has a fingers slot.
  bool fingers = false;
  // The Unreal mannequin's "root" joint at the origin above the pelvis.
  // Only with Naming::kUnreal.
  bool unreal_root = true;
  uint64_t seed = 1;  // of the jitter and the random names
};

// Checks the spec's numbers: factors in (0, 100], jitter in [0, 1).
absl::Status CheckSpec(const RerigSpec& spec);

struct RerigResult {
  Motion motion;   // on the new skeleton; id and fps of the source
  RigMap rig_map;  // for the new skeleton, its joints all placed
  // Per source joint: its index in the new skeleton, the world-frame rest
  // rotation R_j of its subtree, and the factor on its bone (its offset).
  std::vector<int> new_joint;
  std::vector<Eigen::Quaterniond> rest_rotation;
  std::vector<double> bone_scale;
  double root_scale = 1;  // on the root's translation: the legs' length ratio
};

// Errors: a source without joints, a spec CheckSpec rejects, `source_rig`
// not resolved for `source`'s skeleton (a joint count that differs).
absl::StatusOr<RerigResult> Rerig(const Motion& source, const ResolvedRig& source_rig, const RerigSpec& spec);

}  // namespace motionsearch::rerig

#endif  // MOTIONSEARCH_COMMON_BODY_RERIG_H_
