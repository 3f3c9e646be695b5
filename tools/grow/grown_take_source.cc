#include "tools/grow/grown_take_source.h"

#include <algorithm>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/import/bvh_reader.h"
#include "common/import/bvh_writer.h"
#include "tools/grow/variation.h"

namespace motionsearch::grow {
namespace {

namespace fs = std::filesystem;

}  // namespace

GrownTakeSource::GrownTakeSource(GrowPlan plan, GrownSourceOptions options)
    : plan_(std::move(plan)), options_(std::move(options)) {
  std::stable_sort(plan_.variants.begin(), plan_.variants.end(),
                   [](const PlannedVariant& a, const PlannedVariant& b) { return a.file < b.file; });
  dir_ = fs::absolute(options_.virtual_dir).lexically_normal().string();
  for (size_t i = 0; i < plan_.takes.size(); ++i) sources_.push_back(std::make_unique<Source>());
}

std::string GrownTakeSource::id(int64_t i) const {
  return fs::path(plan_.variants[i].file).stem().string();
}

const Motion* GrownTakeSource::SourceMotion(int source, absl::Status* error) const {
  Source& s = *sources_[source];
  std::call_once(s.once, [&] { s.motion = ReadBvhFile(plan_.takes[source].path); });
  if (!s.motion.ok()) {
    *error = s.motion.status();
    return nullptr;
  }
  return &*s.motion;
}

ImportedTake GrownTakeSource::Import(int64_t i, const IndexParams& params) const {
  const PlannedVariant& v = plan_.variants[i];
  const std::string path = (fs::path(dir_) / v.file).string();
  ImportedTake failed;
  const Motion* source = SourceMotion(v.source, &failed.status);
  if (source == nullptr) return failed;
  absl::StatusOr<Motion> variant = MakeVariant(*source, v.spec);
  if (variant.ok() && options_.bvh_round_trip) variant = ParseBvh(WriteBvh(*variant), path);
  if (!variant.ok()) {
    failed.status = absl::Status(variant.status().code(), absl::StrCat(path, ": ", variant.status().message()));
    return failed;
  }
  if (variant->num_frames != v.frames) {
    failed.status = absl::InternalError(absl::StrCat(path, ": has ", variant->num_frames, " frames, planned ",
                                                     v.frames, " (its source changed while being grown?)"));
    return failed;
  }
  return ImportMotion(*std::move(variant), path, id(i), path, params, options_.rig_maps);
}

}  // namespace motionsearch::grow
