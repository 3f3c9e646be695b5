// Strict reader for the Acclaim ASF skeleton + AMC motion pair as CMU writes
// them (":units", "axis ... XYZ", per-bone "dof" order, root "order").
// Produces the same Motion model as the BVH reader: joint 0 is "root"; each
// bone becomes a joint at the bone's start whose offset is its parent bone's
// direction x length (the root's children: the root position); a leaf bone's
// own vector is its end site. A bone's local rotation is C·M·C⁻¹ with C from
// its "axis" and M from the AMC values, each applied in the listed order
// (the first-listed axis turns first: "XYZ" gives Rz·Ry·Rx, the reverse of
// the BVH convention of EulerToQuaternion). Lengths are in the ASF file's units, unscaled.
// AMC carries no frame rate: `fps` (CMU: 120) is given. Thread-safe.
#ifndef MOTIONSEARCH_COMMON_IMPORT_ASF_AMC_READER_H_
#define MOTIONSEARCH_COMMON_IMPORT_ASF_AMC_READER_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/import/limits.h"
#include "common/motion/motion.h"

namespace motionsearch {

inline constexpr double kCmuAmcFps = 120.0;

absl::StatusOr<Motion> ParseAsfAmc(absl::string_view asf_text, absl::string_view asf_file,
                                   absl::string_view amc_text, absl::string_view amc_file,
                                   double fps = kCmuAmcFps, const ImportLimits& limits = {});
absl::StatusOr<Motion> ReadAsfAmcFiles(const std::string& asf_path, const std::string& amc_path,
                                       double fps = kCmuAmcFps, const ImportLimits& limits = {});

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_IMPORT_ASF_AMC_READER_H_
