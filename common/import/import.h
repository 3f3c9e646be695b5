// Finding and loading motion files by path, whatever their format.
// Thread-safe.
#ifndef MOTIONSEARCH_COMMON_IMPORT_IMPORT_H_
#define MOTIONSEARCH_COMMON_IMPORT_IMPORT_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/import/limits.h"
#include "common/motion/motion.h"

namespace motionsearch {

// The ASF that goes with an AMC file: "NN.asf" for "NN_TT.amc" in the same
// folder, else the only .asf there, else an error naming what was looked for.
absl::StatusOr<std::string> FindAsfForAmc(const std::string& amc_path);

// Every extension LoadMotion takes, for messages: "no .bvh, ... files found".
inline constexpr absl::string_view kMotionFileExtensions = ".bvh, .amc, .fbx, .glb or .gltf";

// Loads a .bvh, an .amc with its ASF, or an FBX/glTF file (.fbx, .glb,
// .gltf: assimp_reader.h) by extension (case-insensitive). An FBX/glTF file
// must hold one animation here (else an error listing them): the callers
// (index, query, eval) keep one take per file.
absl::StatusOr<Motion> LoadMotion(const std::string& path, const ImportLimits& limits = {});

// A motion file's bytes, read by the extension of `name` (case-insensitive),
// as the coordinator reads a query file sent to it and the web server an
// upload: a .bvh; an .amc with its skeleton's text in `asf_content`; an
// FBX/glTF file that holds one take (a .gltf must embed its buffers).
// `name` is client input: errors quote it (QuoteForError) and start with it.
absl::StatusOr<Motion> ParseMotionFile(absl::string_view name, absl::string_view content, absl::string_view asf_content,
                                       const ImportLimits& limits = {});

// Every take of a file: an FBX/glTF file's animations (ids "stem#name" when
// there are several), or the one take of the other formats.
absl::StatusOr<std::vector<Motion>> LoadMotions(const std::string& path, const ImportLimits& limits = {});

// A file's only take, or an error naming `file` and listing its takes.
absl::StatusOr<Motion> OnlyTake(absl::StatusOr<std::vector<Motion>> motions, absl::string_view file);

// Expands files and folders (recursively) into the sorted list of motion files:
// *.bvh, *.amc, *.fbx, *.glb and *.gltf. A path that does not exist is an
// error; a named file of another type is an error; other files inside
// folders are skipped.
absl::StatusOr<std::vector<std::string>> FindMotionFiles(const std::vector<std::string>& inputs);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_IMPORT_IMPORT_H_
