// motionsearch-mirror: writes a take's left/right mirror image as BVH, on
// the take's own skeleton (MirrorMotion, docs/mirror.md), to make mirrored
// query files. Exit status: 0 on success, 1 when reading or writing fails,
// 2 for bad usage.
#include <cstdio>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/body/mirror.h"
#include "common/import/bvh_writer.h"
#include "common/import/import.h"
#include "common/util/flags.h"

namespace motionsearch {
namespace {

flags::VerbSpec Spec() {
  return {"motionsearch-mirror",
          "IN OUT.bvh [--rig-map MAP]...",
          "Reads IN (.bvh or .amc), mirrors it left for right across its rig's sagittal plane\n"
          "(docs/mirror.md) and writes OUT.bvh on the same skeleton. Mirroring OUT again gives IN back.",
          {{"rig-map", "MAP", "a rig map file for a rig other than CMU's (docs/rig-map.md); repeatable"}}};
}

int Fail(const std::string& message, int code = 1) {
  std::fprintf(stderr, "motionsearch-mirror: error: %s\n", message.c_str());
  return code;
}

int Run(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(Spec(), argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  if (args->positional().size() != 2) return Fail("expected IN and OUT.bvh (see --help)", 2);
  const std::string& in = args->positional()[0];
  const std::string& out = args->positional()[1];
  absl::StatusOr<std::vector<RigMap>> maps = ReadRigMapFiles(args->GetAll("rig-map"));
  if (!maps.ok()) return Fail(std::string(maps.status().message()));
  absl::StatusOr<Motion> motion = LoadMotion(in);
  if (!motion.ok()) return Fail(std::string(motion.status().message()));
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, *maps);
  if (!rig.ok()) return Fail(absl::StrCat(in, ": ", rig.status().message()));
  absl::StatusOr<Motion> mirrored = MirrorMotion(*motion, *rig);
  if (!mirrored.ok()) return Fail(std::string(mirrored.status().message()));
  if (absl::Status st = WriteBvhFile(*mirrored, out); !st.ok()) return Fail(std::string(st.message()));
  std::printf("%s: %d frames mirrored into %s\n", in.c_str(), mirrored->num_frames, out.c_str());
  return 0;
}

}  // namespace
}  // namespace motionsearch

int main(int argc, char** argv) { return motionsearch::Run(std::vector<std::string>(argv + 1, argv + argc)); }
