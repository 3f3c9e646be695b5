// Growing a benchmark set out of real takes: variants (variation.h) of every
// input take, round-robin, until a frame budget is met. The originals are not
// copied. Output, in the out folder:
//   <source id>__v<NNN>.bvh  one per variant; NNN counts from 000 per take
//   variants.tsv             one row per variant, tab-separated, with a header:
//     file, source_id, source_category, mirror (yes/no), speed_factor,
//     warp_amplitude_s, noise_amplitude_deg, frames, seed (the variant's own,
//     for DrawVariantSpec), then warp_period_s and height_scale
// A source id is the take's path below the input folder without ".bvh", "/"
// written as "-" (a take named directly: its file stem). Its category comes
// from a manifest.tsv (columns "file" and "category", file relative to the
// manifest's folder) in the input folder, or beside a take named directly;
// empty without one.
// Odd-numbered variants are mirrored, except for takes whose skeleton is not
// left/right symmetric (CheckMirrorSymmetric), which are never mirrored.
// The output depends only on the inputs, the budget and the seed, not on the
// number of threads.
#ifndef MOTIONSEARCH_TOOLS_GROW_GROW_SET_H_
#define MOTIONSEARCH_TOOLS_GROW_GROW_SET_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "tools/grow/variation.h"

namespace motionsearch::grow {

inline constexpr int64_t kMaxTargetFrames = 1'000'000'000;
inline constexpr int kMaxThreads = 256;

// A take grown from, as planning read it.
struct SourceTake {
  std::string id;  // see above
  std::string path;
  std::string category;
  int frames = 0;
  double fps = 0;
  bool can_mirror = false;
};

// One variant of the set.
struct PlannedVariant {
  int source = 0;  // index into GrowPlan::takes
  int number = 0;  // per take, from 0
  VariantSpec spec;
  int frames = 0;
  std::string file;  // name inside the out folder: <source id>__v<NNN>.bvh
};

// What a set grown from `inputs` holds: variant r of every take in turn,
// r = 0, 1, ..., until `target_frames` is met (the one definition GrowSet
// writes and GrownTakeSource generates).
struct GrowPlan {
  std::vector<SourceTake> takes;        // sorted by id
  std::vector<PlannedVariant> variants;  // grouped by take, in variant order
  std::vector<std::string> notes;        // as GrowSummary::notes
  int64_t frames = 0;
};

// Reads every input take once (length, rate, symmetry) and plans the set.
// Errors as GrowSet's for the inputs and budget.
absl::StatusOr<GrowPlan> PlanGrowSet(const std::vector<std::string>& inputs, int64_t target_frames, uint64_t seed,
                                     int threads);

struct GrowOptions {
  std::vector<std::string> inputs;  // BVH files and folders (searched recursively)
  std::string out_dir;
  int64_t target_frames = 0;  // 1 to kMaxTargetFrames; the last variant may go past it
  uint64_t seed = 1;
  int threads = 2;     // 1 to kMaxThreads
  bool force = false;  // write into a non-empty out_dir (same-named files are replaced)
};

struct GrowProgress {
  int files_done = 0;
  int files_total = 0;
  int64_t frames_done = 0;
  int64_t frames_total = 0;
};

struct GrowSummary {
  int sources = 0;
  int files = 0;  // variant BVH files written
  int64_t frames = 0;
  int64_t bytes = 0;               // the BVH files and variants.tsv
  std::vector<std::string> notes;  // takes left unmirrored and why, files skipped
};

// Errors: InvalidArgument for bad options or inputs (broken or empty takes,
// non-BVH files named, duplicate source ids, a broken manifest), NotFound
// for a missing input,
// FailedPrecondition for a non-empty out_dir without `force`, others for
// failed writes. `progress`, when set, is called after every file written,
// from one thread at a time.
absl::StatusOr<GrowSummary> GrowSet(const GrowOptions& options,
                                    const std::function<void(const GrowProgress&)>& progress = nullptr);

}  // namespace motionsearch::grow

#endif  // MOTIONSEARCH_TOOLS_GROW_GROW_SET_H_
