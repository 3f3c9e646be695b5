// A stored take's frames as a BVH file (docs/export.md): what `motionsearch
// export` writes and the coordinator's ExportMotion answers, from one place.
// The index keeps a take's patterns, not its frames, so the frames come from
// the take's source file at the path the index recorded; what is written is
// a range of them on the take's own rig, mirrored left for right when asked,
// with every joint on three rotation channels. Thread-safe.
//
// Here rather than beside the index (common/index) because a range is a
// FrameRange, the query's type (common/search/query.h).
#ifndef MOTIONSEARCH_COMMON_SEARCH_TAKE_EXPORT_H_
#define MOTIONSEARCH_COMMON_SEARCH_TAKE_EXPORT_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/body/rig_map.h"
#include "common/import/limits.h"
#include "common/index/encoded_motion.h"
#include "common/motion/motion.h"
#include "common/search/query.h"

namespace motionsearch {

// How LoadIndexedTake's errors name the take's source file: by its path, or
// (for a caller who may not see server paths, docs/security.md) by the take.
enum class SourcePathInErrors { kShown, kHidden };

// The take's frames from info.source_path. FailedPrecondition when the file
// cannot be read or no longer holds as many frames at the same rate as when
// it was indexed (the index keeps no content hash); the message names the
// take and says what no longer agrees. Once limits.stop fires: its
// StopStatus (DEADLINE_EXCEEDED or CANCELLED).
absl::StatusOr<Motion> LoadIndexedTake(const MotionInfo& info, const ImportLimits& limits = {},
                                       SourcePathInErrors paths = SourcePathInErrors::kShown);

struct TakeExport {
  // The frames to write (WriteBvh): the range on the take's own skeleton,
  // mirrored when asked, every joint with three rotation channels.
  Motion motion;
  // One per joint of `motion`'s skeleton in the order the BVH file lists
  // them (BvhJointOrder): the leaf body node whose motion the joint carries
  // (docs/body-hierarchy.md, e.g. "left_arm"), or "" for a joint the
  // rig map ignores. Empty when the rig cannot be resolved (only possible
  // without mirror, which needs the rig).
  std::vector<std::string> joint_nodes;
};

// Per joint of `skeleton` in the order a BVH file lists them (BvhJointOrder;
// a skeleton read from a BVH file keeps that order): the leaf body node the
// rig gives the joint's slot, or "" for a joint the rig ignores.
std::vector<std::string> JointNodeNames(const Skeleton& skeleton, const ResolvedRig& rig);

// Frames `frames` of `take` (a range ResolveFrameRange gave for it; another
// is InvalidArgument). `rig_maps` (tried before inference, as ResolveRigFor
// does) place the joints; with `mirror` a rig that cannot be resolved or
// mirrored is FailedPrecondition, its message the rig's problem alone (the
// caller says which take).
absl::StatusOr<TakeExport> ExportTakeRange(const Motion& take, const FrameRange& frames, bool mirror,
                                           const std::vector<RigMap>& rig_maps);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEARCH_TAKE_EXPORT_H_
