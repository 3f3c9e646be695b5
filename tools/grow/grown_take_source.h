// A grown benchmark set generated in memory (docs/scale.md): exactly the
// takes motionsearch-grow would write for the same inputs, budget and seed
// (GrowPlan), made on demand for the index builder, so a 17.7M-frame set
// needs no 16 GB of BVH text.
#ifndef MOTIONSEARCH_TOOLS_GROW_GROWN_TAKE_SOURCE_H_
#define MOTIONSEARCH_TOOLS_GROW_GROWN_TAKE_SOURCE_H_

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "common/body/rig_map.h"
#include "common/index/take_source.h"
#include "tools/grow/grow_set.h"

namespace motionsearch::grow {

struct GrownSourceOptions {
  // Each take's source_path is this folder's absolute path joined with the
  // variant's file name: where motionsearch-grow would have written it.
  std::string virtual_dir;
  std::vector<RigMap> rig_maps;
  // Writes each variant as BVH text and reads it back (in memory), so the
  // take is what reading the written file gives, to the file's decimals.
  // Off: the variant as computed, a little more precise than the file.
  bool bvh_round_trip = false;
};

// Takes in the order of their file names (as FindMotionFiles lists the
// grown folder), ids the file stems. Source takes are read as needed and the
// last few kept (an LRU of kCachedSources): pass 2 of a build goes through
// the takes in order, a source's variants one after another, so each source
// is read about once there; the library's sample reads one per sampled take.
class GrownTakeSource : public TakeSource {
 public:
  static constexpr int kCachedSources = 8;
  GrownTakeSource(GrowPlan plan, GrownSourceOptions options);
  int64_t size() const override { return static_cast<int64_t>(plan_.variants.size()); }
  std::string id(int64_t i) const override;
  ImportedTake Import(int64_t i, const IndexParams& params) const override;
  const GrowPlan& plan() const { return plan_; }

 private:
  struct Cached {
    int source = -1;
    int64_t last_use = 0;
    std::shared_ptr<const Motion> motion;
  };
  absl::StatusOr<std::shared_ptr<const Motion>> SourceMotion(int source) const;

  GrowPlan plan_;
  GrownSourceOptions options_;
  std::string dir_;  // options_.virtual_dir made absolute
  mutable std::mutex mutex_;
  mutable std::vector<Cached> cache_;  // guarded by mutex_
  mutable int64_t uses_ = 0;           // guarded by mutex_
};

}  // namespace motionsearch::grow

#endif  // MOTIONSEARCH_TOOLS_GROW_GROWN_TAKE_SOURCE_H_
