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
// grown folder), ids the file stems. Each source take is read on first use
// and kept (about 1.7 KB per source frame for a 31-joint skeleton).
class GrownTakeSource : public TakeSource {
 public:
  GrownTakeSource(GrowPlan plan, GrownSourceOptions options);
  int64_t size() const override { return static_cast<int64_t>(plan_.variants.size()); }
  std::string id(int64_t i) const override;
  ImportedTake Import(int64_t i, const IndexParams& params) const override;
  const GrowPlan& plan() const { return plan_; }

 private:
  struct Source {
    std::once_flag once;
    absl::StatusOr<Motion> motion = absl::UnknownError("not read");
  };
  const Motion* SourceMotion(int source, absl::Status* error) const;

  GrowPlan plan_;
  GrownSourceOptions options_;
  std::string dir_;  // options_.virtual_dir made absolute
  mutable std::vector<std::unique_ptr<Source>> sources_;
};

}  // namespace motionsearch::grow

#endif  // MOTIONSEARCH_TOOLS_GROW_GROWN_TAKE_SOURCE_H_
