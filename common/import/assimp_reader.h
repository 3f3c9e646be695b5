// FBX and glTF 2.0 (.fbx, .glb, .gltf) through the assimp library, into the
// same Motion model the BVH reader fills (docs/import.md, "FBX and glTF").
//
// Each animation (FBX: animation stack) of a file is one take. The skeleton is
// the node hierarchy the animation's channels drive: the top-most animated
// node and every node below it that is, or leads to, an animated node; a
// non-animated leaf without meshes under a joint is that joint's end site.
// Meshes, skins, cameras, lights and other helper nodes are ignored. Channels
// are sampled at a uniform rate derived from their keys (lerp for positions,
// slerp for rotations). Axes become Y-up, right-handed; lengths centimetres.
//
// Errors are InvalidArgument naming the file, what was expected and what was
// found; assimp's own error text is quoted, bounded (common/util/quote.h).
// Thread-safe: every call uses its own assimp importer.
#ifndef MOTIONSEARCH_COMMON_IMPORT_ASSIMP_READER_H_
#define MOTIONSEARCH_COMMON_IMPORT_ASSIMP_READER_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/import/limits.h"
#include "common/motion/motion.h"

struct aiScene;

namespace motionsearch {

// Between the file's stem and the animation's name in a take's id when a file
// holds more than one animation: "dance#Take 001". A file of one animation
// gives the stem alone, as a BVH does.
inline constexpr absl::string_view kAnimationIdSeparator = "#";

// A file gives at most this many joint-frames (frames x joints) per byte of
// it, on top of ImportLimits::max_joint_frames: keys far apart cannot make a
// small file a huge motion. Real takes give 0.02 to 0.04 (docs/import.md).
inline constexpr int64_t kMaxAssimpJointFramesPerByte = 1;

// The extensions this reader takes (lower case, with the dot).
bool IsAssimpExtension(absl::string_view lower_extension);

// Reads a file on disk. A .gltf may reference .bin buffers beside it.
absl::StatusOr<std::vector<Motion>> ReadAssimpFile(const std::string& path, const ImportLimits& limits = {});

// Reads an upload: `bytes` is the whole file, `file_name` (its extension picks
// the format; its stem the id) names it in errors and becomes source_path. It
// is self-contained by definition: a .gltf whose buffers are not embedded
// (data: URIs) is refused with an error naming the files it asked for.
absl::StatusOr<std::vector<Motion>> ParseAssimp(absl::string_view bytes, absl::string_view file_name,
                                                const ImportLimits& limits = {});

// Which unit and axis conventions a scene follows (set by the file's format).
enum class SceneConvention {
  kFbx,   // axes and unit from the scene metadata (UpAxis..., UnitScaleFactor: cm per unit)
  kGltf,  // glTF 2.0: Y-up, right-handed, metres
};

// The takes of an already-read scene: what the readers above do once assimp
// has read the file, for tests that build a scene by hand. `file` names it in
// errors and becomes source_path; ids come from its stem.
absl::StatusOr<std::vector<Motion>> MotionsFromScene(const aiScene& scene, SceneConvention convention,
                                                     absl::string_view file, const ImportLimits& limits = {});

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_IMPORT_ASSIMP_READER_H_
