// libFuzzer entry for the FBX/glTF reader: any input must give takes or an
// error, never a crash, hang or runaway allocation. The first byte picks the
// format the rest is uploaded as (.fbx, .glb, .gltf), so one corpus covers
// all three; tools/run-fuzz.sh runs it over tests/fuzz/corpus/assimp/.
#include <cstddef>
#include <cstdint>

#include "absl/strings/string_view.h"
#include "common/import/assimp_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  static constexpr const char* kNames[] = {"fuzz.fbx", "fuzz.glb", "fuzz.gltf"};
  const char* name = kNames[data[0] % 3];
  motionsearch::ImportLimits limits;
  limits.max_frames = 10000;
  limits.max_joints = 256;
  const absl::string_view bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  const auto motions = motionsearch::ParseAssimp(bytes, name, limits);
  if (motions.ok()) {
    for (const motionsearch::Motion& m : *motions) {
      const size_t expected = static_cast<size_t>(m.num_frames) * m.skeleton.num_joints();
      if (m.rotations.size() != expected || m.translations.size() != expected) __builtin_trap();
    }
  }
  return 0;
}
