// libFuzzer entry for the ASF/AMC reader: any input must give a Motion or an
// error, never a crash, hang or runaway allocation.
//
// Input format: the ASF text, a line "#AMC", then the AMC text. The input is
// split at the first "\n#AMC\n"; without one, all of it is the ASF and the AMC
// is empty. The separator is a comment to both parsers, so a corpus file
// (tests/fuzz/corpus/asf_amc/) can also be cut by hand into a real pair.
// Small limits keep each run fast.
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "absl/strings/string_view.h"
#include "common/import/asf_amc_reader.h"

namespace {

// What a caller relies on: one unit rotation and one finite translation per
// joint per frame.
bool WellFormed(const motionsearch::Motion& m) {
  const size_t expected = static_cast<size_t>(m.num_frames) * m.skeleton.num_joints();
  if (m.num_frames < 1 || m.rotations.size() != expected || m.translations.size() != expected) return false;
  for (size_t i = 0; i < expected; ++i) {
    if (!m.translations[i].allFinite() || std::abs(m.rotations[i].norm() - 1) > 1e-9) return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  motionsearch::ImportLimits limits;
  limits.max_file_bytes = 1 << 16;
  limits.max_frames = 1000;
  limits.max_joints = 64;
  limits.max_joint_frames = 20'000;
  const absl::string_view input(reinterpret_cast<const char*>(data), size);
  constexpr absl::string_view kSeparator = "\n#AMC\n";
  const size_t split = input.find(kSeparator);
  const absl::string_view asf = input.substr(0, split);
  const absl::string_view amc =
      split == absl::string_view::npos ? absl::string_view() : input.substr(split + kSeparator.size());
  const absl::StatusOr<motionsearch::Motion> motion =
      motionsearch::ParseAsfAmc(asf, "fuzz.asf", amc, "fuzz.amc", motionsearch::kCmuAmcFps, limits);
  if (motion.ok() && !WellFormed(*motion)) __builtin_trap();
  return 0;
}
