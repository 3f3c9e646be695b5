// The motion model every stage shares: a skeleton and, per frame, each
// joint's local rotation and translation. Readers fill it; features,
// segmentation and the writers read it.
//
// Units: lengths in the source file's own unit (BVH: as written; ASF: the
// file's length unit, unscaled); angles are never stored as Euler angles,
// only as unit quaternions. Time: `fps` frames per second, frame 0 at t = 0.
// Thread-safety: plain values; const access from many threads is safe.
#ifndef MOTIONSEARCH_COMMON_MOTION_MOTION_H_
#define MOTIONSEARCH_COMMON_MOTION_MOTION_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace motionsearch {

// One channel of a BVH joint (ASF dofs map onto the same set).
enum class Channel : uint8_t { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };

absl::string_view ChannelName(Channel c);
bool IsRotation(Channel c);
// 0, 1, 2 for the X, Y, Z of either kind.
int ChannelAxis(Channel c);

struct Joint {
  std::string name;
  int parent = -1;                         // index into Skeleton::joints(), -1 for the root
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // from the parent joint, rest pose, parent frame
  std::vector<Channel> channels;           // in file order; empty for a joint without dofs
  std::optional<Eigen::Vector3d> end_site; // BVH "End Site" offset (ASF: a leaf bone's vector)
};

// Joints in depth-first order: a parent always comes before its children.
class Skeleton {
 public:
  Skeleton() = default;
  // Checks: one root at index 0, parents before children, unique non-empty names.
  static absl::StatusOr<Skeleton> Create(std::vector<Joint> joints);

  const std::vector<Joint>& joints() const { return joints_; }
  int num_joints() const { return static_cast<int>(joints_.size()); }
  const Joint& joint(int i) const { return joints_[i]; }
  // -1 when absent. Linear scan: skeletons are small, and it avoids a map copy.
  int FindJoint(absl::string_view name) const;
  int num_channels() const;

 private:
  std::vector<Joint> joints_;
};

struct Motion {
  std::string id;           // the file's stem unless given
  std::string source_path;  // where it was read from ("" if made in memory)
  std::string format;       // "bvh" or "asf/amc"
  Skeleton skeleton;
  double fps = 0;
  int num_frames = 0;
  // frames x joints, frame-major: element [f * num_joints + j].
  // The joint's rotation relative to its parent's frame.
  std::vector<Eigen::Quaterniond> rotations;
  // frames x joints: the joint's origin in its parent's frame, i.e. its offset
  // plus any position channels (BVH position channels add to the offset).
  std::vector<Eigen::Vector3d> translations;

  double duration_seconds() const { return num_frames > 0 ? (num_frames - 1) / fps : 0; }
  const Eigen::Quaterniond& rotation(int frame, int joint) const {
    return rotations[static_cast<size_t>(frame) * skeleton.num_joints() + joint];
  }
  const Eigen::Vector3d& translation(int frame, int joint) const {
    return translations[static_cast<size_t>(frame) * skeleton.num_joints() + joint];
  }
};

// Makes an all-rest-pose motion of `num_frames` frames (identity rotations,
// translations equal to the offsets): the starting point for writers of motions.
Motion MakeRestMotion(Skeleton skeleton, int num_frames, double fps);

// Frames [begin, end) of `motion` as a motion of their own, as cutting the
// frames out of the file's text would give. 0 <= begin < end <= num_frames.
Motion SliceFrames(const Motion& motion, int begin, int end);

// Every joint's position in the rest (all-zero) pose, relative to the root:
// the offsets summed from the root down.
std::vector<Eigen::Vector3d> RestPositions(const Skeleton& skeleton);

// Forward kinematics for one frame: world position and orientation of every
// joint, root translation included. Outputs are resized to num_joints.
void ForwardKinematics(const Motion& motion, int frame, std::vector<Eigen::Vector3d>* positions,
                       std::vector<Eigen::Quaterniond>* orientations);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_MOTION_MOTION_H_
