// Writes a Motion as BVH text that ParseBvh reads back to the same joints,
// channels and (to the printed precision) the same rotations. Channels are
// written in each joint's own channel order; joints without channels get
// "CHANNELS 3 Zrotation Yrotation Xrotation". Thread-safe.
#ifndef MOTIONSEARCH_COMMON_IMPORT_BVH_WRITER_H_
#define MOTIONSEARCH_COMMON_IMPORT_BVH_WRITER_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/motion/motion.h"

namespace motionsearch {

// The skeleton's joint indices in the order WriteBvh writes them (depth
// first, children in index order): the order of the file's joints and of
// each frame line's values.
std::vector<int> BvhJointOrder(const Skeleton& skeleton);

// `decimals` digits after the point for every number.
std::string WriteBvh(const Motion& motion, int decimals = 5);
// Writes with WriteFileAtomically (common/util/files.h): a crash never leaves
// a half-written file under `path`. Errors start with `path`.
absl::Status WriteBvhFile(const Motion& motion, const std::string& path, int decimals = 5);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_IMPORT_BVH_WRITER_H_
