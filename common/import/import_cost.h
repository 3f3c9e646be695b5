// What a motion file will cost to read, from what it declares, before its
// frames are read: a BVH's hierarchy and Frames: / Frame Time: lines, an
// AMC's frame-number lines counted (a cheap pass over the text, no numbers
// parsed) against its ASF's bones. A server refuses a request whose files
// would cost more than it allows before spending that (docs/limits.md).
//
// Every joint counts, whatever its channels: the motion model keeps a
// rotation and a translation for every joint of every frame, so a joint with
// CHANNELS 0 costs as much memory as one with 6 (an amplification file of
// 31 joints, 30 of them CHANNELS 0, 1.6M frames of 12 bytes each).
// Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COMMON_IMPORT_IMPORT_COST_H_
#define MOTIONSEARCH_COMMON_IMPORT_IMPORT_COST_H_

#include <cstdint>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/import/limits.h"

namespace motionsearch {

// Bytes the motion model keeps per joint per frame: a quaternion and a
// vector of doubles (Motion::rotations and Motion::translations).
inline constexpr int64_t kMotionBytesPerJointFrame = 4 * 8 + 3 * 8;

struct ImportCost {
  int64_t text_bytes = 0;  // the file's text (both files of an ASF/AMC pair)
  int joints = 0;          // the skeleton's, End Sites excluded
  int channels = 0;        // BVH: channels per frame line; AMC: dofs per frame
  int64_t frames = 0;      // declared (BVH) or counted (AMC)
  double fps = 0;

  // The Motion a reader builds: frames x joints x kMotionBytesPerJointFrame.
  int64_t motion_bytes() const { return frames * joints * kMotionBytesPerJointFrame; }
};

// The BVH's header (ParseBvhHeader): InvalidArgument for the same problems
// ParseBvh reports in the hierarchy and the motion header.
absl::StatusOr<ImportCost> EstimateBvhCost(absl::string_view text, absl::string_view file,
                                           const ImportLimits& limits = {});

// The ASF's bones (every "begin" of its :bonedata, plus the root) and the
// AMC's frames (its lines that are one whole number). A rough count: the
// reader checks the files exactly; this only has to be cheap and not much
// below the truth. InvalidArgument for a file above limits.max_file_bytes,
// more bones than limits.max_joints or more frames than limits.max_frames.
absl::StatusOr<ImportCost> EstimateAsfAmcCost(absl::string_view asf_text, absl::string_view asf_file,
                                              absl::string_view amc_text, absl::string_view amc_file, double fps,
                                              const ImportLimits& limits = {});

// An FBX/glTF upload (.fbx, .glb, .gltf by `file`'s extension): assimp has
// no header pass, so the file is read (ParseAssimp), which costs at most
// what its size bounds (kMaxAssimpJointFramesPerByte), and its one take
// measured. InvalidArgument as ParseAssimp, or for a file of several takes.
absl::StatusOr<ImportCost> EstimateAssimpCost(absl::string_view bytes, absl::string_view file,
                                              const ImportLimits& limits = {});

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_IMPORT_IMPORT_COST_H_
