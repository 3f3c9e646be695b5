// libFuzzer entry for the BVH reader: any input must give a Motion or an
// error, never a crash, hang or runaway allocation. Small limits keep each
// run fast; tools/run-fuzz.sh runs it over tests/fuzz/corpus/bvh/.
#include <cstddef>
#include <cstdint>

#include "absl/strings/string_view.h"
#include "common/import/bvh_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  motionsearch::ImportLimits limits;
  limits.max_frames = 10000;
  limits.max_joints = 256;
  const absl::string_view text(reinterpret_cast<const char*>(data), size);
  const absl::StatusOr<motionsearch::Motion> motion = motionsearch::ParseBvh(text, "fuzz.bvh", limits);
  if (motion.ok()) {
    // What a caller relies on: one rotation and translation per joint per frame.
    const size_t expected = static_cast<size_t>(motion->num_frames) * motion->skeleton.num_joints();
    if (motion->rotations.size() != expected || motion->translations.size() != expected) __builtin_trap();
  }
  return 0;
}
