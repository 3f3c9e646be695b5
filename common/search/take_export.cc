#include "common/search/take_export.h"

#include <array>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/body/hierarchy.h"
#include "common/body/mirror.h"
#include "common/import/bvh_writer.h"
#include "common/import/import.h"
#include "common/util/quote.h"

namespace motionsearch {
namespace {

// A joint whose rotation channels do not cover all three axes could not
// carry every rotation an ASF bone's axis frame gives it: such joints get
// the BVH convention's three (position channels stay as they are).
void CompleteRotationChannels(Skeleton* skeleton) {
  std::vector<Joint> joints = skeleton->joints();
  bool changed = false;
  for (Joint& j : joints) {
    std::array<bool, 3> axes{};
    std::vector<Channel> positions;
    for (Channel c : j.channels) {
      if (IsRotation(c)) {
        axes[ChannelAxis(c)] = true;
      } else {
        positions.push_back(c);
      }
    }
    if (axes[0] && axes[1] && axes[2]) continue;
    j.channels = positions;
    for (Channel c : {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation}) j.channels.push_back(c);
    changed = true;
  }
  // Same names, parents and order: Create cannot fail on what was valid.
  if (changed) *skeleton = *Skeleton::Create(std::move(joints));
}

bool Stopped(const ImportLimits& limits) { return limits.stop != nullptr && limits.stop->CheckNow(); }

}  // namespace

std::vector<std::string> JointNodeNames(const Skeleton& skeleton, const ResolvedRig& rig) {
  std::vector<std::string> nodes;
  for (int joint : BvhJointOrder(skeleton)) {
    const int slot = joint < static_cast<int>(rig.joint_slot.size()) ? rig.joint_slot[joint] : -1;
    nodes.emplace_back(slot < 0 ? "" : NodeName(SlotLeaf(slot)));
  }
  return nodes;
}

absl::StatusOr<Motion> LoadIndexedTake(const MotionInfo& info, const ImportLimits& limits, SourcePathInErrors paths) {
  const bool shown = paths == SourcePathInErrors::kShown;
  const std::string id = QuoteForError(info.id);
  // The reader polls only every so many lines: a request out of time reads nothing.
  if (Stopped(limits)) return limits.stop->StopStatus("reading the take's source file");
  absl::StatusOr<Motion> motion = LoadMotion(info.source_path, limits);
  if (!motion.ok()) {
    if (Stopped(limits)) return limits.stop->StopStatus("reading the take's source file");
    if (shown) {
      return absl::FailedPreconditionError(absl::StrCat("the source of motion '", id, "' as the index recorded it: ",
                                                        motion.status().message()));
    }
    // The reader's message names the file and maybe its folder: only its kind.
    return absl::FailedPreconditionError(absl::StrCat(
        "the source of motion '", id, "' as the index recorded it cannot be read here (",
        absl::StatusCodeToString(motion.status().code()),
        "); its path is shown only to callers who may see server paths (docs/security.md)"));
  }
  if (motion->num_frames != info.num_frames || motion->fps != info.fps) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "%s changed since it was indexed: the index has %d frames at %g fps for motion '%s', the file now %d at %g fps; "
        "rebuild the index",
        shown ? info.source_path : absl::StrCat("the source of motion '", id, "'"), info.num_frames, info.fps, id,
        motion->num_frames, motion->fps));
  }
  return motion;
}

absl::StatusOr<TakeExport> ExportTakeRange(const Motion& take, const FrameRange& frames, bool mirror,
                                           const std::vector<RigMap>& rig_maps) {
  if (frames.begin < 0 || frames.end > take.num_frames || frames.end <= frames.begin) {
    return absl::InvalidArgumentError(absl::StrCat("frames ", frames.begin, ":", frames.end, " are not a range of ",
                                                   take.num_frames, " frames (0:", take.num_frames, ")"));
  }
  TakeExport out;
  out.motion = SliceFrames(take, frames.begin, frames.end);
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(out.motion.skeleton, rig_maps);
  if (mirror) {
    if (!rig.ok()) return absl::FailedPreconditionError(rig.status().message());
    absl::StatusOr<Motion> mirrored = MirrorMotion(out.motion, *rig);
    if (!mirrored.ok()) return absl::FailedPreconditionError(mirrored.status().message());
    out.motion = *std::move(mirrored);
  }
  CompleteRotationChannels(&out.motion.skeleton);
  // Channels changed, joints did not: the rig's joint indices still hold.
  if (rig.ok()) out.joint_nodes = JointNodeNames(out.motion.skeleton, *rig);
  return out;
}

}  // namespace motionsearch
