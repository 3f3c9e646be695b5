// Where a build's takes come from: a numbered set of takes, each read (or
// made) on demand, so a build need not hold the whole repository at once
// (docs/scale.md). The files a build names are one source; a benchmark's
// takes generated in memory are another (tools/grow).
#ifndef MOTIONSEARCH_COMMON_INDEX_TAKE_SOURCE_H_
#define MOTIONSEARCH_COMMON_INDEX_TAKE_SOURCE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/body/rig_map.h"
#include "common/body/features.h"
#include "common/import/limits.h"
#include "common/index/encoded_motion.h"
#include "common/library/params.h"
#include "common/motion/motion.h"

namespace motionsearch {

// One take read for indexing: what the index keeps of it and its features
// at the canonical rate.
struct ImportedTake {
  absl::Status status;  // the take's error, naming it; the rest is empty then
  MotionInfo info;      // source_path absolute, so a reindex finds the file from anywhere
  FeatureMatrix features;
  int64_t bytes = 0;  // of the file read, 0 for a take made in memory
};

// A build's takes. Thread-safe: Import is called from several threads at
// once, and may be called twice for a take (once for the library's sample,
// once to encode it); it must give the same take each time.
class TakeSource {
 public:
  virtual ~TakeSource() = default;
  virtual int64_t size() const = 0;
  // Take i's motion id (unique within the source).
  virtual std::string id(int64_t i) const = 0;
  virtual ImportedTake Import(int64_t i, const IndexParams& params) const = 0;
  // A note for the build's report when take i's id is not what its file
  // alone would give ("file: id"), else empty.
  virtual std::string RenameNote(int64_t /*i*/) const { return {}; }
};

// What ImportTake does once the motion is read: sets its id and
// source_path, maps its rig (`rig_maps` first, then the built-in ones) and
// computes its canonical features. `where` names the take in errors.
ImportedTake ImportMotion(Motion motion, const std::string& where, const std::string& id,
                          const std::string& source_path, const IndexParams& params,
                          const std::vector<RigMap>& rig_maps);

// Reads `path` (LoadMotion) and imports it (ImportMotion) with the file's
// absolute path as its source_path.
ImportedTake ImportTake(const std::string& path, const std::string& id, const IndexParams& params,
                        const std::vector<RigMap>& rig_maps, const ImportLimits& limits);

// Motion ids for `files`: the file stem, or, where stems collide, the path
// without extension relative to the deepest folder common to all files.
std::vector<std::string> MotionIds(const std::vector<std::string>& files);

// Motion files (see FindMotionFiles), ids by MotionIds.
class FileTakeSource : public TakeSource {
 public:
  FileTakeSource(std::vector<std::string> files, std::vector<RigMap> rig_maps, ImportLimits limits);
  int64_t size() const override { return static_cast<int64_t>(files_.size()); }
  std::string id(int64_t i) const override { return ids_[i]; }
  ImportedTake Import(int64_t i, const IndexParams& params) const override;
  std::string RenameNote(int64_t i) const override;

 private:
  std::vector<std::string> files_;
  std::vector<std::string> ids_;
  std::vector<RigMap> rig_maps_;
  ImportLimits limits_;
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_INDEX_TAKE_SOURCE_H_
