// Maps a rig's joints onto the fixed "slots" of the body hierarchy, so that
// every rig yields features of the same shape (27 slots, each in one leaf).
// A slot takes a chain of joints, parent to child, whose local rotations are
// composed (CMU's LHipJoint+LeftUpLeg, or a rig with two spine bones where we
// have one). Joints in no slot must be listed as ignored: an unmapped joint is
// an error, so motion is never dropped silently. Built-in maps cover the CMU
// BVH names and the CMU ASF bone names; other rigs' maps are inferred
// (rig_infer.h), and a map file (format: docs/rig-map.md) overrides them.
// Plain values; thread-safe.
#ifndef MOTIONSEARCH_COMMON_BODY_RIG_MAP_H_
#define MOTIONSEARCH_COMMON_BODY_RIG_MAP_H_

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/body/hierarchy.h"
#include "common/motion/motion.h"

namespace motionsearch {

inline constexpr int kNumSlots = 27;
// The pelvis slot carries the root's rotation with the heading removed.
inline constexpr int kPelvisSlot = 3;

absl::string_view SlotName(int slot);
std::optional<int> SlotFromName(absl::string_view name);
BodyNode SlotLeaf(int slot);
// Slots are ordered by leaf: the slots of one leaf are contiguous.
struct SlotRange {
  int first;
  int count;
};
SlotRange LeafSlots(BodyNode leaf);

// A rig map as written: joint names per slot, and joints to ignore.
struct RigMap {
  std::string name;  // "cmu-bvh", "cmu-asf", or the map's own "name" line
  std::array<std::vector<std::string>, kNumSlots> slots;
  std::vector<std::string> ignored;
  // Set by the `partial` statement: an override of an inferred map, which
  // need not mention every joint (rig_infer.h, docs/rig-map.md).
  bool partial = false;
};

const RigMap& CmuBvhRigMap();
const RigMap& CmuAsfRigMap();

// Parses a map file's text; errors name `file` and the line.
absl::StatusOr<RigMap> ParseRigMap(absl::string_view text, absl::string_view file);
absl::StatusOr<RigMap> ReadRigMapFile(const std::string& path);
// Every file of `paths`, in order; the first error.
absl::StatusOr<std::vector<RigMap>> ReadRigMapFiles(const std::vector<std::string>& paths);
// The map file text for `map` (ParseRigMap reads it back to the same map).
std::string FormatRigMap(const RigMap& map);

// A map applied to one skeleton.
struct ResolvedRig {
  std::string map_name;
  std::array<std::vector<int>, kNumSlots> chains;  // joint indices, parent to child
  std::vector<int> joint_slot;                     // per joint: its slot, or -1 if ignored
  std::vector<std::string> missing_joints;         // named by the map, absent from the skeleton
  std::vector<int> empty_slots;                    // slots with no joint in this rig
};

// Errors: joints of the skeleton the map does not mention (all named),
// a chain that is not parent-to-child, a pelvis chain not starting at the
// root, a joint in two slots, or a leaf left with no joint at all.
// Joints the map names but the skeleton lacks are dropped and reported.
absl::StatusOr<ResolvedRig> ResolveRig(const RigMap& map, const Skeleton& skeleton);

// The built-in map that fits the skeleton's names (CMU BVH or CMU ASF),
// or NotFound saying that a map file is needed.
absl::StatusOr<const RigMap*> BuiltInRigMapFor(const Skeleton& skeleton);

// The map for one skeleton: the first complete map of `user_maps` that
// resolves, else the fitting built-in map, else the inferred map with the
// first fitting partial map as override (ChooseRigFor in rig_infer.h, which
// defines it). The error says why each candidate did not fit, and names the
// joints inference could not place.
absl::StatusOr<ResolvedRig> ResolveRigFor(const Skeleton& skeleton, const std::vector<RigMap>& user_maps);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_BODY_RIG_MAP_H_
