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
}

std::string GrownTakeSource::id(int64_t i) const {
  return fs::path(plan_.variants[i].file).stem().string();
}

absl::StatusOr<std::shared_ptr<const Motion>> GrownTakeSource::SourceMotion(int source) const {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (Cached& c : cache_) {
      if (c.source == source) {
        c.last_use = ++uses_;
        return c.motion;
      }
    }
  }
  // Read outside the lock; two threads may read one source at once, to the same result.
  absl::StatusOr<Motion> read = ReadBvhFile(plan_.takes[source].path);
  if (!read.ok()) return read.status();
  auto motion = std::make_shared<const Motion>(*std::move(read));
  std::lock_guard<std::mutex> lock(mutex_);
  if (static_cast<int>(cache_.size()) < kCachedSources) {
    cache_.push_back({source, ++uses_, motion});
  } else {
    auto oldest = std::min_element(cache_.begin(), cache_.end(),
                                   [](const Cached& a, const Cached& b) { return a.last_use < b.last_use; });
    *oldest = {source, ++uses_, motion};
  }
  return motion;
}

ImportedTake GrownTakeSource::Import(int64_t i, const IndexParams& params) const {
  const PlannedVariant& v = plan_.variants[i];
  const std::string path = (fs::path(dir_) / v.file).string();
  ImportedTake failed;
  absl::StatusOr<std::shared_ptr<const Motion>> source = SourceMotion(v.source);
  if (!source.ok()) {
    failed.status = source.status();
    return failed;
  }
  absl::StatusOr<Motion> variant = MakeVariant(**source, v.spec);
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
