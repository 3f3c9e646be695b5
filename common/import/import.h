// Finding and loading motion files by path, whatever their format.
// Thread-safe.
#ifndef MOTIONSEARCH_COMMON_IMPORT_IMPORT_H_
#define MOTIONSEARCH_COMMON_IMPORT_IMPORT_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/import/limits.h"
#include "common/motion/motion.h"

namespace motionsearch {

// The ASF that goes with an AMC file: "NN.asf" for "NN_TT.amc" in the same
// folder, else the only .asf there, else an error naming what was looked for.
absl::StatusOr<std::string> FindAsfForAmc(const std::string& amc_path);

// Loads a .bvh, or an .amc with its ASF, by extension (case-insensitive).
absl::StatusOr<Motion> LoadMotion(const std::string& path, const ImportLimits& limits = {});

// Expands files and folders (recursively) into the sorted list of motion files:
// *.bvh and *.amc. A path that does not exist is an error; a named file of
// another type is an error; other files inside folders are skipped.
absl::StatusOr<std::vector<std::string>> FindMotionFiles(const std::vector<std::string>& inputs);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_IMPORT_IMPORT_H_
