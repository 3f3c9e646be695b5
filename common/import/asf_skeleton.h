// The ASF half of the Acclaim reader (asf_amc_reader.h has the conventions):
// the skeleton file's sections parsed into bones, and the bones made into the
// Motion's skeleton, each joint with the plan by which its AMC values become
// its local rotation and translation. Internal to common/import.
#ifndef MOTIONSEARCH_COMMON_IMPORT_ASF_SKELETON_H_
#define MOTIONSEARCH_COMMON_IMPORT_ASF_SKELETON_H_

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "common/import/acclaim_lines.h"
#include "common/import/limits.h"
#include "common/motion/motion.h"

namespace motionsearch::acclaim {

struct AsfBone {
  std::string name;
  int line = 0;                                         // of its "name" (root: ":root")
  Eigen::Vector3d vector = Eigen::Vector3d::Zero();     // direction × length (root: position)
  Eigen::Vector3d axis_angles = Eigen::Vector3d::Zero();  // X, Y, Z, in the ASF angle unit
  std::array<int, 3> axis_order = {0, 1, 2};            // application order, first applied first
  std::vector<Channel> dofs;                            // AMC value order
  std::vector<int> children;                            // bone indices, :hierarchy order
  int parent = -1;
  int parent_line = 0;                                  // the :hierarchy line naming it as a child
};

struct AsfSkeleton {
  double angle_to_radians = kDegToRad;
  std::vector<AsfBone> bones;  // [0] is the root
  absl::flat_hash_map<std::string, int> index;
};

// The sections of an ASF file, read from `r` to its end.
absl::StatusOr<AsfSkeleton> ParseAsf(LineReader& r, const ImportLimits& limits);

// How one joint's AMC values become its local rotation and translation.
struct JointPlan {
  int bone = 0;
  Eigen::Quaterniond axis = Eigen::Quaterniond::Identity();  // C
  Eigen::Quaterniond axis_inverse = Eigen::Quaterniond::Identity();
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  bool root = false;
};

struct AsfJoints {
  Skeleton skeleton;
  std::vector<JointPlan> plans;  // in joint order
};
// The Motion's skeleton: one joint per bone, in depth-first order of the
// :hierarchy (children in its order). Errors (at `r`'s file) for a bone that
// :hierarchy does not reach from the root.
absl::StatusOr<AsfJoints> MakeJoints(const LineReader& r, const AsfSkeleton& asf);

}  // namespace motionsearch::acclaim

#endif  // MOTIONSEARCH_COMMON_IMPORT_ASF_SKELETON_H_
