// Writes a Motion as FBX or glTF through assimp's own exporter: how the tests
// and the bench make FBX and glTF takes from BVH ones (docs/import.md, "FBX
// and glTF"). What assimp 5.2's exporters need, and what they get wrong,
// is handled here: times are written in seconds (its FBX exporter ignores
// ticks per second), every joint gets a key track, and an End Site becomes a
// leaf node "<joint>_End". Lengths are written as they are: FBX declares
// them centimetres (UnitScaleFactor 1), so ReadAssimpFile gives back the same
// numbers; glTF's unit is the metre, so it gives them back x100 (writing
// metres instead would lose short bones: see assimp_writer.cc). Thread-safe.
#ifndef MOTIONSEARCH_COMMON_IMPORT_ASSIMP_WRITER_H_
#define MOTIONSEARCH_COMMON_IMPORT_ASSIMP_WRITER_H_

#include <string>

#include "absl/status/status.h"
#include "common/motion/motion.h"

namespace motionsearch {

enum class AssimpExportFormat {
  kFbxAscii,   // assimp's "fbxa"
  kFbxBinary,  // assimp's "fbx": assimp 5.2 cannot read its own binary FBX back (docs/import.md)
  kGlb,        // "glb2": binary glTF 2.0, self-contained
  kGltf,       // "gltf2": JSON glTF 2.0 and a .bin buffer beside it
};

absl::Status WriteAssimpFile(const Motion& motion, const std::string& path, AssimpExportFormat format);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_IMPORT_ASSIMP_WRITER_H_
