#include "common/index/take_source.h"

#include <filesystem>
#include <map>

#include "absl/strings/str_cat.h"
#include "common/import/import.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;

}  // namespace

std::vector<std::string> MotionIds(const std::vector<std::string>& files) {
  std::map<std::string, int> stem_count;
  for (const std::string& f : files) ++stem_count[fs::path(f).stem().string()];
  fs::path common;
  for (const std::string& f : files) {
    const fs::path parent = fs::path(f).parent_path();
    if (common.empty()) {
      common = parent;
      continue;
    }
    fs::path shared;
    for (auto a = common.begin(), b = parent.begin(); a != common.end() && b != parent.end() && *a == *b; ++a, ++b) {
      shared /= *a;
    }
    common = shared;
  }
  std::vector<std::string> ids;
  for (const std::string& f : files) {
    const fs::path p(f);
    if (stem_count[p.stem().string()] == 1) {
      ids.push_back(p.stem().string());
    } else {
      ids.push_back((p.parent_path().lexically_relative(common) / p.stem()).lexically_normal().generic_string());
    }
  }
  return ids;
}

ImportedTake ImportMotion(Motion motion, const std::string& where, const std::string& id,
                          const std::string& source_path, const IndexParams& params,
                          const std::vector<RigMap>& rig_maps) {
  ImportedTake out;
  motion.id = id;
  motion.source_path = source_path;
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion.skeleton, rig_maps);
  if (!rig.ok()) {
    out.status = absl::InvalidArgumentError(absl::StrCat(where, ": ", rig.status().message()));
    return out;
  }
  out.info = MotionInfo::Of(motion);
  out.features = CanonicalFeatures(motion, *rig, params);
  if (out.features.rows() < 2) {
    out.status = absl::InvalidArgumentError(
        absl::StrCat(where, ": too short to index (", motion.num_frames, " frames at ", motion.fps, " fps)"));
  }
  return out;
}

ImportedTake ImportTake(const std::string& path, const std::string& id, const IndexParams& params,
                        const std::vector<RigMap>& rig_maps, const ImportLimits& limits) {
  absl::StatusOr<Motion> motion = LoadMotion(path, limits);
  if (!motion.ok()) {
    ImportedTake out;
    out.status = motion.status();
    return out;
  }
  ImportedTake out = ImportMotion(*std::move(motion), path, id, fs::absolute(path).lexically_normal().string(),
                                  params, rig_maps);
  std::error_code ec;
  out.bytes = static_cast<int64_t>(fs::file_size(path, ec));
  return out;
}

FileTakeSource::FileTakeSource(std::vector<std::string> files, std::vector<RigMap> rig_maps, ImportLimits limits)
    : files_(std::move(files)), ids_(MotionIds(files_)), rig_maps_(std::move(rig_maps)), limits_(limits) {}

ImportedTake FileTakeSource::Import(int64_t i, const IndexParams& params) const {
  return ImportTake(files_[i], ids_[i], params, rig_maps_, limits_);
}

std::string FileTakeSource::RenameNote(int64_t i) const {
  if (ids_[i] == fs::path(files_[i]).stem().string()) return {};
  return absl::StrCat(files_[i], ": ", ids_[i]);
}

}  // namespace motionsearch
